//! Exact closest points on a triangle mesh: an obvhs `Bvh2` over the faces
//! (single-precision boxes, padded) searched depth first, and the
//! double-precision closest point on each candidate triangle (Ericson,
//! "Real-Time Collision Detection", 5.1.5). obvhs has ray and box queries
//! but no nearest-point query, so the descent (depth first, nearer child
//! first, pruned by box distance) is ours.

use crate::Mesh;
use glam::{DVec3, Vec3A};
use obvhs::bvh2::Bvh2;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;

/// The closest point of a mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    pub face: u32,
    pub point: DVec3,
    /// Barycentric weights of the face's three corners at `point`.
    pub bary: [f64; 3],
    pub distance: f64,
}

/// A mesh with its face hierarchy, ready for closest-point queries.
pub struct ClosestPoints<'a> {
    mesh: &'a Mesh,
    bvh: Bvh2,
    /// Each node's box, padded by enough to cover the rounding of the
    /// corners to f32, in f64 (lower and upper corner).
    boxes: Vec<[DVec3; 2]>,
}

fn v3(p: DVec3) -> Vec3A {
    Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
}

impl<'a> ClosestPoints<'a> {
    pub fn new(mesh: &'a Mesh) -> Self {
        let tris: Vec<Triangle> = (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.corners(f);
                Triangle { v0: v3(a), v1: v3(b), v2: v3(c) }
            })
            .collect();
        let bvh =
            obvhs::bvh2::builder::build_bvh2_from_tris(&tris, BvhBuildParams::medium_build(), &mut Default::default());
        let (lo, hi) = mesh.bounds();
        let pad = (1e-6 * (hi - lo).max_element().max(lo.abs().max_element()).max(hi.abs().max_element())) as f32;
        let boxes = bvh
            .nodes
            .iter()
            .map(|n| {
                let b = n.aabb();
                [(b.min - Vec3A::splat(pad)).as_dvec3(), (b.max + Vec3A::splat(pad)).as_dvec3()]
            })
            .collect();
        Self { mesh, bvh, boxes }
    }

    fn box_d2(&self, node: u32, p: DVec3) -> f64 {
        let [lo, hi] = self.boxes[node as usize];
        let d = (lo - p).max(DVec3::ZERO).max(p - hi);
        d.length_squared()
    }

    /// The closest point of the mesh to `p` (ties: the lowest face index).
    /// `None` for a mesh without faces.
    pub fn query(&self, p: DVec3) -> Option<Closest> {
        if self.bvh.nodes.is_empty() {
            return None;
        }
        let mut best: Option<Closest> = None;
        let mut best_d2 = f64::INFINITY;
        // Depth first, the nearer child first; a node is opened only while
        // its box is not farther than the best so far (ties included, so the
        // tie rule sees every face at the best distance).
        let mut stack: Vec<(f64, u32)> = Vec::with_capacity(64);
        stack.push((self.box_d2(0, p), 0));
        while let Some((d2, node)) = stack.pop() {
            if d2 > best_d2 {
                continue;
            }
            let n = &self.bvh.nodes[node as usize];
            if n.is_leaf() {
                for k in n.first_index..n.first_index + n.prim_count {
                    let f = self.bvh.primitive_indices[k as usize];
                    let [a, b, c] = self.mesh.corners(f as usize);
                    let (q, bary) = closest_on_triangle(p, a, b, c);
                    let dd = q.distance_squared(p);
                    let better = dd < best_d2 || (dd == best_d2 && best.is_some_and(|b| f < b.face));
                    if better {
                        best_d2 = dd;
                        best = Some(Closest { face: f, point: q, bary, distance: dd.sqrt() });
                    }
                }
            } else {
                let (l, r) = (n.first_index, n.first_index + 1);
                let (dl, dr) = (self.box_d2(l, p), self.box_d2(r, p));
                // Push the farther first so the nearer is opened next.
                let (near, far) = if dl <= dr { ((dl, l), (dr, r)) } else { ((dr, r), (dl, l)) };
                if far.0 <= best_d2 {
                    stack.push(far);
                }
                if near.0 <= best_d2 {
                    stack.push(near);
                }
            }
        }
        best
    }
}

/// Closest point of triangle (a, b, c) to p, with its barycentric weights.
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + v * ab, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + w * ac, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + w * (c - b), [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    if !denom.is_finite() {
        // Degenerate triangle: the nearest of its corners.
        let (da, db, dc) = (p.distance_squared(a), p.distance_squared(b), p.distance_squared(c));
        return if da <= db && da <= dc {
            (a, [1.0, 0.0, 0.0])
        } else if db <= dc {
            (b, [0.0, 1.0, 0.0])
        } else {
            (c, [0.0, 0.0, 1.0])
        };
    }
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        // A bumpy grid surface and pseudo-random queries.
        let n = 20;
        let mut pos = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
                pos.push(DVec3::new(x, y, 0.1 * (7.0 * x).sin() * (5.0 * y).cos()));
            }
        }
        let mut faces = Vec::new();
        for i in 0..n as u32 {
            for j in 0..n as u32 {
                let a = i * (n as u32 + 1) + j;
                faces.push([a, a + n as u32 + 1, a + 1]);
                faces.push([a + 1, a + n as u32 + 1, a + n as u32 + 2]);
            }
        }
        let mesh = Mesh::new(pos, faces);
        let cp = ClosestPoints::new(&mesh);
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let p = DVec3::new(1.4 * rnd() - 0.2, 1.4 * rnd() - 0.2, rnd() - 0.5);
            let got = cp.query(p).unwrap();
            let brute = (0..mesh.faces.len())
                .map(|f| {
                    let [a, b, c] = mesh.corners(f);
                    closest_on_triangle(p, a, b, c).0.distance(p)
                })
                .fold(f64::INFINITY, f64::min);
            assert!((got.distance - brute).abs() < 1e-12, "{} vs {brute}", got.distance);
            let [a, b, c] = mesh.corners(got.face as usize);
            let q = got.bary[0] * a + got.bary[1] * b + got.bary[2] * c;
            assert!((q - got.point).length() < 1e-12);
        }
    }
}
