//! Polygon soup as read from a file, before triangulation.

use crate::mesh::Mesh;
use glam::DVec3;

/// Vertices and polygon faces (each at least 3 valid indices).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolygonMesh {
    pub positions: Vec<DVec3>,
    pub polygons: Vec<Vec<u32>>,
}

impl PolygonMesh {
    /// Fan triangulation from each polygon's first vertex: exact for the
    /// triangles and convex polygons of the collections we target.
    pub fn triangulate(self) -> Mesh {
        let mut faces = Vec::with_capacity(self.polygons.len());
        for p in &self.polygons {
            for k in 1..p.len() - 1 {
                faces.push([p[0], p[k], p[k + 1]]);
            }
        }
        Mesh { positions: self.positions, faces }
    }
}
