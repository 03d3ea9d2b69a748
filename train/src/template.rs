//! The mesh every prediction deforms (DESIGN.md section 6): an icosphere
//! (level 4: 2562 vertices, 5120 faces) centred at the origin of the front
//! camera's frame, with its edge list and neighbour lists built once, and
//! the regularisers that use them as tensor ops.

use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};

/// The template's fixed topology.
#[derive(Debug, Clone)]
pub struct Template {
    /// Unit-radius positions scaled by `radius`.
    pub positions: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// Undirected edges, each once (a < b).
    pub edges: Vec<[u32; 2]>,
    pub radius: f64,
}

impl Template {
    /// The icosphere of `level` (4 gives the paper's 2562 vertices) of `radius`.
    pub fn icosphere(level: u32, radius: f64) -> Self {
        let m = rdsr_data::icosphere::icosphere(level);
        let positions = m.positions.iter().map(|p| (*p * radius).as_vec3().to_array()).collect();
        let mut edges: Vec<[u32; 2]> = m
            .faces
            .iter()
            .flat_map(|f| (0..3).map(move |k| [f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3])]))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        Self { positions, faces: m.faces, edges, radius }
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
        // Both directions of every edge: the neighbour sums of the Laplacian.
        let src: Vec<i64> = self.edges.iter().flat_map(|e| [e[0] as i64, e[1] as i64]).collect();
        let dst: Vec<i64> = self.edges.iter().flat_map(|e| [e[1] as i64, e[0] as i64]).collect();
        let mut degree = vec![0f32; self.positions.len()];
        for e in &self.edges {
            degree[e[0] as usize] += 1.0;
            degree[e[1] as usize] += 1.0;
        }
        let inv: Vec<f32> = degree.iter().map(|d| 1.0 / d.max(1.0)).collect();
        TemplateTensors {
            edge_a: int(self.edges.iter().map(|e| e[0] as i64).collect()),
            edge_b: int(self.edges.iter().map(|e| e[1] as i64).collect()),
            src: int(src),
            dst: int(dst),
            inv_degree: Tensor::from_data(TensorData::new(inv, [1, self.positions.len(), 1]), device),
        }
    }
}

/// The template's index tensors on one device.
#[derive(Debug, Clone)]
pub struct TemplateTensors {
    edge_a: Tensor<1, Int>,
    edge_b: Tensor<1, Int>,
    src: Tensor<1, Int>,
    dst: Tensor<1, Int>,
    inv_degree: Tensor<3>,
}

impl TemplateTensors {
    /// The uniform Laplacian `L v = v_i - mean_{j in N(i)} v_j`, `[B, V, 3]`
    /// (gather and scatter-add over the edge list, never a dense V x V matrix).
    pub fn laplacian(&self, verts: Tensor<3>) -> Tensor<3> {
        let sum = Tensor::<3>::zeros(verts.dims(), &verts.device()).select_assign(
            1,
            self.src.clone(),
            verts.clone().select(1, self.dst.clone()),
            IndexingUpdateOp::Add,
        );
        verts - sum * self.inv_degree.clone()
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
