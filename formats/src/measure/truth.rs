//! The ground truth a prediction is measured against: the dataset's level
//! meshes (checked against the SHA-256 their shards recorded), placed in a
//! sample's front frame.

use crate::frame::FrontFrame;
use crate::meta::SampleMeta;
use crate::Mesh;
use anyhow::{bail, Result};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Ground-truth level meshes by their path relative to OUT.
pub type LevelMeshes = BTreeMap<String, std::result::Result<Mesh, String>>;

/// Reads every level mesh in `wanted` (path relative to `root`, OUT ->
/// the SHA-256 the shards recorded), checking each against its SHA-256.
pub fn load_level_meshes(root: &Path, wanted: &BTreeMap<String, String>) -> LevelMeshes {
    load_level_meshes_with(wanted, |rel| {
        let path = root.join(rel);
        std::fs::read(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "ground-truth level mesh {} is missing (the level meshes are read from the shards folder's parent, {}; run the prep stage there)",
                    path.display(),
                    root.display()
                )
            } else {
                format!("{}: {e}", path.display())
            }
        }).map(|b| (b, path.display().to_string()))
    })
}

/// [`load_level_meshes`] with `read` giving a mesh's bytes and its name
/// from its relative path (a local file, a URL).
pub fn load_level_meshes_with<F>(wanted: &BTreeMap<String, String>, read: F) -> LevelMeshes
where
    F: Fn(&str) -> std::result::Result<(Vec<u8>, String), String> + Sync,
{
    let list: Vec<(&String, &String)> = wanted.iter().collect();
    list.par_iter()
        .map(|&(rel, sha)| {
            let r = (|| {
                let (bytes, name) = read(rel)?;
                let got = crate::hash::sha256_hex(&bytes);
                if &got != sha {
                    return Err(format!(
                        "ground-truth level mesh {name} has SHA-256 {got}, not the {sha} the shard was rendered from (re-run the render stage)"
                    ));
                }
                crate::io::parse_mesh(&bytes, &name).map_err(|e| e.to_string())
            })();
            (rel.clone(), r)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

/// The ground-truth mesh of a sample in its front frame.
pub fn ground_truth(meta: &SampleMeta, meshes: &LevelMeshes) -> Result<Mesh> {
    let level = match meshes.get(&meta.level_mesh) {
        Some(Ok(m)) => m,
        Some(Err(e)) => bail!("{e}"),
        None => bail!("level mesh {} was not loaded", meta.level_mesh),
    };
    Ok(FrontFrame::of_view(&meta.view).mesh(level))
}
