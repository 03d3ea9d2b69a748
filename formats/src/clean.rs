//! Mesh cleaning: removes degenerate (zero-area) faces and the vertices no
//! face uses, and reports how many were removed.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};

/// What cleaning removed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CleanReport {
    pub degenerate_faces_removed: usize,
    pub unreferenced_vertices_removed: usize,
}

/// A face is degenerate when two of its indices coincide or its area is
/// below `1e-12` of the squared bounding-box diagonal (zero up to rounding).
pub fn clean(mesh: &Mesh, name: &str) -> Result<(Mesh, CleanReport), MeshError> {
    if mesh.positions.is_empty() {
        return Err(MeshError::new(name, None, K::Empty("no vertices".into())));
    }
    if mesh.faces.is_empty() {
        return Err(MeshError::new(name, None, K::Empty("no faces".into())));
    }
    let (lo, hi) = mesh.bounds();
    let eps = 1e-12 * (hi - lo).length_squared();
    let faces: Vec<[u32; 3]> = (0..mesh.faces.len())
        .filter(|&f| {
            let [a, b, c] = mesh.faces[f];
            a != b && b != c && a != c && 0.5 * mesh.face_cross(f).length() > eps
        })
        .map(|f| mesh.faces[f])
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
        assert_eq!(r, CleanReport { degenerate_faces_removed: 2, unreferenced_vertices_removed: 2 });
        assert_eq!(c.positions, vec![DVec3::ZERO, DVec3::X, DVec3::Y]);
        assert_eq!(c.faces, vec![[0, 1, 2]]);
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
