//! The render stage's per-object work: for each of the 3 levels and 36
//! front views, the normal map, depth, mask and six silhouettes (plus the
//! sketch when the NPR stage made one), written as one WebDataset shard
//! `shards/<split>/<object>.tar` (DESIGN.md section 5).

use crate::render::bvh::MeshBvh;
use crate::render::raster::{silhouette, Culling};
use crate::render::raycast::{render_front, DepthMapping};
use anyhow::{anyhow, Context, Result};
use rayon::prelude::*;
use rdsr_formats::atomic::write_atomic;
use rdsr_formats::hash::sha256_hex;
use rdsr_formats::meta::{Generator, ObjectMeta, SampleMeta, ViewsFile, SCHEMA_VERSION};
use rdsr_formats::png::{encode_l16, encode_l8, encode_rgb8};
use rdsr_formats::shard::{read_shard, ShardWriter};
use rdsr_formats::stage::ObjectEntry;
use rdsr_formats::Mesh;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Number of smoothing levels.
pub const LEVELS: u32 = 3;

/// `<object>_l<level>_v<view, two digits>`.
pub fn sample_key(object: &str, level: u32, view: usize) -> String {
    format!("{object}_l{level}_v{view:02}")
}

/// `OUT/shards/<split>/<object>.tar`.
pub fn shard_path(out: &Path, entry: &ObjectEntry) -> PathBuf {
    out.join("shards").join(&entry.split).join(format!("{}.tar", entry.object))
}

/// `OUT/sketches/<object>.tar`: the NPR stage's output, `<key>.sketch.png` per sample.
pub fn sketches_path(out: &Path, object: &str) -> PathBuf {
    out.join("sketches").join(format!("{object}.tar"))
}

/// The depth range covering any object in the unit sphere at any of the
/// view scales: `distance -+ max scale`.
pub fn depth_mapping(views: &ViewsFile) -> DepthMapping {
    let distance = views.config["distance"].as_f64().unwrap_or(3.0);
    let max_scale = views.views.iter().map(|v| v.object_scale).fold(0.0, f64::max);
    DepthMapping { z_min: distance - max_scale, z_max: distance + max_scale }
}

fn read_json<T: serde::de::DeserializeOwned>(p: &Path) -> Result<T> {
    let b = std::fs::read(p).with_context(|| format!("{}", p.display()))?;
    serde_json::from_slice(&b).with_context(|| format!("{}: cannot parse", p.display()))
}

/// A level mesh with its stored vertex normals.
pub fn read_level(path: &Path) -> Result<(Mesh, Vec<glam::DVec3>, String)> {
    let bytes = std::fs::read(path).with_context(|| format!("{}", path.display()))?;
    let name = path.display().to_string();
    let mesh = rdsr_formats::ply::parse_ply(&bytes, &name)?;
    let normals =
        rdsr_formats::ply::read_ply_normals(&bytes, &name)?.ok_or_else(|| anyhow!("{name}: no vertex normals"))?;
    Ok((mesh, normals, sha256_hex(&bytes)))
}

/// Renders every sample of one object and writes its shard; returns the path.
pub fn render_object(entry: &ObjectEntry, out: &Path) -> Result<PathBuf> {
    let prep = out.join("prep").join(&entry.object);
    let meta: ObjectMeta = read_json(&prep.join("meta.json")).context("prep output missing (prep failed?)")?;
    let views: ViewsFile = read_json(&out.join("views").join(format!("{}.json", entry.object)))
        .context("views output missing (views failed?)")?;
    let depth = depth_mapping(&views);
    let depth_json = serde_json::json!({
        "encoding": "value = 1 + round((z - z_min) / (z_max - z_min) * 65534), 0 = background; z = camera-space distance along -z (world units)",
        "z_min": depth.z_min, "z_max": depth.z_max, "background": 0,
    });
    let sketches: HashMap<String, Vec<u8>> = match read_shard(&sketches_path(out, &entry.object)) {
        Ok(samples) => {
            samples.into_iter().filter_map(|s| s.get("sketch.png").map(|b| (s.key.clone(), b.to_vec()))).collect()
        }
        Err(_) if !sketches_path(out, &entry.object).exists() => HashMap::new(),
        Err(e) => return Err(e.into()),
    };
    let mut writer = ShardWriter::new();
    for level in 0..LEVELS {
        let file = format!("level{level}.ply");
        let (mesh, normals, level_sha) = read_level(&prep.join(&file))?;
        let bvh = MeshBvh::new(&mesh);
        let culling = Culling::for_mesh(&meta.topology, mesh.signed_volume());
        let samples: Vec<(String, Vec<(&str, Vec<u8>)>)> = views
            .views
            .par_iter()
            .map(|v| {
                let key = sample_key(&entry.object, level, v.view);
                let cam = &v.front.camera;
                let (w, h) = (cam.width, cam.height);
                let front = render_front(&bvh, &mesh, &normals, cam, v.object_scale, &depth);
                let sketch = sketches.get(&key).cloned();
                let sm = SampleMeta {
                    schema_version: SCHEMA_VERSION,
                    key: key.clone(),
                    object: entry.object.clone(),
                    category: entry.category.clone(),
                    split: entry.split.clone(),
                    level,
                    view: v.clone(),
                    depth: depth_json.clone(),
                    normal_encoding: "RGB8 = round((n + 1) / 2 * 255), n = camera-space unit shading normal (x right, y up, z towards the viewer); background 0".into(),
                    level_mesh: format!("prep/{}/{file}", entry.object),
                    level_sha256: level_sha.clone(),
                    normalisation: meta.normalisation,
                    pca: views.pca.clone(),
                    source: meta.source.clone(),
                    has_sketch: sketch.is_some(),
                    generator: Generator::new("rdsr-render"),
                };
                let mut json = serde_json::to_vec_pretty(&sm).expect("serialisable");
                json.push(b'\n');
                let mut members: Vec<(&str, Vec<u8>)> = vec![
                    ("depth.png", encode_l16(&front.depth, w, h)),
                    ("json", json),
                    ("mask.png", encode_l8(&front.mask, w, h)),
                    ("normal.png", encode_rgb8(&front.normal, w, h)),
                    ("sil0.png", encode_l8(&front.mask, w, h)),
                ];
                const SIL: [&str; 6] = ["sil0.png", "sil1.png", "sil2.png", "sil3.png", "sil4.png", "sil5.png"];
                for (k, c) in v.silhouettes.iter().enumerate().skip(1) {
                    members.push((SIL[k], encode_l8(&silhouette(&mesh, &c.camera, v.object_scale, culling), w, h)));
                }
                if let Some(s) = sketch {
                    members.push(("sketch.png", s));
                }
                (key, members)
            })
            .collect();
        for (key, members) in &samples {
            writer.add_sample(key, members);
        }
    }
    let path = shard_path(out, entry);
    write_atomic(&path, &writer.finish())?;
    Ok(path)
}
