//! The mesh every prediction deforms (DESIGN.md section 6): an icosphere
//! (level 4: 2562 vertices, 5120 faces) centred at the origin of the front
//! camera's frame, with its edge list and neighbour lists built once, and
//! the regularisers that use them as tensor ops.

use crate::nets::graph::Neighbours;
use burn::tensor::{Device, Int, Tensor, TensorData};

/// Why a mesh cannot be a template.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TemplateError {
    #[error("the mesh is empty")]
    Empty,
    #[error("face {face} refers to vertex {index}, but the mesh has {vertices}")]
    FaceIndex { face: usize, index: u32, vertices: usize },
}

/// The template's fixed topology.
#[derive(Debug, Clone)]
pub struct Template {
    /// Unit-radius positions scaled by `radius`.
    pub positions: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// Undirected edges, each once (a < b).
    pub edges: Vec<[u32; 2]>,
    /// The two faces on each edge, in the order of `edges` (the pairs of
    /// the normal-consistency term, Eq. 14).
    pub face_pairs: Vec<[u32; 2]>,
    pub radius: f64,
}

impl Template {
    /// The icosphere of `level` (4 gives the paper's 2562 vertices) of `radius`.
    pub fn icosphere(level: u32, radius: f64) -> Self {
        let m = rdsr_data::icosphere::icosphere(level);
        let positions = m.positions.iter().map(|p| (*p * radius).as_vec3().to_array()).collect();
        let edges = edges_of(&m.faces);
        let face_pairs = face_pairs(&m.faces, &edges);
        assert_eq!(face_pairs.len(), edges.len(), "the icosphere is a closed manifold");
        Self { positions, faces: m.faces, edges, face_pairs, radius }
    }

    /// Any triangle mesh as a template (refinement's regularisers on its
    /// own topology): an index past the vertices is refused; the normal
    /// consistency pairs are the edges with exactly two faces.
    pub fn from_mesh(positions: &[glam::DVec3], faces: &[[u32; 3]]) -> Result<Self, TemplateError> {
        if positions.is_empty() || faces.is_empty() {
            return Err(TemplateError::Empty);
        }
        if let Some((face, index)) = faces
            .iter()
            .enumerate()
            .find_map(|(f, t)| t.iter().find(|&&i| i as usize >= positions.len()).map(|&i| (f, i)))
        {
            return Err(TemplateError::FaceIndex { face, index, vertices: positions.len() });
        }
        let edges = edges_of(faces);
        let face_pairs = face_pairs(faces, &edges);
        let positions = positions.iter().map(|p| p.as_vec3().to_array()).collect();
        Ok(Self { positions, faces: faces.to_vec(), edges, face_pairs, radius: 0.0 })
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// The positions as a `[1, V, 3]` tensor.
    pub fn tensor(&self, device: &Device) -> Tensor<3> {
        let flat: Vec<f32> = self.positions.iter().flatten().copied().collect();
        Tensor::from_data(TensorData::new(flat, [1, self.positions.len(), 3]), device)
    }

    /// Index tensors of the template on a device, for the regularisers.
    pub fn topology(&self, device: &Device) -> TemplateTensors {
        let int = |v: Vec<i64>| {
            let n = v.len();
            Tensor::<1, Int>::from_data(TensorData::new(v, [n]), device)
        };
        let mut degree = vec![0f32; self.positions.len()];
        for e in &self.edges {
            degree[e[0] as usize] += 1.0;
            degree[e[1] as usize] += 1.0;
        }
        let inv: Vec<f32> = degree.iter().map(|d| 1.0 / d.max(1.0)).collect();
        TemplateTensors {
            edge_a: int(self.edges.iter().map(|e| e[0] as i64).collect()),
            edge_b: int(self.edges.iter().map(|e| e[1] as i64).collect()),
            neighbours: Neighbours::new(&self.edges, self.positions.len(), device),
            corners: std::array::from_fn(|k| int(self.faces.iter().map(|f| f[k] as i64).collect())),
            pair_a: int(self.face_pairs.iter().map(|p| p[0] as i64).collect()),
            pair_b: int(self.face_pairs.iter().map(|p| p[1] as i64).collect()),
            inv_degree: Tensor::from_data(TensorData::new(inv, [1, self.positions.len(), 1]), device),
        }
    }
}

/// The template's index tensors on one device.
#[derive(Debug, Clone)]
pub struct TemplateTensors {
    edge_a: Tensor<1, Int>,
    edge_b: Tensor<1, Int>,
    /// The edge list as gather/scatter indices (also SD-Net's graph convolutions).
    pub neighbours: Neighbours,
    /// Per face corner k, the vertex index of each face.
    pub corners: [Tensor<1, Int>; 3],
    pair_a: Tensor<1, Int>,
    pair_b: Tensor<1, Int>,
    inv_degree: Tensor<3>,
}

/// The undirected edges of `faces`, each once (a < b), sorted.
fn edges_of(faces: &[[u32; 3]]) -> Vec<[u32; 2]> {
    let mut edges: Vec<[u32; 2]> =
        faces.iter().flat_map(|f| (0..3).map(move |k| [f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3])])).collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// The two faces on each edge that has exactly two, in edge order (on a
/// closed manifold mesh, every edge).
fn face_pairs(faces: &[[u32; 3]], edges: &[[u32; 2]]) -> Vec<[u32; 2]> {
    let mut on_edge: std::collections::BTreeMap<[u32; 2], Vec<u32>> = std::collections::BTreeMap::new();
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            on_edge.entry([a.min(b), a.max(b)]).or_default().push(f as u32);
        }
    }
    edges
        .iter()
        .filter_map(|e| match on_edge[e].as_slice() {
            &[a, b] => Some([a, b]),
            _ => None,
        })
        .collect()
}

impl TemplateTensors {
    /// The uniform Laplacian `L v = v_i - mean_{j in N(i)} v_j`, `[B, V, 3]`
    /// (gather and scatter-add over the edge list, never a dense V x V matrix).
    pub fn laplacian(&self, verts: Tensor<3>) -> Tensor<3> {
        let sum = self.neighbours.sum(verts.clone());
        verts - sum * self.inv_degree.clone()
    }

    /// Unit face normals `[B, F, 3]` (counter-clockwise faces, outwards).
    pub fn face_normals(&self, verts: Tensor<3>) -> Tensor<3> {
        let [a, b, c] = self.corners.clone().map(|k| verts.clone().select(1, k));
        let n = (b - a.clone()).cross(c - a, 2);
        let len = (n.clone() * n.clone()).sum_dim(2).add_scalar(1e-20).sqrt();
        n / len
    }

    /// `1 - cos` of the angle between the normals of the two faces on each edge, `[B, E]`.
    pub fn normal_cosines_complement(&self, verts: Tensor<3>) -> Tensor<2> {
        let n = self.face_normals(verts);
        let cos = (n.clone().select(1, self.pair_a.clone()) * n.select(1, self.pair_b.clone())).sum_dim(2);
        cos.neg().add_scalar(1.0).squeeze_dim::<2>(2)
    }

    /// Squared edge lengths `[B, E]`.
    pub fn edge_lengths2(&self, verts: Tensor<3>) -> Tensor<2> {
        let d = verts.clone().select(1, self.edge_a.clone()) - verts.select(1, self.edge_b.clone());
        (d.clone() * d).sum_dim(2).squeeze_dim::<2>(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_sphere_counts_and_regularisers() {
        let t = Template::icosphere(4, 0.5);
        assert_eq!((t.vertex_count(), t.faces.len(), t.edges.len()), (2562, 5120, 7680));
        let device = Device::flex();
        let tt = t.topology(&device);
        let v = t.tensor(&device);
        // The Laplacian equals v_i minus the mean of its ring, computed here from the faces,
        // and on a sphere it points outwards.
        let lap: Vec<f32> = tt.laplacian(v.clone()).into_data().try_to_vec::<f32>().unwrap();
        let mut ring = vec![std::collections::BTreeSet::new(); t.vertex_count()];
        for f in &t.faces {
            for k in 0..3 {
                ring[f[k] as usize].insert(f[(k + 1) % 3]);
                ring[f[k] as usize].insert(f[(k + 2) % 3]);
            }
        }
        for (i, r) in ring.iter().enumerate() {
            let p = t.positions[i];
            for d in 0..3 {
                let mean = r.iter().map(|&j| t.positions[j as usize][d]).sum::<f32>() / r.len() as f32;
                assert!((lap[3 * i + d] - (p[d] - mean)).abs() < 1e-6, "vertex {i}");
            }
            let out: f32 = (0..3).map(|d| lap[3 * i + d] * p[d]).sum();
            assert!(out > 0.0, "vertex {i}: the Laplacian points inwards");
        }
        // A translated mesh has the same Laplacian and edge lengths.
        let shifted = v.clone().add_scalar(0.3);
        let d: f32 = (tt.laplacian(shifted.clone()) - tt.laplacian(v.clone())).abs().max().into_scalar();
        assert!(d < 1e-6);
        let e: Vec<f32> = tt.edge_lengths2(v).into_data().try_to_vec::<f32>().unwrap();
        let mean = e.iter().sum::<f32>() / e.len() as f32;
        // Level 4 edges of a unit sphere are about 0.0795 long (here r = 0.5).
        assert!((mean.sqrt() - 0.0397).abs() < 0.004, "mean edge {}", mean.sqrt());
    }
}
