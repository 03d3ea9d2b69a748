//! SHA-256 helpers: every output records the hashes of what produced it.

use sha2::{Digest, Sha256};

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// A reader that hashes what passes through it, so that a streamed file
/// (a shard over HTTP) is checked without being held whole.
pub struct Sha256Reader<R> {
    inner: R,
    sha: Sha256,
}

impl<R: std::io::Read> Sha256Reader<R> {
    pub fn new(inner: R) -> Self {
        Self { inner, sha: Sha256::new() }
    }

    /// Lower-case hex SHA-256 of what has been read.
    pub fn hex(self) -> String {
        self.sha.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

impl<R: std::io::Read> std::io::Read for Sha256Reader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.sha.update(&buf[..n]);
        Ok(n)
    }
}

/// SHA-256 of the canonical (compact, key-ordered as declared) JSON of a value.
pub fn json_sha256<T: serde::Serialize>(value: &T) -> String {
    sha256_hex(&serde_json::to_vec(value).expect("serialisable config"))
}

/// A 64-bit hash of a string with a seed, from SHA-256: stable across
/// platforms and Rust versions (unlike `std::hash`).
pub fn seeded_u64(seed: u64, text: &str) -> u64 {
    let mut h = Sha256::new();
    h.update(seed.to_le_bytes());
    h.update(text.as_bytes());
    let d = h.finalize();
    u64::from_le_bytes(d[..8].try_into().unwrap())
}

#[cfg(test)]
mod tests {
    #[test]
    fn reader_hashes_what_passes() {
        let mut r = super::Sha256Reader::new(&b"abc"[..]);
        std::io::copy(&mut r, &mut std::io::sink()).unwrap();
        assert_eq!(r.hex(), super::sha256_hex(b"abc"));
    }

    #[test]
    fn known_vector() {
        assert_eq!(super::sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }
}
