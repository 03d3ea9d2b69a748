//! A split of the manifest: its shards (as the manifest lists them, filtered
//! by category) and reading one shard's raw samples.

use crate::location::Location;
use rdsr_formats::hash::{sha256_hex, Sha256Reader};
use rdsr_formats::meta::Manifest;
use rdsr_formats::shard::{read_shard_from, RawSample, ShardError};
use std::path::{Path, PathBuf};

/// One shard of a split, as the manifest lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardInfo {
    /// Its name in errors and samples (a path or a URL).
    pub path: PathBuf,
    /// Where it is read from.
    pub at: Location,
    pub samples: usize,
    pub sha256: String,
    pub category: String,
}

impl ShardInfo {
    /// The manifest's entry `s` of the shards folder `root`.
    pub fn of(root: &Location, s: &rdsr_formats::meta::ManifestShard) -> Self {
        let at = root.join(&s.path);
        Self { path: at.name(), at, samples: s.samples, sha256: s.sha256.clone(), category: s.category.clone() }
    }
}

/// The shards of one split of `shards_dir/manifest.json`, in manifest order,
/// and the manifest's SHA-256 (recorded by runs). `shards_dir` may be a URL
/// or a `pipe:` command ([`Location`]).
#[derive(Debug, Clone)]
pub struct Split {
    pub name: String,
    pub shards: Vec<ShardInfo>,
    pub manifest_sha256: String,
    /// Whether the manifest says every shard of the split has sketches.
    pub has_sketches: bool,
}

impl Split {
    pub fn open(shards_dir: &Path, split: &str) -> Result<Self, ShardError> {
        let root = Location::of_path(shards_dir).map_err(|e| ShardError {
            shard: shards_dir.into(),
            key: None,
            what: e.to_string(),
        })?;
        let mloc = root.join("manifest.json");
        let merr = |what: String| ShardError { shard: mloc.name(), key: None, what };
        let bytes = mloc.read_all().map_err(|e| {
            if root.is_local() {
                merr(format!("{} (run the render stage first: `make render`, or `rdsr-render manifest`)", e.what))
            } else {
                e
            }
        })?;
        let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|e| merr(e.to_string()))?;
        let selected: Vec<_> = manifest.shards.iter().filter(|s| s.split == split).collect();
        Ok(Self {
            name: split.to_string(),
            has_sketches: !selected.is_empty() && selected.iter().all(|s| s.has_sketches),
            shards: selected.into_iter().map(|s| ShardInfo::of(&root, s)).collect(),
            manifest_sha256: sha256_hex(&bytes),
        })
    }

    /// Keeps the shards of these categories (all when empty).
    pub fn only_categories(mut self, categories: &[String]) -> Self {
        if !categories.is_empty() {
            self.shards.retain(|s| categories.contains(&s.category));
        }
        self
    }

    /// Samples in the split according to the manifest.
    pub fn samples(&self) -> usize {
        self.shards.iter().map(|s| s.samples).sum()
    }
}

/// Streams a shard from where it is, splits it into samples and checks
/// its SHA-256 against the manifest on the way.
pub fn open_shard(info: &ShardInfo, verify: bool) -> Result<Vec<RawSample>, ShardError> {
    info.at.read_with(|r| {
        let mut hashed = Sha256Reader::new(r);
        let samples = read_shard_from(&mut hashed, &info.path);
        if !verify {
            return samples;
        }
        // A corrupt shard is reported by its hash, as the manifest is the reference.
        if samples.is_err() {
            std::io::copy(&mut hashed, &mut std::io::sink()).map_err(|e| ShardError {
                shard: info.path.clone(),
                key: None,
                what: e.to_string(),
            })?;
        }
        let got = hashed.hex();
        if got != info.sha256 {
            return Err(ShardError {
                shard: info.path.clone(),
                key: None,
                what: format!("sha256 {got} does not match the manifest's {}", info.sha256),
            });
        }
        samples
    })
}
