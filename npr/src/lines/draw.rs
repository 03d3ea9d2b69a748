//! `rdsr-npr draw` and `rdsr-npr curvature` on user files: any OFF/OBJ/PLY
//! mesh in its own coordinates and a camera JSON (DESIGN.md section 3), with
//! errors that name the file and what is wrong, and atomic outputs.

use crate::lines::config::NprConfig;
use crate::lines::sketch::{Drawing, Lines, Sketcher};
use crate::lines::svg::svg;
use anyhow::{anyhow, bail, Context, Result};
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::png::encode_l8;
use rdsr_formats::{Camera, Mesh};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Largest image side `draw` accepts (a typo in a camera file must not allocate gigabytes).
pub const MAX_SIDE: u32 = 8192;

/// Reads and cleans a mesh (degenerate faces removed, caps flipped).
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    let name = path.display().to_string();
    let raw = rdsr_formats::io::read_mesh(path)?;
    let (mesh, _) = rdsr_formats::clean::clean(&raw, &name)?;
    if mesh.faces.is_empty() {
        bail!("{name}: no faces left after removing degenerate ones");
    }
    Ok(mesh)
}

/// Reads and validates a camera JSON file.
pub fn load_camera(path: &Path) -> Result<Camera> {
    let name = path.display();
    let text = std::fs::read(path).with_context(|| format!("{name}"))?;
    let cam: Camera = serde_json::from_slice(&text).map_err(|e| anyhow!("{name}: not a camera: {e}"))?;
    cam.validate().map_err(|e| anyhow!("{name}: {e}"))?;
    if cam.width > MAX_SIDE || cam.height > MAX_SIDE {
        bail!("{name}: image size {}x{} is above the limit of {MAX_SIDE} per side", cam.width, cam.height);
    }
    Ok(cam)
}

/// Seconds spent in each phase of one `draw`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DrawTimes {
    /// Reading, parsing and cleaning the mesh and the camera.
    pub read_s: f64,
    /// Everything the views of a mesh share: normals, curvature, derivative tensor, creases, BVH.
    pub prepare_s: f64,
    /// The view itself: fields, lines, visibility, strokes.
    pub draw_s: f64,
}

/// Draws `mesh_path` seen by the camera of `camera_path` into `out` (binary
/// PNG, 255 line on 0) and optionally `svg_out`.
pub fn draw_files(
    mesh_path: &Path,
    camera_path: &Path,
    out: &Path,
    svg_out: Option<&Path>,
    lines: Lines,
    cfg: &NprConfig,
) -> Result<(Drawing, Sketcher, DrawTimes)> {
    let t = Instant::now();
    let cam = load_camera(camera_path)?;
    let mesh = load_mesh(mesh_path)?;
    let read_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let sk = Sketcher::new(mesh, cfg);
    let prepare_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let d = sk.draw(&cam, 1.0, lines);
    let draw_s = t.elapsed().as_secs_f64();
    write_atomic(out, &encode_l8(&d.image, d.width, d.height)).with_context(|| format!("{}", out.display()))?;
    if let Some(p) = svg_out {
        write_atomic(p, svg(&d.polylines, d.width, d.height, cfg.raster.width_px).as_bytes())
            .with_context(|| format!("{}", p.display()))?;
    }
    Ok((d, sk, DrawTimes { read_s, prepare_s, draw_s }))
}

/// Per-vertex curvature of a mesh, as `rdsr-npr curvature` writes it.
#[derive(Serialize)]
pub struct CurvatureFile {
    /// The cleaned mesh the values belong to (vertex order of the file).
    pub positions: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    pub normals: Vec<[f64; 3]>,
    pub point_areas: Vec<f64>,
    pub k1: Vec<f64>,
    pub k2: Vec<f64>,
    pub pdir1: Vec<[f64; 3]>,
    pub pdir2: Vec<[f64; 3]>,
    pub dcurv: Vec<[f64; 4]>,
    pub feature_size: f64,
    pub report: crate::lines::curvature::CurvatureReport,
}

/// Writes the curvature of `mesh_path` as JSON to `out`.
pub fn curvature_file(mesh_path: &Path, out: &Path, cfg: &NprConfig) -> Result<CurvatureFile> {
    let mesh = load_mesh(mesh_path)?;
    let sk = Sketcher::new(mesh, cfg);
    let c = &sk.curvature;
    let v3 = |v: &[glam::DVec3]| v.iter().map(|x| x.to_array()).collect::<Vec<_>>();
    let f = CurvatureFile {
        positions: v3(&sk.mesh.positions),
        faces: sk.mesh.faces.clone(),
        normals: v3(&c.normals),
        point_areas: c.point_areas.clone(),
        k1: c.k1.clone(),
        k2: c.k2.clone(),
        pdir1: v3(&c.pdir1),
        pdir2: v3(&c.pdir2),
        dcurv: c.dcurv.clone(),
        feature_size: sk.feature_size,
        report: c.report,
    };
    write_json_atomic(out, &f).with_context(|| format!("{}", out.display()))?;
    Ok(f)
}
