//! Checks that a zoo mesh is what the pipeline expects (closed, genus 0,
//! outward, unfolded, with concave regions and clear principal axes); the
//! generator refuses to write a mesh that fails them and the tests rerun
//! them on the committed files.

use crate::profile::simple_polyline;
use crate::shape::{Object, Shape};
use glam::{DMat3, DVec3};
use rdsr_formats::topology::{topology, Topology};
use rdsr_formats::Mesh;
use std::f64::consts::PI;

/// Smallest interior angle of any face, in degrees.
pub const MIN_ANGLE_DEG: f64 = 2.0;
/// Smallest share of vertices in concave regions (see [`Report::concave_fraction`]).
pub const MIN_CONCAVE_FRACTION: f64 = 0.05;
/// Mean curvature times bounding radius below which a vertex counts as concave
/// (a sphere has +1 everywhere).
pub const CONCAVE_CURVATURE: f64 = -0.2;
/// Smallest ratio between consecutive principal second moments.
pub const MIN_EIGEN_RATIO: f64 = 1.1;
/// Smallest largest off-diagonal second moment relative to the largest
/// diagonal one: the principal axes are not the coordinate axes.
pub const MIN_OFF_AXIS: f64 = 0.05;

/// Measurements of one mesh against the smooth surface it samples.
#[derive(Debug, Clone)]
pub struct Report {
    pub topology: Topology,
    pub volume: f64,
    pub min_angle_deg: f64,
    /// Smallest cosine between a face normal and the smooth surface's normal
    /// at the face's centre: positive means no face is folded over.
    pub min_smooth_dot: f64,
    /// Star-shaped objects: smallest cosine between a face normal and the
    /// direction from the centre to the face.
    pub min_radial_dot: Option<f64>,
    /// Star-shaped objects: solid angle of all faces seen from the centre,
    /// in turns; 1 with every face facing away means the faces cover the
    /// sphere of directions exactly once, so the mesh does not self-intersect.
    pub solid_angle_turns: Option<f64>,
    /// Surfaces of revolution: whether the surface's curve in each of 90
    /// half-planes through the axis is simple and off the axis but at its
    /// ends, which makes the (ribbed) surface of revolution embedded.
    pub meridians_simple: Option<bool>,
    /// Share of vertices whose discrete (cotangent) mean curvature times the
    /// bounding radius is below [`CONCAVE_CURVATURE`]: valleys and pits.
    pub concave_fraction: f64,
    /// Ratios of the area-weighted principal second moments, largest to middle and middle to smallest.
    pub eigen_ratios: [f64; 2],
    /// Largest off-diagonal second moment relative to the largest diagonal one.
    pub off_axis: f64,
}

impl Report {
    /// Every failed requirement, in words; empty when the mesh is fine.
    pub fn problems(&self) -> Vec<String> {
        let t = &self.topology;
        let mut p = Vec::new();
        let mut need = |ok: bool, what: String| {
            if !ok {
                p.push(what)
            }
        };
        need(
            t.closed && t.edge_manifold,
            format!("{} boundary and {} non-manifold edges", t.boundary_edges, t.non_manifold_edges),
        );
        need(t.components == 1, format!("{} components", t.components));
        need(t.genus == Some(0), format!("genus {:?}", t.genus));
        need(
            t.inconsistently_oriented_edges == 0,
            format!("{} inconsistently oriented edges", t.inconsistently_oriented_edges),
        );
        need(self.volume > 0.0, format!("signed volume {}", self.volume));
        need(self.min_angle_deg >= MIN_ANGLE_DEG, format!("smallest face angle {:.3} deg", self.min_angle_deg));
        need(
            self.min_smooth_dot > 0.0,
            format!("a face normal is {:.3} against the surface normal", self.min_smooth_dot),
        );
        if let Some(d) = self.min_radial_dot {
            need(d > 0.0, format!("a face normal is {d:.3} against the radial direction"));
        }
        if let Some(w) = self.solid_angle_turns {
            need((w - 1.0).abs() < 1e-6, format!("faces cover {w} turns of directions"));
        }
        if let Some(simple) = self.meridians_simple {
            need(simple, "a meridian curve touches itself or the axis".into());
        }
        need(
            self.concave_fraction >= MIN_CONCAVE_FRACTION,
            format!("only {:.3} of vertices concave", self.concave_fraction),
        );
        need(
            self.eigen_ratios.iter().all(|&r| r >= MIN_EIGEN_RATIO),
            format!("principal moment ratios {:?}", self.eigen_ratios),
        );
        need(self.off_axis >= MIN_OFF_AXIS, format!("principal axes nearly axis-aligned ({:.3})", self.off_axis));
        p
    }
}

/// Measures `mesh`, which has the faces of `obj.sphere()` (generated, or read back from its file).
pub fn check(obj: &Object, mesh: &Mesh) -> Report {
    let sphere = obj.sphere();
    assert_eq!(sphere.faces, mesh.faces, "{}: faces differ from the icosphere's", obj.path());
    let normals = mesh.face_normals();
    let mut min_angle = f64::MAX;
    let mut min_smooth: f64 = 1.0;
    for (f, n) in normals.iter().enumerate() {
        let p = mesh.corners(f);
        for k in 0..3 {
            let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
            min_angle = min_angle.min(a.angle_between(b).to_degrees());
        }
        let [a, b, c] = sphere.corners(f);
        min_smooth = min_smooth.min(n.dot(obj.smooth_normal((a + b + c).normalize())));
    }
    let (min_radial, turns) = match obj.star_centre() {
        None => (None, None),
        Some(o) => {
            let mut dot: f64 = 1.0;
            let mut solid = 0.0;
            for (f, n) in normals.iter().enumerate() {
                let [a, b, c] = mesh.corners(f).map(|p| p - o);
                dot = dot.min(n.dot(((a + b + c) / 3.0).normalize()));
                solid += solid_angle(a, b, c);
            }
            (Some(dot), Some(solid / (4.0 * PI)))
        }
    };
    let meridians_simple = match &obj.shape {
        Shape::Revolution(r) => Some((0..90).all(|k| simple_polyline(&r.meridian(2.0 * PI * k as f64 / 90.0, 4096)))),
        Shape::Radial(_) => None,
    };
    let (eigen_ratios, off_axis, radius) = moments(mesh);
    Report {
        topology: topology(mesh),
        volume: mesh.signed_volume(),
        min_angle_deg: min_angle,
        min_smooth_dot: min_smooth,
        min_radial_dot: min_radial,
        solid_angle_turns: turns,
        meridians_simple,
        concave_fraction: concave_fraction(mesh, radius),
        eigen_ratios,
        off_axis,
    }
}

/// Signed solid angle of triangle (a, b, c) seen from the origin (Van Oosterom and Strackee 1983).
fn solid_angle(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * num.atan2(den)
}

/// Mean curvature at every vertex from the cotangent Laplacian:
/// H = -(L p) . n / 2 with L the cotangent Laplacian over barycentric areas.
pub fn mean_curvature(mesh: &Mesh) -> Vec<f64> {
    let n = mesh.positions.len();
    let mut lap = vec![DVec3::ZERO; n];
    let mut area = vec![0.0; n];
    for f in 0..mesh.faces.len() {
        let idx = mesh.faces[f];
        let p = mesh.corners(f);
        let a = 0.5 * mesh.face_cross(f).length();
        for k in 0..3 {
            // The angle at corner k weighs the opposite edge (i, j).
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            let (u, v) = (p[i] - p[k], p[j] - p[k]);
            let cot = u.dot(v) / u.cross(v).length();
            lap[idx[i] as usize] += 0.5 * cot * (p[j] - p[i]);
            lap[idx[j] as usize] += 0.5 * cot * (p[i] - p[j]);
            area[idx[k] as usize] += a / 3.0;
        }
    }
    let normals = mesh.vertex_normals();
    (0..n).map(|v| -0.5 * (lap[v] / area[v]).dot(normals[v])).collect()
}

/// Share of vertices with mean curvature times `radius` below [`CONCAVE_CURVATURE`].
pub fn concave_fraction(mesh: &Mesh, radius: f64) -> f64 {
    let h = mean_curvature(mesh);
    h.iter().filter(|&&h| h * radius < CONCAVE_CURVATURE).count() as f64 / h.len() as f64
}

/// Area-weighted second moments of the surface about its centroid: the
/// consecutive eigenvalue ratios, the off-axis measure and the bounding radius.
fn moments(mesh: &Mesh) -> ([f64; 2], f64, f64) {
    let c = mesh.surface_centroid();
    let areas = mesh.face_areas();
    let mut m = DMat3::ZERO;
    for (f, x) in mesh.face_centroids().iter().enumerate() {
        let d = *x - c;
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z) * areas[f];
    }
    let e = symmetric_eigenvalues(m);
    let diag = m.x_axis.x.max(m.y_axis.y).max(m.z_axis.z);
    let off = m.y_axis.x.abs().max(m.z_axis.x.abs()).max(m.z_axis.y.abs());
    let radius = mesh.positions.iter().map(|p| (*p - c).length()).fold(0.0, f64::max);
    ([e[0] / e[1], e[1] / e[2]], off / diag, radius)
}

/// Eigenvalues of a symmetric 3x3 matrix, largest first (Smith 1961).
pub fn symmetric_eigenvalues(a: DMat3) -> [f64; 3] {
    let p1 = a.y_axis.x.powi(2) + a.z_axis.x.powi(2) + a.z_axis.y.powi(2);
    let q = (a.x_axis.x + a.y_axis.y + a.z_axis.z) / 3.0;
    let p2 = (a.x_axis.x - q).powi(2) + (a.y_axis.y - q).powi(2) + (a.z_axis.z - q).powi(2) + 2.0 * p1;
    if p2 == 0.0 {
        return [q; 3];
    }
    let p = (p2 / 6.0).sqrt();
    let b = (a - DMat3::IDENTITY * q) * (1.0 / p);
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * PI / 3.0).cos();
    [e1, 3.0 * q - e1 - e3, e3]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icosphere::icosphere;

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let r = DMat3::from_quat(glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7));
        let m = r * DMat3::from_diagonal(DVec3::new(1.0, 5.0, 3.0)) * r.transpose();
        let e = symmetric_eigenvalues(m);
        for (x, y) in e.iter().zip([5.0, 3.0, 1.0]) {
            assert!((x - y).abs() < 1e-9, "{e:?}");
        }
    }

    #[test]
    fn sphere_is_convex_with_unit_curvature_and_one_turn() {
        let m = icosphere(4);
        let h = mean_curvature(&m);
        let (lo, hi) = h.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        // Barycentric areas make valence-5 vertices read ~15% high; the sign is what matters.
        assert!(lo > 0.95 && hi < 1.2, "{lo} {hi}");
        assert_eq!(concave_fraction(&m, 1.0), 0.0);
        let turns: f64 = (0..m.faces.len())
            .map(|f| {
                let [a, b, c] = m.corners(f);
                solid_angle(a, b, c)
            })
            .sum::<f64>()
            / (4.0 * PI);
        assert!((turns - 1.0).abs() < 1e-9);
    }
}
