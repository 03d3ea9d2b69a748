//! Per-vertex principal curvatures, principal directions and the
//! curvature-derivative tensor of a triangle mesh, after Rusinkiewicz 2004
//! ("Estimating Curvatures and Their Derivatives on Triangle Meshes"):
//! per face, a least-squares fit of the second fundamental form to the
//! differences of the vertex normals along the three edges (Sec. 3), then of
//! the third-order tensor C to the differences of the vertex curvature
//! tensors (Sec. 4); both are rotated into each corner's tangent frame and
//! averaged with mixed-Voronoi corner areas (Meyer et al. 2003) as weights.
//!
//! Sign convention: with outward normals, convex is positive (a sphere of
//! radius r has k1 = k2 = 1/r), as in rtsc. `k1 >= k2`.

use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::Mesh;
use serde::Serialize;

/// The differential geometry of every vertex.
#[derive(Debug, Clone)]
pub struct Curvature {
    /// Unit vertex normals the estimate is built on (zero where unusable).
    pub normals: Vec<DVec3>,
    /// Mixed-Voronoi point areas (sum of the vertex's corner areas).
    pub point_areas: Vec<f64>,
    /// Maximum principal curvature.
    pub k1: Vec<f64>,
    /// Minimum principal curvature.
    pub k2: Vec<f64>,
    /// Unit direction of `k1` (tangent).
    pub pdir1: Vec<DVec3>,
    /// Unit direction of `k2`; `pdir1 x pdir2 = normal`.
    pub pdir2: Vec<DVec3>,
    /// The derivative tensor C in the (pdir1, pdir2) frame: C(x,x,x) =
    /// a x1^3 + 3 b x1^2 x2 + 3 c x1 x2^2 + d x2^3, as `[a, b, c, d]`.
    pub dcurv: Vec<[f64; 4]>,
    pub report: CurvatureReport,
}

/// What could not be estimated. Bad faces and vertices get zero curvature
/// instead of NaN, so they draw no lines; the counts say how many there were.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CurvatureReport {
    /// Faces with (near) zero area or non-finite corners: left out of every fit.
    pub degenerate_faces: usize,
    /// Faces whose least-squares system was singular or gave non-finite values.
    pub unfit_faces: usize,
    /// Vertices with no usable normal or no usable face: curvature set to zero.
    pub bad_vertices: usize,
}

/// Unit vertex normals with Max's weights (Max 1999, "Weights for Computing
/// Vertex Normals from Facet Normals"): each face adds `e1 x e2 / (|e1|^2 |e2|^2)`
/// for its two edges at the vertex. They are exact for vertices on a sphere,
/// which the curvature fit needs (angle-weighted normals leave 1-3% errors on
/// an icosphere). Zero where a vertex has no usable face.
pub fn max_weighted_normals(mesh: &Mesh) -> Vec<DVec3> {
    let mut n = vec![DVec3::ZERO; mesh.positions.len()];
    for (f, c) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            if let Some(w) = max_weight(mesh, f, k) {
                n[c[k] as usize] += w;
            }
        }
    }
    n.iter().map(|x| x.try_normalize().unwrap_or(DVec3::ZERO)).collect()
}

/// Max's contribution of corner `k` of face `f`: `e1 x e2 / (|e1|^2 |e2|^2)`
/// for the corner's two edges; `None` for a degenerate corner.
pub fn max_weight(mesh: &Mesh, f: usize, k: usize) -> Option<DVec3> {
    let c = mesh.faces[f];
    let v = mesh.positions[c[k] as usize];
    let (e1, e2) = (mesh.positions[c[(k + 1) % 3] as usize] - v, mesh.positions[c[(k + 2) % 3] as usize] - v);
    let w = e1.length_squared() * e2.length_squared();
    let n = e1.cross(e2) / w;
    (w > 0.0 && n.is_finite()).then_some(n)
}

/// A vertex's tangent frame `(u, v)`, `u x v = n`.
fn tangent_frame(n: DVec3) -> (DVec3, DVec3) {
    // Cross with the axis least aligned with n.
    let a = n.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let u = n.cross(axis).normalize();
    (u, n.cross(u))
}

/// Rotates the tangent frame `(u, v)` of normal `n_old` about `n_old x n_new`
/// so that it is tangent to `n_new` (the smallest rotation; Rusinkiewicz Sec. 3).
fn rotate_frame(u: DVec3, v: DVec3, n_old: DVec3, n_new: DVec3) -> (DVec3, DVec3) {
    let c = n_old.dot(n_new);
    if c <= -0.9999999 {
        return (-u, -v);
    }
    let perp = n_new - c * n_old;
    let d = (n_old + n_new) / (1.0 + c);
    (u - d * u.dot(perp), v - d * v.dot(perp))
}

/// Per-vertex sums of per-corner values weighted by the corner areas, and
/// the weight sums: the averaging step of Rusinkiewicz 2004 (Sec. 3), for
/// the second fundamental form and the derivative tensor alike. Faces
/// without a fit (`None`) are left out.
fn corner_sums<const N: usize>(
    mesh: &Mesh,
    areas: &[[f64; 3]],
    per_face: &[Option<[[f64; N]; 3]>],
    nv: usize,
) -> Vec<([f64; N], f64)> {
    let mut acc = vec![([0.0f64; N], 0.0f64); nv];
    for (f, r) in per_face.iter().enumerate() {
        let Some(r) = r else { continue };
        for k in 0..3 {
            let v = mesh.faces[f][k] as usize;
            let w = areas[f][k];
            for j in 0..N {
                acc[v].0[j] += w * r[k][j];
            }
            acc[v].1 += w;
        }
    }
    acc
}

/// Mixed-Voronoi area of each corner of a triangle (Meyer et al. 2003,
/// Fig. 4): Voronoi regions for non-obtuse triangles, else half the area at
/// the obtuse corner and a quarter at the others.
pub fn corner_areas(p: [DVec3; 3]) -> [f64; 3] {
    // e[i] is the edge opposite corner i.
    let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]];
    let area = 0.5 * e[0].cross(e[1]).length();
    let l2 = [e[0].length_squared(), e[1].length_squared(), e[2].length_squared()];
    // Barycentric weights of the circumcentre.
    let bw = [l2[0] * (l2[1] + l2[2] - l2[0]), l2[1] * (l2[2] + l2[0] - l2[1]), l2[2] * (l2[0] + l2[1] - l2[2])];
    if !(area > 0.0) {
        return [0.0; 3];
    }
    if bw[0] <= 0.0 {
        [0.5 * area, 0.25 * area, 0.25 * area]
    } else if bw[1] <= 0.0 {
        [0.25 * area, 0.5 * area, 0.25 * area]
    } else if bw[2] <= 0.0 {
        [0.25 * area, 0.25 * area, 0.5 * area]
    } else {
        let s = 0.5 * area / (bw[0] + bw[1] + bw[2]);
        // Corner i gets the two quads of the sub-triangles next to it.
        [s * (bw[1] + bw[2]), s * (bw[2] + bw[0]), s * (bw[0] + bw[1])]
    }
}

/// Symmetric 2x2 `[[e, f], [f, g]]` to (k1, k2, cos, sin) with k1 >= k2
/// and the k1 direction `cos u - sin v` (one Jacobi rotation).
fn eigen2(e: f64, f: f64, g: f64) -> (f64, f64, f64, f64) {
    let (mut c, mut s, mut a, mut d) = (1.0, 0.0, e, g);
    if f != 0.0 {
        let theta = (g - e) / (2.0 * f);
        let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
        c = 1.0 / (t * t + 1.0).sqrt();
        s = t * c;
        a = e - t * f;
        d = g + t * f;
    }
    if a >= d {
        (a, d, c, s)
    } else {
        // The other eigenvector (s, c) in (u, v) coordinates: cos' = s, sin' = -c.
        (d, a, s, -c)
    }
}

/// C(x, y, z) of the symmetric third-order tensor `[a, b, c, d]`.
fn cubic(t: &[f64; 4], x: (f64, f64), y: (f64, f64), z: (f64, f64)) -> f64 {
    let [a, b, c, d] = *t;
    a * x.0 * y.0 * z.0
        + b * (x.0 * y.0 * z.1 + x.0 * y.1 * z.0 + x.1 * y.0 * z.0)
        + c * (x.0 * y.1 * z.1 + x.1 * y.0 * z.1 + x.1 * y.1 * z.0)
        + d * x.1 * y.1 * z.1
}

/// The tensor `t` expressed in a new frame whose axes have coordinates
/// `e1`, `e2` in the old one.
fn transform_cubic(t: &[f64; 4], e1: (f64, f64), e2: (f64, f64)) -> [f64; 4] {
    [cubic(t, e1, e1, e1), cubic(t, e1, e1, e2), cubic(t, e1, e2, e2), cubic(t, e2, e2, e2)]
}

/// A face's orthonormal frame: first axis along the edge opposite corner 0.
struct FaceFrame {
    t: DVec3,
    b: DVec3,
    n: DVec3,
    /// Edges opposite each corner, in (t, b) coordinates, with their endpoints (from, to).
    edges: [((f64, f64), usize, usize); 3],
}

impl FaceFrame {
    fn new(p: [DVec3; 3]) -> Option<Self> {
        let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]];
        let n = e[0].cross(e[1]);
        let scale = e.iter().map(|x| x.length_squared()).fold(0.0, f64::max);
        if !(n.length_squared() > 1e-24 * scale * scale) || !n.is_finite() {
            return None;
        }
        let n = n.normalize();
        let t = e[0].normalize();
        let b = n.cross(t);
        let uv = |x: DVec3| (x.dot(t), x.dot(b));
        Some(Self { t, b, n, edges: [(uv(e[0]), 1, 2), (uv(e[1]), 2, 0), (uv(e[2]), 0, 1)] })
    }

    fn coords(&self, x: DVec3) -> (f64, f64) {
        (x.dot(self.t), x.dot(self.b))
    }
}

/// Solves the symmetric tridiagonal system with diagonal `d`, off-diagonal
/// `e` (the same value on every off-diagonal, as both fits below have) and
/// right side `r` by LDL^T elimination; `None` when it is (near) singular.
/// Both normal-equation matrices of Rusinkiewicz's fits are tridiagonal,
/// which makes this several times cheaper than a general solver.
fn solve_tridiagonal<const N: usize>(d: [f64; N], e: f64, r: [f64; N]) -> Option<[f64; N]> {
    let scale = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (mut p, mut z) = ([0.0; N], [0.0; N]);
    for i in 0..N {
        let (pi, zi) = if i == 0 { (d[0], r[0]) } else { (d[i] - e * e / p[i - 1], r[i] - e * z[i - 1] / p[i - 1]) };
        if !(pi > 1e-12 * scale) {
            return None;
        }
        (p[i], z[i]) = (pi, zi);
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        x[i] = if i + 1 == N { z[i] / p[i] } else { (z[i] - e * x[i + 1]) / p[i] };
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Least-squares second fundamental form `(e, f, g)` of one face from the
/// normal differences along its edges (Rusinkiewicz Eq. 3-4). The rows are
/// `[u, v, 0] -> dn.t` and `[0, u, v] -> dn.b` for each edge `(u, v)`.
fn fit_second_form(fr: &FaceFrame, n: [DVec3; 3]) -> Option<[f64; 3]> {
    let (mut uu, mut uv, mut vv) = (0.0, 0.0, 0.0);
    let mut r = [0.0; 3];
    for &((u, v), from, to) in &fr.edges {
        let (dt, db) = fr.coords(n[to] - n[from]);
        uu += u * u;
        uv += u * v;
        vv += v * v;
        r[0] += u * dt;
        r[1] += v * dt + u * db;
        r[2] += v * db;
    }
    solve_tridiagonal([uu, uu + vv, vv], uv, r)
}

/// Least-squares derivative tensor `[a, b, c, d]` of one face from the
/// differences of the corner curvature tensors (in face coordinates) along
/// its edges (Sec. 4): rows `[u v 0 0] -> dE`, `[0 u v 0] -> dF`, `[0 0 u v] -> dG`.
fn fit_derivative(fr: &FaceFrame, ii: [[f64; 3]; 3]) -> Option<[f64; 4]> {
    let (mut uu, mut uv, mut vv) = (0.0, 0.0, 0.0);
    let mut r = [0.0; 4];
    for &((u, v), from, to) in &fr.edges {
        uu += u * u;
        uv += u * v;
        vv += v * v;
        for k in 0..3 {
            let d = ii[to][k] - ii[from][k];
            r[k] += u * d;
            r[k + 1] += v * d;
        }
    }
    solve_tridiagonal([uu, uu + vv, uu + vv, vv], uv, r)
}

impl Curvature {
    /// Estimates everything from the mesh and its unit vertex normals.
    pub fn compute(mesh: &Mesh, normals: &[DVec3]) -> Self {
        let nv = mesh.positions.len();
        let mut report = CurvatureReport::default();
        let normals: Vec<DVec3> = normals
            .iter()
            .map(|n| if n.is_finite() && n.length_squared() > 0.25 { n.normalize() } else { DVec3::ZERO })
            .collect();
        let frames: Vec<Option<FaceFrame>> =
            (0..mesh.faces.len()).into_par_iter().with_min_len(2048).map(|f| FaceFrame::new(mesh.corners(f))).collect();
        report.degenerate_faces = frames.iter().filter(|f| f.is_none()).count();
        let usable =
            |f: usize| frames[f].is_some() && mesh.faces[f].iter().all(|&v| normals[v as usize] != DVec3::ZERO);
        let areas: Vec<[f64; 3]> = (0..mesh.faces.len())
            .into_par_iter()
            .with_min_len(2048)
            .map(|f| if frames[f].is_some() { corner_areas(mesh.corners(f)) } else { [0.0; 3] })
            .collect();
        let mut point_areas = vec![0.0; nv];
        for (f, a) in mesh.faces.iter().zip(&areas) {
            for k in 0..3 {
                point_areas[f[k] as usize] += a[k];
            }
        }
        let vframes: Vec<(DVec3, DVec3)> = normals
            .iter()
            .map(|&n| if n == DVec3::ZERO { (DVec3::ZERO, DVec3::ZERO) } else { tangent_frame(n) })
            .collect();

        // Second fundamental form per face, rotated into each corner's frame.
        let per_face: Vec<Option<[[f64; 3]; 3]>> = (0..mesh.faces.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|f| {
                if !usable(f) {
                    return None;
                }
                let fr = frames[f].as_ref().unwrap();
                let c = mesh.faces[f].map(|v| v as usize);
                let [e, ff, g] = fit_second_form(fr, c.map(|v| normals[v]))?;
                Some(c.map(|v| {
                    let (u, w) = vframes[v];
                    let (u, w) = rotate_frame(u, w, normals[v], fr.n);
                    let (u1, v1) = fr.coords(u);
                    let (u2, v2) = fr.coords(w);
                    [
                        e * u1 * u1 + 2.0 * ff * u1 * v1 + g * v1 * v1,
                        e * u1 * u2 + ff * (u1 * v2 + v1 * u2) + g * v1 * v2,
                        e * u2 * u2 + 2.0 * ff * u2 * v2 + g * v2 * v2,
                    ]
                }))
            })
            .collect();
        report.unfit_faces = (0..mesh.faces.len()).filter(|&f| usable(f) && per_face[f].is_none()).count();
        let acc = corner_sums(mesh, &areas, &per_face, nv); // (e, f, g), weight
        let (mut k1, mut k2) = (vec![0.0; nv], vec![0.0; nv]);
        let (mut pdir1, mut pdir2) = (vec![DVec3::ZERO; nv], vec![DVec3::ZERO; nv]);
        let mut good = vec![false; nv];
        for v in 0..nv {
            let ([e, f, g], w) = acc[v];
            let (u, t) = vframes[v];
            if !(w > 0.0) || u == DVec3::ZERO {
                report.bad_vertices += 1;
                (pdir1[v], pdir2[v]) = (u, t);
                continue;
            }
            let (a, b, c, s) = eigen2(e / w, f / w, g / w);
            if !(a.is_finite() && b.is_finite()) {
                report.bad_vertices += 1;
                (pdir1[v], pdir2[v]) = (u, t);
                continue;
            }
            k1[v] = a;
            k2[v] = b;
            pdir1[v] = (c * u - s * t).normalize();
            pdir2[v] = normals[v].cross(pdir1[v]);
            good[v] = true;
        }

        // Derivative tensor per face, rotated into each corner's principal frame.
        let per_face: Vec<Option<[[f64; 4]; 3]>> = (0..mesh.faces.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|f| {
                let c = mesh.faces[f].map(|v| v as usize);
                if !usable(f) || !c.iter().all(|&v| good[v]) {
                    return None;
                }
                let fr = frames[f].as_ref().unwrap();
                let pd = c.map(|v| {
                    let (a, b) = rotate_frame(pdir1[v], pdir2[v], normals[v], fr.n);
                    (fr.coords(a), fr.coords(b))
                });
                let ii = [0, 1, 2].map(|k| {
                    let ((u1, v1), (u2, v2)) = pd[k];
                    let (a, b) = (k1[c[k]], k2[c[k]]);
                    [a * u1 * u1 + b * u2 * u2, a * u1 * v1 + b * u2 * v2, a * v1 * v1 + b * v2 * v2]
                });
                let t = fit_derivative(fr, ii)?;
                Some(pd.map(|(e1, e2)| transform_cubic(&t, e1, e2)))
            })
            .collect();
        let dcurv = corner_sums(mesh, &areas, &per_face, nv)
            .iter()
            .map(|&(d, w)| {
                let out = d.map(|x| x / w);
                if w > 0.0 && out.iter().all(|x| x.is_finite()) {
                    out
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        Curvature { normals, point_areas, k1, k2, pdir1, pdir2, dcurv, report }
    }

    /// Mean curvature `(k1 + k2) / 2`.
    pub fn mean(&self, v: usize) -> f64 {
        0.5 * (self.k1[v] + self.k2[v])
    }

    /// The mesh's feature size as rtsc defines it: `mult` over the
    /// `percentile` quantile of |k1| and |k2| over all vertices, capped at
    /// `max_fraction` of the bounding-sphere radius.
    pub fn feature_size(&self, radius: f64, percentile: f64, mult: f64, max_fraction: f64) -> f64 {
        let mut s: Vec<f64> = self.k1.iter().chain(&self.k2).map(|k| k.abs()).filter(|k| k.is_finite()).collect();
        let cap = max_fraction * radius;
        if s.is_empty() {
            return cap;
        }
        let i = ((percentile * s.len() as f64) as usize).min(s.len() - 1);
        let (_, q, _) = s.select_nth_unstable_by(i, |a, b| a.total_cmp(b));
        if *q > 0.0 {
            (mult / *q).min(cap)
        } else {
            cap
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tridiagonal_solve_matches_the_system() {
        let (d, e, r) = ([4.0, 5.0, 6.0, 3.0], 1.5, [1.0, -2.0, 0.5, 3.0]);
        let x = solve_tridiagonal(d, e, r).unwrap();
        for i in 0..4 {
            let left = if i > 0 { e * x[i - 1] } else { 0.0 };
            let right = if i < 3 { e * x[i + 1] } else { 0.0 };
            assert!((left + d[i] * x[i] + right - r[i]).abs() < 1e-12);
        }
        assert!(solve_tridiagonal([1.0, 2.0, 1.0], 1.0, [1.0; 3]).is_none(), "singular");
    }

    #[test]
    fn eigen2_orders_and_diagonalises() {
        for &(e, f, g) in &[(1.0, 0.0, 2.0), (2.0, 0.5, -1.0), (0.3, -0.7, 0.3), (1.0, 0.0, 1.0)] {
            let (a, b, c, s) = eigen2(e, f, g);
            assert!(a >= b);
            // [[e f][f g]] (c, -s) = a (c, -s)
            assert!((e * c - f * s - a * c).abs() < 1e-12 && (f * c - g * s + a * s).abs() < 1e-12, "{e} {f} {g}");
            assert!((a + b - e - g).abs() < 1e-12 && (a * b - (e * g - f * f)).abs() < 1e-12);
        }
    }

    #[test]
    fn corner_areas_sum_to_the_triangle() {
        let tris = [
            [DVec3::ZERO, DVec3::X, DVec3::Y],
            [DVec3::ZERO, DVec3::new(4.0, 0.0, 0.0), DVec3::new(2.0, 0.3, 0.0)],
            [DVec3::ZERO, DVec3::X, DVec3::new(0.5, 0.8, 0.1)],
        ];
        for p in tris {
            let a = corner_areas(p);
            let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            assert!((a.iter().sum::<f64>() - area).abs() < 1e-12 * area.max(1.0));
            assert!(a.iter().all(|&x| x > 0.0));
        }
        // Equilateral: a third each.
        let a = corner_areas([DVec3::ZERO, DVec3::X, DVec3::new(0.5, 3f64.sqrt() / 2.0, 0.0)]);
        assert!((a[0] - a[1]).abs() < 1e-12 && (a[1] - a[2]).abs() < 1e-12);
        assert_eq!(corner_areas([DVec3::ZERO, DVec3::X, DVec3::X * 2.0]), [0.0; 3]);
    }

    #[test]
    fn rotate_frame_is_tangent_and_orthonormal() {
        let n0 = DVec3::new(0.2, 0.3, 0.9).normalize();
        let n1 = DVec3::new(-0.4, 0.1, 0.8).normalize();
        let (u, v) = tangent_frame(n0);
        let (a, b) = rotate_frame(u, v, n0, n1);
        assert!(a.dot(n1).abs() < 1e-12 && b.dot(n1).abs() < 1e-12 && a.dot(b).abs() < 1e-12);
        assert!((a.length() - 1.0).abs() < 1e-12 && (a.cross(b) - n1).length() < 1e-12);
    }

    #[test]
    fn cubic_transform_matches_direct_evaluation() {
        let t = [0.3, -1.2, 0.7, 2.0];
        let ang: f64 = 0.4;
        let (e1, e2) = ((ang.cos(), ang.sin()), (-ang.sin(), ang.cos()));
        let n = transform_cubic(&t, e1, e2);
        // C(x) for x = 0.6 e1 + 0.8 e2 in both frames.
        let x_new = (0.6, 0.8);
        let x_old = (0.6 * e1.0 + 0.8 * e2.0, 0.6 * e1.1 + 0.8 * e2.1);
        assert!((cubic(&n, x_new, x_new, x_new) - cubic(&t, x_old, x_old, x_old)).abs() < 1e-12);
    }
}
