//! Topological statistics of a triangle mesh: edges, boundary and
//! non-manifold edges, orientation, connected components, Euler
//! characteristic and genus.

use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Counts describing the topology; recorded in each object's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Topology {
    pub vertices: usize,
    pub faces: usize,
    pub edges: usize,
    /// Edges used by exactly one face.
    pub boundary_edges: usize,
    /// Edges used by more than two faces.
    pub non_manifold_edges: usize,
    /// Interior edges whose two faces traverse them in the same direction.
    pub inconsistently_oriented_edges: usize,
    /// Vertex-connected components.
    pub components: usize,
    /// V - E + F.
    pub euler_characteristic: i64,
    /// No boundary edges.
    pub closed: bool,
    /// Every edge has one or two faces.
    pub edge_manifold: bool,
    /// Total genus (sum over components) of a closed edge-manifold mesh,
    /// (2C - chi) / 2; `None` otherwise.
    pub genus: Option<i64>,
}

/// Computes [`Topology`] for a mesh whose faces reference valid vertices.
pub fn topology(mesh: &Mesh) -> Topology {
    // Undirected edge -> (face uses, forward uses a<b).
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(mesh.faces.len() * 2);
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
            e.0 += 1;
            if a < b {
                e.1 += 1;
            }
        }
    }
    let mut boundary = 0;
    let mut non_manifold = 0;
    let mut inconsistent = 0;
    for &(n, fwd) in edges.values() {
        match n {
            1 => boundary += 1,
            2 => {
                if fwd != 1 {
                    inconsistent += 1
                }
            }
            _ => non_manifold += 1,
        }
    }
    // Union-find over vertices.
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    let mut used = vec![false; mesh.positions.len()];
    for f in &mesh.faces {
        for &v in f {
            used[v as usize] = true;
        }
        for k in 1..3 {
            let (a, b) = (find(&mut parent, f[0]), find(&mut parent, f[k]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let components =
        (0..mesh.positions.len() as u32).filter(|&v| used[v as usize] && find(&mut parent, v) == v).count();
    let chi = mesh.positions.len() as i64 - edges.len() as i64 + mesh.faces.len() as i64;
    let closed = boundary == 0;
    let edge_manifold = non_manifold == 0;
    let genus = (closed && edge_manifold).then(|| (2 * components as i64 - chi) / 2);
    Topology {
        vertices: mesh.positions.len(),
        faces: mesh.faces.len(),
        edges: edges.len(),
        boundary_edges: boundary,
        non_manifold_edges: non_manifold,
        inconsistently_oriented_edges: inconsistent,
        components,
        euler_characteristic: chi,
        closed,
        edge_manifold,
        genus,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn tetra() -> Mesh {
        Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z], vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    }

    #[test]
    fn tetrahedron_is_closed_genus_zero() {
        let t = topology(&tetra());
        assert_eq!((t.edges, t.euler_characteristic, t.components), (6, 2, 1));
        assert!(t.closed && t.edge_manifold);
        assert_eq!(t.genus, Some(0));
        assert_eq!(t.inconsistently_oriented_edges, 0);
    }

    #[test]
    fn open_two_components_and_nonmanifold() {
        let mut m = tetra();
        m.faces.pop();
        let t = topology(&m);
        assert_eq!(t.boundary_edges, 3);
        assert_eq!(t.genus, None);
        // Add a separate triangle and a fin on edge (0,1).
        m.positions.extend([
            DVec3::splat(5.0),
            DVec3::new(6.0, 5.0, 5.0),
            DVec3::new(5.0, 6.0, 5.0),
            DVec3::new(0.5, -1.0, 0.0),
        ]);
        m.faces.push([4, 5, 6]);
        m.faces.push([0, 1, 7]);
        let t = topology(&m);
        assert_eq!(t.components, 2);
        assert_eq!(t.non_manifold_edges, 1);
        assert!(!t.edge_manifold);
    }

    #[test]
    fn flipped_face_is_inconsistent() {
        let mut m = tetra();
        m.faces[3] = [1, 3, 2];
        assert_eq!(topology(&m).inconsistently_oriented_edges, 3);
    }
}
