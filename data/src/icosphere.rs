//! The unit icosphere: an icosahedron whose faces are split into four,
//! `level` times, with new vertices pushed onto the sphere. Written here
//! (not `hexasphere`) because it is 30 lines and its vertex order, which the
//! committed files depend on, must never change with a dependency update.

use glam::DVec3;
use rdsr_formats::Mesh;
use std::collections::HashMap;

/// Unit icosphere with 10 * 4^level + 2 vertices, counter-clockwise seen from outside.
pub fn icosphere(level: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| DVec3::from_array(p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        // Midpoint of each edge, created once and shared by its two faces.
        let mut cache: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32| -> u32 {
            *cache.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let p = (positions[a as usize] + positions[b as usize]).normalize();
                positions.push(p);
                positions.len() as u32 - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    Mesh::new(positions, faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rdsr_formats::topology::topology;

    #[test]
    fn counts_orientation_and_topology() {
        for level in 0..=4 {
            let m = icosphere(level);
            let n = 4usize.pow(level);
            assert_eq!((m.positions.len(), m.faces.len()), (10 * n + 2, 20 * n));
            let t = topology(&m);
            assert!(t.closed && t.edge_manifold && t.inconsistently_oriented_edges == 0);
            assert_eq!((t.genus, t.components), (Some(0), 1));
            assert!(m.signed_volume() > 0.0);
            assert!(m.positions.iter().all(|p| (p.length() - 1.0).abs() < 1e-12));
            // Every face is counter-clockwise seen from outside.
            assert!((0..m.faces.len()).all(|f| m.face_cross(f).dot(m.corners(f)[0]) > 0.0));
        }
    }
}
