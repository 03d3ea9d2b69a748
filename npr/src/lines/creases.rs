//! Sharp creases and crease-split vertex normals for the occluding contour.
//! Interpolating one averaged normal across a sharp crease (the rim of a
//! cup's flat bottom, a table's edges) puts the zero set of n.v inside the
//! large flat faces next to it, where nothing is a contour. So the contour
//! field uses one normal per smooth fan of faces around a vertex (fans are
//! separated by edges sharper than the crease angle), and a crease edge is
//! itself a contour where one of its faces looks towards the eye and the
//! other away (the polyhedral silhouette).

use crate::lines::curvature::max_weight;
use glam::DVec3;
use rdsr_formats::Mesh;

/// A sharp manifold edge and its two faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CreaseEdge {
    pub a: u32,
    pub b: u32,
    pub faces: [u32; 2],
}

/// Corner groups (smooth fans) and crease edges of a mesh.
#[derive(Debug, Clone)]
pub struct Creases {
    /// Group of corner `k` of face `f` at `3 f + k`; groups are numbered in
    /// order of their first corner.
    pub corner_group: Vec<u32>,
    /// Unit normal of each group (Max's weights over its corners; zero if unusable).
    pub group_normal: Vec<DVec3>,
    /// The vertex of each group.
    pub group_vertex: Vec<u32>,
    pub edges: Vec<CreaseEdge>,
    /// Unit face normals (zero for degenerate faces).
    pub face_normal: Vec<DVec3>,
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The smaller root wins, so the grouping does not depend on edge order.
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        parent[hi as usize] = lo;
    }
}

/// Splits the corners of `mesh` at edges whose face normals are more than
/// `angle_deg` apart. Boundary and non-manifold edges also separate fans.
pub fn creases(mesh: &Mesh, angle_deg: f64) -> Creases {
    let nf = mesh.faces.len();
    let face_normal: Vec<DVec3> = (0..nf).map(|f| mesh.face_cross(f).try_normalize().unwrap_or(DVec3::ZERO)).collect();
    // Edges bucketed by their lower vertex (a counting sort, O(F)): entry
    // (higher vertex, face, corner at lo, corner at hi).
    let nv = mesh.positions.len();
    let mut start = vec![0u32; nv + 1];
    for c in &mesh.faces {
        for k in 0..3 {
            start[c[k].min(c[(k + 1) % 3]) as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut entries = vec![(0u32, 0u32, 0u8, 0u8); 3 * nf];
    for (f, c) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            let (i, j) = (k, (k + 1) % 3);
            let (lo, hi, ci, cj) = if c[i] < c[j] { (c[i], c[j], i, j) } else { (c[j], c[i], j, i) };
            let slot = &mut fill[lo as usize];
            entries[*slot as usize] = (hi, f as u32, ci as u8, cj as u8);
            *slot += 1;
        }
    }
    let cos_limit = angle_deg.to_radians().cos();
    let mut parent: Vec<u32> = (0..3 * nf as u32).collect();
    let mut edges = Vec::new();
    for lo in 0..nv {
        let bucket = &mut entries[start[lo] as usize..start[lo + 1] as usize];
        bucket.sort_unstable();
        let mut i = 0;
        while i < bucket.len() {
            let mut j = i + 1;
            while j < bucket.len() && bucket[j].0 == bucket[i].0 {
                j += 1;
            }
            // Exactly two faces: a manifold edge (boundary and non-manifold edges separate fans).
            if j - i == 2 {
                let ((hi, f, fa, fb), (_, g, ga, gb)) = (bucket[i], bucket[i + 1]);
                let (nf_, ng) = (face_normal[f as usize], face_normal[g as usize]);
                if nf_ != DVec3::ZERO && ng != DVec3::ZERO {
                    if nf_.dot(ng) < cos_limit {
                        edges.push(CreaseEdge { a: lo as u32, b: hi, faces: [f, g] });
                    } else {
                        union(&mut parent, 3 * f + fa as u32, 3 * g + ga as u32);
                        union(&mut parent, 3 * f + fb as u32, 3 * g + gb as u32);
                    }
                }
            }
            i = j;
        }
    }
    let mut id = vec![u32::MAX; 3 * nf];
    let mut corner_group = vec![0u32; 3 * nf];
    let mut group_vertex = Vec::new();
    for k in 0..3 * nf {
        let r = find(&mut parent, k as u32) as usize;
        if id[r] == u32::MAX {
            id[r] = group_vertex.len() as u32;
            group_vertex.push(mesh.faces[k / 3][k % 3]);
        }
        corner_group[k] = id[r];
    }
    let mut sum = vec![DVec3::ZERO; group_vertex.len()];
    for f in 0..nf {
        for k in 0..3 {
            if let Some(w) = max_weight(mesh, f, k) {
                sum[corner_group[3 * f + k] as usize] += w;
            }
        }
    }
    let group_normal = sum.iter().map(|n| n.try_normalize().unwrap_or(DVec3::ZERO)).collect();
    Creases { corner_group, group_normal, group_vertex, edges, face_normal }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube of 12 triangles.
    fn cube() -> Mesh {
        let p = (0..8).map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)).collect();
        let faces = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Mesh::new(p, faces)
    }

    #[test]
    fn cube_has_twelve_creases_and_three_fans_per_corner() {
        let m = cube();
        let c = creases(&m, 60.0);
        assert_eq!(c.edges.len(), 12);
        assert_eq!(c.group_normal.len(), 24);
        for (g, n) in c.group_normal.iter().enumerate() {
            // Each fan normal is a face normal of the cube (an axis).
            assert!((n.abs().max_element() - 1.0).abs() < 1e-12, "group {g}: {n}");
            let _ = c.group_vertex[g];
        }
        // With a crease angle above 90 degrees nothing is split: 8 groups.
        let smooth = creases(&m, 100.0);
        assert!(smooth.edges.is_empty());
        assert_eq!(smooth.group_normal.len(), 8);
    }
}
