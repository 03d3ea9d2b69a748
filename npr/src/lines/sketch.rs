//! A mesh prepared for line drawing (curvature, derivative tensor, feature
//! size and BVH, computed once per mesh) and the drawing of one view:
//! occluding and suggestive contours, chained, made visible by ray casting
//! and rasterised to a binary image (DESIGN.md section 4).

use crate::lines::chain::{chain, Chain};
use crate::lines::config::NprConfig;
use crate::lines::contours::occluding_contours;
use crate::lines::creases::{creases, Creases};
use crate::lines::curvature::{max_weighted_normals, Curvature, CurvatureReport};
use crate::lines::perview::{view_fields, ViewFields};
use crate::lines::segment::{LineKind, Segment};
use crate::lines::strokes::rasterise;
use crate::lines::suggestive::suggestive_contours;
use crate::lines::visibility::{Polyline, Visibility};
use crate::render::bvh::MeshBvh;
use glam::DVec3;
use rdsr_formats::{Camera, Mesh};
use serde::Serialize;

/// Which lines to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Lines {
    /// Occluding contours only.
    Contours,
    /// Suggestive contours only.
    Suggestive,
    /// Both (the dataset's sketches).
    All,
}

impl Lines {
    fn wants(self, kind: LineKind) -> bool {
        matches!(
            (self, kind),
            (Lines::All, _) | (Lines::Contours, LineKind::Contour) | (Lines::Suggestive, LineKind::Suggestive)
        )
    }
}

/// Counts of one drawing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DrawStats {
    pub contour_segments: usize,
    pub suggestive_segments: usize,
    pub chains: usize,
    pub polylines: usize,
    pub points_tested: usize,
    pub points_visible: usize,
    pub line_pixels: usize,
}

/// One view's drawing.
#[derive(Debug, Clone)]
pub struct Drawing {
    pub width: u32,
    pub height: u32,
    /// Visible polylines, pixel coordinates.
    pub polylines: Vec<Polyline>,
    /// Row-major binary image: 255 line, 0 background.
    pub image: Vec<u8>,
    pub stats: DrawStats,
}

/// A mesh with everything the views share.
pub struct Sketcher {
    pub mesh: Mesh,
    pub curvature: Curvature,
    pub bvh: MeshBvh,
    /// Smooth fans and sharp edges for the occluding contour.
    pub creases: Creases,
    /// rtsc's feature size (object units).
    pub feature_size: f64,
    /// The suggestive threshold in object units: `threshold / feature_size^2`.
    pub sc_threshold: f64,
    pub config: NprConfig,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// Radius of the sphere about the bounding-box centre through the farthest vertex.
fn bounding_radius(mesh: &Mesh) -> f64 {
    let (lo, hi) = mesh.bounds();
    let c = (lo + hi) * 0.5;
    mesh.positions.iter().map(|p| (*p - c).length()).fold(0.0, f64::max)
}

impl Sketcher {
    /// Prepares `mesh` with Max-weighted vertex normals (the ones the curvature fit wants).
    pub fn new(mesh: Mesh, config: &NprConfig) -> Self {
        let n = max_weighted_normals(&mesh);
        Self::with_normals(mesh, &n, config)
    }

    /// Prepares `mesh` with the given unit vertex normals (same length).
    pub fn with_normals(mesh: Mesh, normals: &[DVec3], config: &NprConfig) -> Self {
        let curvature = Curvature::compute(&mesh, normals);
        let s = &config.suggestive;
        let feature_size = curvature.feature_size(
            bounding_radius(&mesh),
            s.feature_size_percentile,
            s.feature_size_mult,
            s.feature_size_max,
        );
        let bvh = MeshBvh::for_few_rays(&mesh);
        let creases = creases(&mesh, config.contours.crease_angle_deg);
        Self {
            mesh,
            curvature,
            bvh,
            creases,
            feature_size,
            sc_threshold: s.threshold / (feature_size * feature_size),
            config: config.clone(),
        }
    }

    pub fn report(&self) -> CurvatureReport {
        self.curvature.report
    }

    /// The per-vertex fields for `cam` looking at the object scaled by `scale`.
    pub fn fields(&self, cam: &Camera, scale: f64) -> ViewFields {
        view_fields(&self.mesh, &self.curvature, cam.frame().eye / scale, self.sc_threshold)
    }

    /// The line segments of the view (before visibility) for the eye at
    /// `eye` (object coordinates) with its `fields`.
    pub fn segments(&self, eye: DVec3, fields: &ViewFields, lines: Lines) -> Vec<Segment> {
        let mut s = Vec::new();
        if lines.wants(LineKind::Contour) {
            s.extend(occluding_contours(&self.mesh, &self.creases, eye, fields));
        }
        if lines.wants(LineKind::Suggestive) {
            s.extend(suggestive_contours(&self.mesh, fields));
        }
        s
    }

    /// The chained lines of the view (before visibility).
    pub fn chains(&self, cam: &Camera, scale: f64, lines: Lines) -> Vec<Chain> {
        chain(&self.segments(cam.frame().eye / scale, &self.fields(cam, scale), lines))
    }

    /// Draws the view of `cam` of the object scaled by `scale` about the origin.
    pub fn draw(&self, cam: &Camera, scale: f64, lines: Lines) -> Drawing {
        let fields = self.fields(cam, scale);
        let segments = self.segments(cam.frame().eye / scale, &fields, lines);
        let mut stats = DrawStats {
            contour_segments: segments.iter().filter(|s| s.kind == LineKind::Contour).count(),
            suggestive_segments: segments.iter().filter(|s| s.kind == LineKind::Suggestive).count(),
            ..Default::default()
        };
        let chains = chain(&segments);
        stats.chains = chains.len();
        let v = &self.config.visibility;
        let vis = Visibility::new(&self.mesh, &self.bvh, cam, scale, v.sample_spacing_px, v.offset_px);
        let mut polylines = Vec::new();
        let min_len = self.config.raster.min_length_px;
        for c in &chains {
            // Whole lines shorter than min_len on screen are specks (tiny folds); visible
            // pieces of longer lines are always kept, so a silhouette is never thinned out.
            let length: f64 = c.points.windows(2).map(|w| dist(vis.project(w[0]), vis.project(w[1]))).sum();
            if length < min_len {
                continue;
            }
            let (parts, tested, shown) = vis.visible_parts(c);
            stats.points_tested += tested;
            stats.points_visible += shown;
            polylines.extend(parts);
        }
        stats.polylines = polylines.len();
        let image = rasterise(&polylines, cam.width, cam.height, &self.config.raster);
        stats.line_pixels = image.iter().filter(|&&p| p != 0).count();
        Drawing { width: cam.width, height: cam.height, polylines, image, stats }
    }
}
