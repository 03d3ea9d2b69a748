//! WebDataset shards (DESIGN.md section 5): one tar per object whose
//! members `<key>.<ext>` are grouped by sample key, written with fixed
//! headers (ustar, mtime 0, uid/gid 0, mode 0644, no user names) so equal
//! content gives equal bytes, and read back with errors that name the
//! shard and the sample.

use crate::hash::sha256_hex;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Member extensions of a sample, in the order they are written.
pub const MEMBERS: [&str; 11] = [
    "depth.png",
    "json",
    "mask.png",
    "normal.png",
    "sil0.png",
    "sil1.png",
    "sil2.png",
    "sil3.png",
    "sil4.png",
    "sil5.png",
    "sketch.png",
];

/// Builds a shard in memory.
pub struct ShardWriter {
    builder: tar::Builder<Vec<u8>>,
}

impl Default for ShardWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl ShardWriter {
    pub fn new() -> Self {
        let mut builder = tar::Builder::new(Vec::new());
        builder.mode(tar::HeaderMode::Deterministic);
        Self { builder }
    }

    /// Appends one member with the fixed header.
    pub fn add(&mut self, name: &str, data: &[u8]) {
        let mut h = tar::Header::new_ustar();
        h.set_entry_type(tar::EntryType::Regular);
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        h.set_uid(0);
        h.set_gid(0);
        h.set_mtime(0);
        h.set_username("").expect("empty user name fits");
        h.set_groupname("").expect("empty group name fits");
        self.builder.append_data(&mut h, name, data).expect("in-memory tar append");
    }

    /// Appends a sample's members (`(extension, bytes)`), in [`MEMBERS`] order.
    pub fn add_sample(&mut self, key: &str, members: &[(&str, Vec<u8>)]) {
        for ext in MEMBERS {
            if let Some((_, data)) = members.iter().find(|(e, _)| *e == ext) {
                self.add(&format!("{key}.{ext}"), data);
            }
        }
    }

    /// The finished tar bytes.
    pub fn finish(self) -> Vec<u8> {
        self.builder.into_inner().expect("in-memory tar finish")
    }
}

/// What went wrong reading a shard, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardError {
    pub shard: PathBuf,
    /// The sample being read, when known.
    pub key: Option<String>,
    pub what: String,
}

impl std::fmt::Display for ShardError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.key {
            Some(k) => write!(f, "{}: sample {k}: {}", self.shard.display(), self.what),
            None => write!(f, "{}: {}", self.shard.display(), self.what),
        }
    }
}

impl std::error::Error for ShardError {}

/// One sample: its key and raw members (`extension -> bytes`), in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSample {
    pub key: String,
    pub members: Vec<(String, Vec<u8>)>,
}

impl RawSample {
    pub fn get(&self, ext: &str) -> Option<&[u8]> {
        self.members.iter().find(|(e, _)| e == ext).map(|(_, b)| b.as_slice())
    }
}

/// Splits a member name into (key, extension) at the first dot of its base
/// name, as WebDataset does.
fn split_name(name: &str) -> Option<(&str, &str)> {
    let base_start = name.rfind('/').map(|i| i + 1).unwrap_or(0);
    let dot = name[base_start..].find('.')? + base_start;
    Some((&name[..dot], &name[dot + 1..]))
}

/// Reads every sample of a shard file. Members of one sample must be
/// consecutive; a truncated tar or member is an error naming the sample.
pub fn read_shard(path: &Path) -> Result<Vec<RawSample>, ShardError> {
    let file =
        std::fs::File::open(path).map_err(|e| ShardError { shard: path.into(), key: None, what: e.to_string() })?;
    read_shard_from(std::io::BufReader::with_capacity(1 << 16, file), path)
}

/// [`read_shard`] on bytes already in memory (`path` names them in errors).
pub fn read_shard_bytes(bytes: &[u8], path: &Path) -> Result<Vec<RawSample>, ShardError> {
    read_shard_from(bytes, path)
}

/// [`read_shard`] on a stream (a file, an HTTP body, a pipe), read once from
/// start to end, so that a shard is never held twice in memory and a
/// reader around it can hash every byte; `path` names it in errors.
pub fn read_shard_from<R: Read>(reader: R, path: &Path) -> Result<Vec<RawSample>, ShardError> {
    let err = |key: Option<&str>, what: String| ShardError { shard: path.into(), key: key.map(String::from), what };
    let mut tail = Tail { inner: reader, last: Vec::new(), total: 0 };
    let mut samples: Vec<RawSample> = Vec::new();
    let mut last_key: Option<String> = None;
    {
        let mut archive = tar::Archive::new(&mut tail);
        let entries = archive.entries().map_err(|e| err(None, format!("not a tar archive: {e}")))?;
        for entry in entries {
            let at = last_key.as_deref();
            let mut entry = entry.map_err(|e| err(at, format!("corrupt tar after this sample: {e}")))?;
            let name =
                entry.path().map_err(|e| err(at, format!("bad member name: {e}")))?.to_string_lossy().into_owned();
            let (key, ext) = split_name(&name).ok_or_else(|| err(at, format!("member '{name}' has no extension")))?;
            let (key, ext) = (key.to_string(), ext.to_string());
            let size = entry.header().size().unwrap_or(0);
            let mut data = Vec::with_capacity(size.min(1 << 26) as usize);
            entry.read_to_end(&mut data).map_err(|e| err(Some(&key), format!("member {name}: {e}")))?;
            if data.len() as u64 != size {
                return Err(err(Some(&key), format!("member {name} is truncated ({} of {size} bytes)", data.len())));
            }
            match samples.last_mut() {
                Some(s) if s.key == key => {
                    if s.get(&ext).is_some() {
                        return Err(err(Some(&key), format!("duplicate member {name}")));
                    }
                    s.members.push((ext, data));
                }
                _ => {
                    if samples.iter().any(|s| s.key == key) {
                        return Err(err(Some(&key), "members of this sample are not consecutive".into()));
                    }
                    samples.push(RawSample { key: key.clone(), members: vec![(ext, data)] });
                }
            }
            last_key = Some(key);
        }
    }
    // tar-rs stops at the first zero block: read the rest, so that the
    // whole stream has passed (and been hashed) and its end is known.
    std::io::copy(&mut tail, &mut std::io::sink())
        .map_err(|e| err(last_key.as_deref(), format!("reading the end of the archive: {e}")))?;
    // A tar ends with two zero blocks; a file cut at a member boundary ends
    // without them, which tar-rs takes as the end: check it.
    if tail.total < 1024 || tail.last.iter().rev().take(1024).any(|&b| b != 0) {
        return Err(err(last_key.as_deref(), "truncated: the archive lacks its end-of-archive blocks".into()));
    }
    Ok(samples)
}

/// A reader that counts what passes and keeps its last kilobyte or more
/// (the end-of-archive check of [`read_shard_from`]).
struct Tail<R> {
    inner: R,
    last: Vec<u8>,
    total: u64,
}

impl<R: Read> Read for Tail<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.total += n as u64;
        self.last.extend_from_slice(&buf[..n]);
        if self.last.len() > 8192 {
            self.last.drain(..self.last.len() - 1024);
        }
        Ok(n)
    }
}

/// Checks a shard file's SHA-256 against `expected` (as in the manifest).
pub fn verify_sha256(path: &Path, expected: &str) -> Result<(), ShardError> {
    let bytes = std::fs::read(path).map_err(|e| ShardError { shard: path.into(), key: None, what: e.to_string() })?;
    let got = sha256_hex(&bytes);
    if got != expected {
        return Err(ShardError {
            shard: path.into(),
            key: None,
            what: format!("sha256 {got} does not match the manifest's {expected}"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shard() -> Vec<u8> {
        let mut w = ShardWriter::new();
        for k in 0..3 {
            let key = format!("cat-0001_l0_v{k:02}");
            w.add_sample(
                &key,
                &[("json", b"{}".to_vec()), ("depth.png", vec![k as u8; 700]), ("mask.png", vec![1; 5])],
            );
        }
        w.finish()
    }

    #[test]
    fn round_trip_in_member_order_and_deterministic() {
        let bytes = shard();
        assert_eq!(bytes, shard());
        let s = read_shard_bytes(&bytes, Path::new("x.tar")).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s[1].key, "cat-0001_l0_v01");
        let exts: Vec<&str> = s[1].members.iter().map(|(e, _)| e.as_str()).collect();
        assert_eq!(exts, ["depth.png", "json", "mask.png"]);
        assert_eq!(s[2].get("depth.png").unwrap(), &[2u8; 700][..]);
        // Fixed headers.
        let mut a = tar::Archive::new(&bytes[..]);
        for e in a.entries().unwrap() {
            let h = e.unwrap().header().clone();
            assert_eq!((h.mtime().unwrap(), h.uid().unwrap(), h.gid().unwrap(), h.mode().unwrap()), (0, 0, 0, 0o644));
            assert!(h.as_ustar().is_some());
        }
    }

    #[test]
    fn truncation_names_the_sample() {
        let bytes = shard();
        for cut in [bytes.len() - 512, 512 * 3 + 100, 1024 + 512 + 700 + 300] {
            let e = read_shard_bytes(&bytes[..cut], Path::new("x.tar")).unwrap_err();
            assert!(e.to_string().starts_with("x.tar: sample cat-0001_l0_v"), "{cut}: {e}");
        }
    }

    #[test]
    fn key_split_like_webdataset() {
        assert_eq!(split_name("a/b_l0_v01.sil3.png"), Some(("a/b_l0_v01", "sil3.png")));
        assert_eq!(split_name("k.json"), Some(("k", "json")));
        assert_eq!(split_name("nodot"), None);
    }
}

/// A sample with its images decoded and checked against the expected
/// layouts and size (from its JSON's front camera).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedSample {
    pub key: String,
    pub meta: crate::meta::SampleMeta,
    pub width: u32,
    pub height: u32,
    pub depth: Vec<u16>,
    pub mask: Vec<u8>,
    /// RGB8, 3 bytes a pixel.
    pub normal: Vec<u8>,
    pub silhouettes: [Vec<u8>; 6],
    pub sketch: Option<Vec<u8>>,
}

impl RawSample {
    /// Decodes every member; an error names the shard, the sample and the member.
    pub fn decode(&self, shard: &Path) -> Result<DecodedSample, ShardError> {
        use crate::png::{decode, Layout};
        let err = |what: String| ShardError { shard: shard.into(), key: Some(self.key.clone()), what };
        let member = |ext: &str| self.get(ext).ok_or_else(|| err(format!("missing member {}.{ext}", self.key)));
        let meta: crate::meta::SampleMeta =
            serde_json::from_slice(member("json")?).map_err(|e| err(format!("{}.json: {e}", self.key)))?;
        let (w, h) = (meta.view.front.camera.width, meta.view.front.camera.height);
        let image = |ext: &str, layout: Layout| -> Result<crate::png::Decoded, ShardError> {
            let d = decode(member(ext)?, layout).map_err(|e| err(format!("{}.{ext}: {e}", self.key)))?;
            if (d.width, d.height) != (w, h) {
                return Err(err(format!("{}.{ext} is {}x{}, expected {w}x{h}", self.key, d.width, d.height)));
            }
            Ok(d)
        };
        let sil = |k: usize| image(&format!("sil{k}.png"), Layout::L8).map(|d| d.bytes);
        Ok(DecodedSample {
            key: self.key.clone(),
            width: w,
            height: h,
            depth: image("depth.png", Layout::L16)?.wide,
            mask: image("mask.png", Layout::L8)?.bytes,
            normal: image("normal.png", Layout::Rgb8)?.bytes,
            silhouettes: [sil(0)?, sil(1)?, sil(2)?, sil(3)?, sil(4)?, sil(5)?],
            sketch: match self.get("sketch.png") {
                Some(_) => Some(image("sketch.png", Layout::L8)?.bytes),
                None => None,
            },
            meta,
        })
    }
}

/// Reads the shards of `manifest.json` in `shards_dir` (optionally only one
/// split), verifying each shard's SHA-256 when `verify` is set, and calls `f`
/// on every decoded sample in manifest order.
pub fn for_each_sample<F>(shards_dir: &Path, split: Option<&str>, verify: bool, mut f: F) -> Result<usize, ShardError>
where
    F: FnMut(DecodedSample),
{
    let mpath = shards_dir.join("manifest.json");
    let merr = |what: String| ShardError { shard: mpath.clone(), key: None, what };
    let bytes = std::fs::read(&mpath).map_err(|e| merr(e.to_string()))?;
    let manifest: crate::meta::Manifest = serde_json::from_slice(&bytes).map_err(|e| merr(e.to_string()))?;
    let mut n = 0;
    for s in manifest.shards.iter().filter(|s| split.is_none_or(|sp| s.split == sp)) {
        let path = shards_dir.join(&s.path);
        if verify {
            verify_sha256(&path, &s.sha256)?;
        }
        for raw in read_shard(&path)? {
            f(raw.decode(&path)?);
            n += 1;
        }
    }
    Ok(n)
}
