//! The sketch stage's per-object work: for each of the 3 levels, the mesh's
//! curvature once, then the line drawing of every front view, written as
//! `OUT/sketches/<object>.tar` (`<key>.sketch.png` per sample, which
//! `rdsr-render` puts into the shard) with `OUT/sketches/<object>.json`
//! recording the configuration, the inputs and the counts.

use crate::lines::config::NprConfig;
use crate::lines::curvature::CurvatureReport;
use crate::lines::sketch::{DrawStats, Lines, Sketcher};
use crate::stage::render::{read_level, sample_key, sketches_path, LEVELS};
use anyhow::{Context, Result};
use rayon::prelude::*;
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::hash::json_sha256;
use rdsr_formats::meta::{Generator, ViewsFile, SCHEMA_VERSION};
use rdsr_formats::png::encode_l8;
use rdsr_formats::shard::ShardWriter;
use rdsr_formats::stage::ObjectEntry;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// `OUT/sketches/<object>.json`.
pub fn sketches_meta_path(out: &Path, object: &str) -> PathBuf {
    out.join("sketches").join(format!("{object}.json"))
}

/// What one level's sketches were made from and how many lines they have.
#[derive(Debug, Clone, Serialize)]
pub struct LevelSketches {
    pub level: u32,
    pub level_sha256: String,
    pub vertices: usize,
    pub faces: usize,
    pub curvature: CurvatureReport,
    pub feature_size: f64,
    /// `threshold / feature_size^2` in object units.
    pub suggestive_threshold: f64,
    /// Sums over the level's views.
    pub totals: DrawStats,
    /// Views whose sketch has no line pixel.
    pub empty_views: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct SketchesMeta {
    pub schema_version: u32,
    pub object: String,
    pub lines: Lines,
    pub config: NprConfig,
    pub config_sha256: String,
    pub levels: Vec<LevelSketches>,
    pub generator: Generator,
}

fn add(a: &mut DrawStats, b: &DrawStats) {
    a.contour_segments += b.contour_segments;
    a.suggestive_segments += b.suggestive_segments;
    a.chains += b.chains;
    a.polylines += b.polylines;
    a.points_tested += b.points_tested;
    a.points_visible += b.points_visible;
    a.line_pixels += b.line_pixels;
}

/// Draws every level and front view of one object; returns the tar's path.
pub fn sketch_object(entry: &ObjectEntry, out: &Path, cfg: &NprConfig) -> Result<PathBuf> {
    let views_file = out.join("views").join(format!("{}.json", entry.object));
    let bytes = std::fs::read(&views_file)
        .with_context(|| format!("{}: views output missing (views failed?)", views_file.display()))?;
    let views: ViewsFile =
        serde_json::from_slice(&bytes).with_context(|| format!("{}: cannot parse", views_file.display()))?;
    let prep = out.join("prep").join(&entry.object);
    let mut writer = ShardWriter::new();
    let mut levels = Vec::new();
    for level in 0..LEVELS {
        // The stored (angle-weighted) normals are the renderer's; the curvature
        // fit uses Max-weighted ones of the same f32 positions.
        let (mesh, _, level_sha256) = read_level(&prep.join(format!("level{level}.ply")))?;
        let (vertices, faces) = (mesh.positions.len(), mesh.faces.len());
        let sk = Sketcher::new(mesh, cfg);
        let drawn: Vec<(String, Vec<u8>, DrawStats)> = views
            .views
            .par_iter()
            .map(|v| {
                let cam = &v.front.camera;
                let d = sk.draw(cam, v.object_scale, Lines::All);
                (sample_key(&entry.object, level, v.view), encode_l8(&d.image, cam.width, cam.height), d.stats)
            })
            .collect();
        let mut totals = DrawStats::default();
        for (key, png, stats) in drawn.iter() {
            writer.add_sample(key, &[("sketch.png", png.clone())]);
            add(&mut totals, stats);
        }
        levels.push(LevelSketches {
            level,
            level_sha256,
            vertices,
            faces,
            curvature: sk.report(),
            feature_size: sk.feature_size,
            suggestive_threshold: sk.sc_threshold,
            totals,
            empty_views: drawn.iter().filter(|d| d.2.line_pixels == 0).count(),
        });
    }
    let meta = SketchesMeta {
        schema_version: SCHEMA_VERSION,
        object: entry.object.clone(),
        lines: Lines::All,
        config: cfg.clone(),
        config_sha256: json_sha256(cfg),
        levels,
        generator: Generator::new("rdsr-npr"),
    };
    write_json_atomic(&sketches_meta_path(out, &entry.object), &meta)?;
    // The tar last: its presence means the object is done.
    let path = sketches_path(out, &entry.object);
    write_atomic(&path, &writer.finish())?;
    Ok(path)
}
