//! Mesh cleaning: removes degenerate (zero-area) faces and the vertices no
//! face uses, and reports how many were removed.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};

/// What cleaning removed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CleanReport {
    /// Zero-area "cap" faces (a vertex on the opposite edge) resolved by
    /// flipping that edge with the neighbouring face: closedness is kept.
    pub degenerate_faces_flipped: usize,
    pub degenerate_faces_removed: usize,
    pub unreferenced_vertices_removed: usize,
}

fn area(p: &[glam::DVec3], f: [u32; 3]) -> f64 {
    let (a, b, c) = (p[f[0] as usize], p[f[1] as usize], p[f[2] as usize]);
    0.5 * (b - a).cross(c - a).length()
}

/// Resolves zero-area caps: face (p, q, r) with r on its longest edge p-q
/// and neighbour (q, p, d) become (q, r, d) and (r, p, d), which cover the
/// neighbour exactly, so the surface and its closedness are unchanged
/// (removing the cap instead would open a crack). Returns the count.
fn flip_caps(positions: &[glam::DVec3], faces: &mut [[u32; 3]], eps: f64) -> usize {
    use std::collections::HashMap;
    // Directed edge -> face; `usize::MAX` marks an edge used more than once.
    let mut dir: HashMap<(u32, u32), usize> = HashMap::with_capacity(faces.len() * 3);
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            dir.entry((f[k], f[(k + 1) % 3])).and_modify(|e| *e = usize::MAX).or_insert(i);
        }
    }
    let mut flipped = 0;
    // A long edge may carry several T-junction vertices: repeat until no
    // cap can be flipped (each flip removes one degenerate face, so this ends).
    loop {
        let before = flipped;
        for i in 0..faces.len() {
            let f = faces[i];
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] || area(positions, f) > eps {
                continue;
            }
            let len = |k: usize| (positions[f[k] as usize] - positions[f[(k + 1) % 3] as usize]).length_squared();
            let k = (0..3).fold(0, |b, k| if len(k) > len(b) { k } else { b });
            let (p, q, r) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            let Some(&g) = dir.get(&(q, p)) else { continue };
            if g == usize::MAX || g == i {
                continue;
            }
            let Some(&d) = faces[g].iter().find(|&&v| v != p && v != q) else {
                continue;
            };
            let (n1, n2) = ([q, r, d], [r, p, d]);
            if d == r || area(positions, n1) <= eps || area(positions, n2) <= eps {
                continue;
            }
            if dir.contains_key(&(r, d)) || dir.contains_key(&(d, r)) {
                continue; // the new edge already exists: flipping would make it non-manifold
            }
            for face in [f, faces[g]] {
                for k in 0..3 {
                    dir.remove(&(face[k], face[(k + 1) % 3]));
                }
            }
            faces[i] = n1;
            faces[g] = n2;
            for (j, face) in [(i, n1), (g, n2)] {
                for k in 0..3 {
                    dir.entry((face[k], face[(k + 1) % 3])).and_modify(|e| *e = usize::MAX).or_insert(j);
                }
            }
            flipped += 1;
        }
        if flipped == before {
            return flipped;
        }
    }
}

/// A face is degenerate when two of its indices coincide or its area is
/// below `1e-12` of the squared bounding-box diagonal (zero up to rounding).
/// Degenerate caps are first flipped away (see [`flip_caps`]); what remains
/// is removed.
pub fn clean(mesh: &Mesh, name: &str) -> Result<(Mesh, CleanReport), MeshError> {
    if mesh.positions.is_empty() {
        return Err(MeshError::new(name, None, K::Empty("no vertices".into())));
    }
    if mesh.faces.is_empty() {
        return Err(MeshError::new(name, None, K::Empty("no faces".into())));
    }
    let (lo, hi) = mesh.bounds();
    let eps = 1e-12 * (hi - lo).length_squared();
    if !eps.is_finite() {
        return Err(MeshError::new(
            name,
            None,
            K::NonFinite(format!(
                "coordinates up to {:e}: face areas overflow double precision",
                lo.abs().max(hi.abs()).max_element()
            )),
        ));
    }
    let mut all = mesh.faces.clone();
    let flipped = flip_caps(&mesh.positions, &mut all, eps);
    let faces: Vec<[u32; 3]> = all
        .iter()
        .copied()
        .filter(|&f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2] && area(&mesh.positions, f) > eps)
        .collect();
    let degenerate = mesh.faces.len() - faces.len();
    if faces.is_empty() {
        return Err(MeshError::new(
            name,
            None,
            K::Empty(format!("all {} faces are degenerate (zero area)", mesh.faces.len())),
        ));
    }
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    let mut positions = Vec::with_capacity(mesh.positions.len());
    let mut out_faces = Vec::with_capacity(faces.len());
    for f in &faces {
        let mut g = [0u32; 3];
        for k in 0..3 {
            let v = f[k] as usize;
            if remap[v] == u32::MAX {
                remap[v] = positions.len() as u32;
                positions.push(mesh.positions[v]);
            }
            g[k] = remap[v];
        }
        out_faces.push(g);
    }
    // Keep the original vertex order: renumber by original index.
    let mut order: Vec<usize> = (0..mesh.positions.len()).filter(|&v| remap[v] != u32::MAX).collect();
    order.sort_unstable();
    let mut final_index = vec![0u32; positions.len()];
    let mut final_positions = Vec::with_capacity(positions.len());
    for (new, &old) in order.iter().enumerate() {
        final_index[remap[old] as usize] = new as u32;
        final_positions.push(mesh.positions[old]);
    }
    for f in &mut out_faces {
        for v in f.iter_mut() {
            *v = final_index[*v as usize];
        }
    }
    let report = CleanReport {
        degenerate_faces_flipped: flipped,
        degenerate_faces_removed: degenerate,
        unreferenced_vertices_removed: mesh.positions.len() - final_positions.len(),
    };
    Ok((Mesh { positions: final_positions, faces: out_faces }, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn removes_degenerate_and_unreferenced() {
        let m = Mesh::new(
            vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(2.0, 0.0, 0.0), DVec3::Z],
            vec![[0, 1, 2], [0, 1, 3], [0, 0, 2]],
        );
        let (c, r) = clean(&m, "m").unwrap();
        assert_eq!(
            r,
            CleanReport { degenerate_faces_flipped: 0, degenerate_faces_removed: 2, unreferenced_vertices_removed: 2 }
        );
        assert_eq!(c.positions, vec![DVec3::ZERO, DVec3::X, DVec3::Y]);
        assert_eq!(c.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn caps_are_flipped_and_the_mesh_stays_closed() {
        // A tetrahedron whose face (0, 2, 1) is split at vertex 4 on edge
        // 0-1, with the cap (0, 4, 1) closing the T-junction against (0, 1, 3).
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(0.5, 0.0, 0.0)];
        let faces = vec![[0, 1, 3], [0, 3, 2], [1, 2, 3], [0, 2, 4], [4, 2, 1], [0, 4, 1]];
        let m = Mesh::new(p, faces);
        let t0 = crate::topology::topology(&m);
        assert!(t0.closed);
        let (c, r) = clean(&m, "cap").unwrap();
        assert_eq!((r.degenerate_faces_flipped, r.degenerate_faces_removed), (1, 0));
        let t = crate::topology::topology(&c);
        assert!(t.closed && t.edge_manifold && t.inconsistently_oriented_edges == 0, "{t:?}");
        assert_eq!(t.genus, Some(0));
        assert!((c.area() - m.area()).abs() < 1e-12);
        assert!(c.faces.iter().all(|&f| area(&c.positions, f) > 0.0));
    }

    #[test]
    fn empty_errors() {
        let e = clean(&Mesh::default(), "e.off").unwrap_err();
        assert!(matches!(e.kind, K::Empty(_)));
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0)], vec![[0, 1, 2]]);
        let e = clean(&m, "e.off").unwrap_err();
        assert!(matches!(e.kind, K::Empty(ref s) if s.contains("degenerate")));
    }
}
