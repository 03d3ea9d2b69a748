//! The per-object work of the two stages: `rdsr-prep` (load, validate,
//! clean, normalise, smooth, write the three levels and `meta.json`) and
//! `rdsr-views` (PCA of level 0 and the 36 front views).

use crate::bilateral::BilateralFilter;
use crate::collection::Collection;
use crate::config::PrepConfig;
use crate::normalise::normalise;
use crate::pca::pca;
use crate::views::views;
use glam::DVec3;
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::clean::clean;
use rdsr_formats::hash::{json_sha256, sha256_hex};
use rdsr_formats::io::{parse_mesh, MeshFormat};
use rdsr_formats::meta::{Generator, LevelMeta, ObjectMeta, Source, ViewsFile, SCHEMA_VERSION};
use rdsr_formats::stage::ObjectEntry;
use rdsr_formats::topology::topology;
use rdsr_formats::Mesh;
use std::path::{Path, PathBuf};

/// `OUT/prep/<object>/`.
pub fn prep_dir(out: &Path, object: &str) -> PathBuf {
    out.join("prep").join(object)
}

/// `OUT/prep/<object>/meta.json`, written last: its presence means done.
pub fn meta_path(out: &Path, object: &str) -> PathBuf {
    prep_dir(out, object).join("meta.json")
}

/// `OUT/views/<object>.json`.
pub fn views_path(out: &Path, object: &str) -> PathBuf {
    out.join("views").join(format!("{object}.json"))
}

/// Reads `meta.json` of an object, if it is there and parses.
pub fn read_meta(out: &Path, object: &str) -> Option<ObjectMeta> {
    let bytes = std::fs::read(meta_path(out, object)).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// Mean angle in degrees between corresponding face normals.
fn mean_normal_angle_deg(a: &Mesh, b: &Mesh) -> f64 {
    let (na, nb) = (a.face_normals(), b.face_normals());
    let sum: f64 = na.iter().zip(&nb).map(|(x, y)| x.dot(*y).clamp(-1.0, 1.0).acos().to_degrees()).sum();
    sum / na.len().max(1) as f64
}

/// Binary PLY bytes of a level: f32 positions and the angle-weighted
/// normals of those f32 positions, so every reader sees the same mesh.
fn level_bytes(mesh: &Mesh, object: &str, level: u32) -> (Mesh, Vec<u8>) {
    let m = mesh.rounded_to_f32();
    let normals = m.vertex_normals();
    let mut bytes = Vec::new();
    let comments = [format!("rdsr level {level} of {object}"), format!("generator rdsr {}", env!("CARGO_PKG_VERSION"))];
    rdsr_formats::ply::write_ply(&m, Some(&normals), &comments, &mut bytes).expect("in-memory write");
    (m, bytes)
}

/// Whether the recorded outputs of `entry` match this source and config.
pub fn prep_is_current(out: &Path, entry: &ObjectEntry, source_sha: &str, config_sha: &str) -> bool {
    let Some(m) = read_meta(out, &entry.object) else { return false };
    m.source.sha256 == source_sha
        && m.config_sha256 == config_sha
        && m.generator == Generator::new("rdsr-prep")
        && m.split == entry.split
        && m.levels.iter().all(|l| prep_dir(out, &entry.object).join(&l.file).is_file())
}

/// Prepares one object. With `force` false an object whose outputs are
/// current (same source hash, config hash, generator and split) is left
/// alone and only its `meta.json` is touched, so make sees it as up to date.
pub fn prep_object(
    col: &Collection,
    entry: &ObjectEntry,
    cfg: &PrepConfig,
    out: &Path,
    force: bool,
) -> Result<(), String> {
    let bytes = col.read(&entry.path).map_err(|e| format!("{e:#}"))?;
    let source_sha = sha256_hex(&bytes);
    let section = cfg.prep_section();
    let config_sha = json_sha256(&section);
    if !force && prep_is_current(out, entry, &source_sha, &config_sha) {
        let f = std::fs::File::options().append(true).open(meta_path(out, &entry.object)).map_err(|e| e.to_string())?;
        f.set_modified(std::time::SystemTime::now()).map_err(|e| e.to_string())?;
        return Ok(());
    }
    let name = format!("{}: {}", col.arg, entry.path);
    let raw = parse_mesh(&bytes, &name).map_err(|e| e.to_string())?;
    let (mesh, cleaning) = clean(&raw, &name).map_err(|e| e.to_string())?;
    let source_topology = topology(&raw);
    let topo = topology(&mesh);
    let counted = [
        (cleaning.degenerate_faces_flipped, "degenerate (zero-area) cap faces resolved by edge flips"),
        (cleaning.degenerate_faces_removed, "degenerate (zero-area) faces removed"),
        (cleaning.unreferenced_vertices_removed, "unreferenced vertices removed"),
        (topo.non_manifold_edges, "non-manifold edges (more than two faces)"),
        (topo.boundary_edges, "boundary edges (open mesh)"),
        (topo.inconsistently_oriented_edges, "inconsistently oriented edges"),
    ];
    let mut warnings: Vec<String> =
        counted.iter().filter(|(n, _)| *n > 0).map(|(n, what)| format!("{n} {what}")).collect();
    if topo.components > 1 {
        warnings.push(format!("{} connected components", topo.components));
    }
    let (level0, normalisation) = normalise(&mesh);
    if topo.closed && level0.signed_volume() < 0.0 {
        warnings.push("negative enclosed volume: faces are oriented inwards".into());
    }
    let dir = prep_dir(out, &entry.object);
    let mut levels = Vec::with_capacity(3);
    let (l0, b0) = level_bytes(&level0, &entry.object, 0);
    let filter = BilateralFilter::new(&l0);
    let mut smoothed = Vec::new();
    for (k, params) in cfg.levels().into_iter().enumerate() {
        let (m, b) = level_bytes(&filter.run(params), &entry.object, k as u32 + 1);
        smoothed.push((m, b, Some(serde_json::to_value(params).unwrap())));
    }
    let mut meshes = vec![(l0.clone(), b0, None)];
    meshes.extend(smoothed);
    for (k, (m, b, params)) in meshes.iter().enumerate() {
        if m.positions.iter().any(|p| !p.is_finite()) {
            return Err(format!("{name}: level {k} has non-finite vertices after smoothing"));
        }
        let file = format!("level{k}.ply");
        write_atomic(&dir.join(&file), b).map_err(|e| e.to_string())?;
        let max_displacement = m
            .positions
            .iter()
            .zip(&meshes[0].0.positions)
            .map(|(a, b): (&DVec3, &DVec3)| a.distance(*b))
            .fold(0.0, f64::max);
        levels.push(LevelMeta {
            level: k as u32,
            file,
            sha256: sha256_hex(b),
            vertices: m.positions.len(),
            faces: m.faces.len(),
            area: m.area(),
            volume: m.signed_volume(),
            smoothing: params.clone(),
            mean_normal_change_deg: mean_normal_angle_deg(m, &meshes[0].0),
            max_displacement,
        });
    }
    let meta = ObjectMeta {
        schema_version: SCHEMA_VERSION,
        generator: Generator::new("rdsr-prep"),
        object: entry.object.clone(),
        category: entry.category.clone(),
        split: entry.split.clone(),
        source: Source {
            collection: col.arg.clone(),
            path: entry.path.clone(),
            sha256: source_sha,
            format: MeshFormat::from_name(&entry.path).map(|f| f.as_str()).unwrap_or("").to_string(),
        },
        config_sha256: config_sha,
        config: serde_json::to_value(&section).unwrap(),
        normalisation,
        source_topology,
        topology: topo,
        cleaning,
        levels,
        warnings,
    };
    write_json_atomic(&meta_path(out, &entry.object), &meta).map_err(|e| e.to_string())
}

/// Computes the PCA frame and the views of one prepared object.
pub fn views_object(entry: &ObjectEntry, cfg: &PrepConfig, out: &Path) -> Result<(), String> {
    let l0 = prep_dir(out, &entry.object).join("level0.ply");
    let bytes = std::fs::read(&l0).map_err(|e| {
        let why = std::fs::read(rdsr_formats::stage::failure_path(out, "prep", &entry.object))
            .ok()
            .and_then(|b| serde_json::from_slice::<rdsr_formats::summary::Failure>(&b).ok())
            .map(|f| format!(" (prep failed: {})", f.error))
            .unwrap_or_default();
        format!("{}: {e}{why}", l0.display())
    })?;
    let mesh = rdsr_formats::ply::parse_ply(&bytes, &l0.display().to_string()).map_err(|e| e.to_string())?;
    let frame = pca(&mesh);
    let (viewpoints, views) = views(&frame, &cfg.views);
    let file = ViewsFile {
        schema_version: SCHEMA_VERSION,
        generator: Generator::new("rdsr-views"),
        object: entry.object.clone(),
        level0_sha256: sha256_hex(&bytes),
        config_sha256: json_sha256(&cfg.views),
        config: serde_json::to_value(&cfg.views).unwrap(),
        pca: frame,
        viewpoints,
        views,
    };
    write_json_atomic(&views_path(out, &entry.object), &file).map_err(|e| e.to_string())
}
