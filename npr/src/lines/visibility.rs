//! Exact visibility of line points by ray casting through the BVH
//! (DESIGN.md section 4): a point is visible when the ray from it to the eye
//! reaches the eye. The faces around the point's own face are left out and
//! hits closer than a fraction of a pixel footprint are ignored, so a line
//! is never hidden by the surface it lies on (at a contour the ray grazes
//! that surface). Lines are sampled every fraction of a pixel and cut where
//! the visibility changes.

use crate::lines::chain::Chain;
use crate::lines::segment::LineKind;
use crate::render::bvh::MeshBvh;
use crate::render::raster::Projector;
use glam::DVec3;
use rdsr_formats::{Camera, Mesh};
use serde::Serialize;

/// A visible polyline in pixel coordinates `[column, row]`, pixel centres
/// at integers (row 0 at the top).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Polyline {
    pub kind: LineKind,
    pub points: Vec<[f64; 2]>,
}

/// Visibility queries for one camera and object scale.
pub struct Visibility<'a> {
    mesh: &'a Mesh,
    bvh: &'a MeshBvh,
    /// The eye in object coordinates.
    eye: DVec3,
    /// Size of one pixel at unit distance (object and world alike: it is an angle).
    pixel_angle: f64,
    offset_px: f64,
    spacing_px: f64,
    proj: Projector,
    /// Image size: points outside it (with a margin) are not tested.
    width: f64,
    height: f64,
}

impl<'a> Visibility<'a> {
    pub fn new(mesh: &'a Mesh, bvh: &'a MeshBvh, cam: &Camera, scale: f64, spacing_px: f64, offset_px: f64) -> Self {
        let pixel_angle = 2.0 * (cam.fov_y_deg.to_radians() * 0.5).tan() / cam.height as f64;
        let eye = cam.frame().eye / scale;
        Self {
            mesh,
            bvh,
            eye,
            pixel_angle,
            offset_px,
            spacing_px,
            proj: Projector::new(cam, scale),
            width: cam.width as f64,
            height: cam.height as f64,
        }
    }

    /// Whether the point `p` of face `face` (object coordinates) sees the eye.
    pub fn visible(&self, p: DVec3, face: u32) -> bool {
        let d = self.eye - p;
        let dist = d.length();
        if !(dist > 0.0) {
            return false;
        }
        let own = self.mesh.faces[face as usize];
        let tmin = (self.offset_px * self.pixel_angle * dist) as f32;
        !self.bvh.occluded_ignoring(p, d / dist, tmin, dist as f32, |g| {
            self.mesh.faces[g as usize].iter().any(|v| own.contains(v))
        })
    }

    /// Pixel coordinates of an object point.
    pub fn project(&self, p: DVec3) -> [f64; 2] {
        let (x, y, _) = self.proj.project(p);
        [x, y]
    }

    /// Pixel coordinates of `p` when it is in front of the camera and
    /// within two pixels of the image, else `None` (nothing to draw there).
    fn on_screen(&self, p: DVec3) -> Option<[f64; 2]> {
        let (x, y, z) = self.proj.project(p);
        let m = 2.0;
        (z > 0.0 && x > -m && y > -m && x < self.width + m && y < self.height + m).then_some([x, y])
    }

    /// The visible parts of a chain, as polylines through the tested points
    /// (each part extended to half-way to its first hidden neighbour).
    /// Returns the parts and (points tested, points visible).
    pub fn visible_parts(&self, chain: &Chain) -> (Vec<Polyline>, usize, usize) {
        let mut samples: Vec<([f64; 2], bool)> = Vec::new();
        for (k, w) in chain.points.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let (pa, pb) = (self.project(a), self.project(b));
            let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
            // Bounded: a segment through the eye plane projects to any length.
            let cap = (4.0 * (self.width + self.height) / self.spacing_px) as usize;
            let n = if len.is_finite() { ((len / self.spacing_px).ceil() as usize).clamp(1, cap.max(1)) } else { 1 };
            let last = k + 2 == chain.points.len();
            for j in 0..n + usize::from(last) {
                let p = a.lerp(b, j as f64 / n as f64);
                match self.on_screen(p) {
                    Some(xy) => samples.push((xy, self.visible(p, chain.faces[k]))),
                    None => samples.push(([f64::NAN; 2], false)),
                }
            }
        }
        let tested = samples.iter().filter(|s| s.0[0].is_finite()).count();
        let shown = samples.iter().filter(|s| s.1).count();
        let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5];
        let mut parts = Vec::new();
        let mut i = 0;
        while i < samples.len() {
            if !samples[i].1 {
                i += 1;
                continue;
            }
            let start = i;
            while i < samples.len() && samples[i].1 {
                i += 1;
            }
            let mut pts: Vec<[f64; 2]> = Vec::with_capacity(i - start + 2);
            if start > 0 {
                pts.push(mid(samples[start - 1].0, samples[start].0));
            }
            pts.extend(samples[start..i].iter().map(|s| s.0));
            if i < samples.len() {
                pts.push(mid(samples[i - 1].0, samples[i].0));
            }
            // A hidden neighbour off screen has no midpoint.
            pts.retain(|p| p[0].is_finite() && p[1].is_finite());
            parts.push(Polyline { kind: chain.kind, points: pts });
        }
        (parts, tested, shown)
    }
}
