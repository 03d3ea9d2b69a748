//! `shards/manifest.json`: per shard its split, category, sample count and
//! SHA-256, with the generator version and the full configuration.

use crate::stage::render::shard_path;
use anyhow::Result;
use rdsr_formats::atomic::write_json_atomic;
use rdsr_formats::hash::{json_sha256, sha256_hex};
use rdsr_formats::meta::{Generator, Manifest, ManifestShard, SCHEMA_VERSION};
use rdsr_formats::shard::read_shard_bytes;
use rdsr_formats::stage::ObjectList;
use std::collections::BTreeMap;
use std::path::Path;

/// Builds the manifest of the shards present for the listed objects and
/// writes it; every shard is read completely, so a corrupt one is an error.
pub fn write_manifest(out: &Path, config: serde_json::Value) -> Result<Manifest> {
    let list = ObjectList::read(out)?;
    let mut shards = Vec::new();
    let mut samples: BTreeMap<String, usize> = BTreeMap::new();
    for o in &list.objects {
        let path = shard_path(out, o);
        let Ok(bytes) = std::fs::read(&path) else { continue };
        let s = read_shard_bytes(&bytes, &path)?;
        *samples.entry(o.split.clone()).or_default() += s.len();
        shards.push(ManifestShard {
            path: format!("{}/{}.tar", o.split, o.object),
            object: o.object.clone(),
            split: o.split.clone(),
            category: o.category.clone(),
            samples: s.len(),
            bytes: bytes.len() as u64,
            sha256: sha256_hex(&bytes),
            has_sketches: s.iter().all(|x| x.get("sketch.png").is_some()),
        });
    }
    let m = Manifest {
        schema_version: SCHEMA_VERSION,
        generator: Generator::new("rdsr-render"),
        config_sha256: json_sha256(&config),
        config,
        samples,
        shards,
    };
    write_json_atomic(&out.join("shards").join("manifest.json"), &m)?;
    Ok(m)
}
