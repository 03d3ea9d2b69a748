//! The mesh regularisers of the paper (Eq. 12-14), on meshes with the
//! template's topology, each a mean over the batch:
//! * Eq. 12, Laplacian: mean over vertices of `|(L v)_i|_1`, L the
//!   template's fixed uniform Laplacian (`v_i` minus the mean of its ring);
//! * Eq. 13, edge length: mean over edges of `|v_i - v_j|^2`;
//! * Eq. 14, normal consistency: mean over the face pairs on each edge of
//!   `1 - cos` of the angle between their normals (as PyTorch3D's
//!   `mesh_normal_consistency`).

use crate::template::TemplateTensors;
use burn::tensor::Tensor;

/// Eq. 12.
pub fn laplacian_l1(topo: &TemplateTensors, verts: Tensor<3>) -> Tensor<1> {
    topo.laplacian(verts).abs().sum_dim(2).mean()
}

/// Eq. 13.
pub fn edge_length2(topo: &TemplateTensors, verts: Tensor<3>) -> Tensor<1> {
    topo.edge_lengths2(verts).mean()
}

/// Eq. 14.
pub fn normal_consistency(topo: &TemplateTensors, verts: Tensor<3>) -> Tensor<1> {
    topo.normal_cosines_complement(verts).mean()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::template::Template;
    use burn::tensor::Device;

    /// Level 0, the icosahedron, where every term has a closed form.
    #[test]
    fn icosahedron_values_by_hand() {
        let device = Device::flex();
        let t = Template::icosphere(0, 1.0);
        assert_eq!((t.vertex_count(), t.faces.len(), t.edges.len(), t.face_pairs.len()), (12, 20, 30, 30));
        let topo = t.topology(&device);
        let v = t.tensor(&device);
        // Every vertex has 5 neighbours on a ring; their mean lies on the
        // axis at cos(atan(2)) = 1/sqrt(5) of the radius: |L v| = 1 - 1/sqrt(5) along the axis.
        let along = 1.0 - 1.0 / 5f64.sqrt();
        // f32 sums of tens of terms against closed forms: a relative bound of
        // about 80 ulp, whatever order the CPU's vector width sums them in.
        let close = |got: f64, want: f64| (got - want).abs() <= 1e-5 * want.abs().max(0.1);
        let lap = topo.laplacian(v.clone()).into_data().try_to_vec::<f32>().unwrap();
        let l1_want: f64 =
            (0..12).map(|i| (0..3).map(|d| (t.positions[i][d] as f64 * along).abs()).sum::<f64>()).sum::<f64>() / 12.0;
        for i in 0..12 {
            for d in 0..3 {
                assert!(close(lap[3 * i + d] as f64, t.positions[i][d] as f64 * along));
            }
        }
        let l1 = laplacian_l1(&topo, v.clone()).into_scalar::<f32>() as f64;
        assert!(close(l1, l1_want), "{l1} vs {l1_want}");
        // Edge of the unit icosahedron: 4 / sqrt(10 + 2 sqrt 5).
        let edge = 4.0 / (10.0 + 2.0 * 5f64.sqrt()).sqrt();
        let e = edge_length2(&topo, v.clone()).into_scalar::<f32>() as f64;
        assert!(close(e, edge * edge), "{e} vs {}", edge * edge);
        // Dihedral angle of the icosahedron: arccos(-sqrt(5)/3); the normals differ by pi minus it.
        let cos = 5f64.sqrt() / 3.0;
        let nc = normal_consistency(&topo, v.clone()).into_scalar::<f32>() as f64;
        assert!(close(nc, 1.0 - cos), "{nc} vs {}", 1.0 - cos);
        // Batch mean: a second, doubled copy has 2x the Laplacian, 4x the edges, the same normals.
        let two = Tensor::cat(vec![v.clone(), v.mul_scalar(2.0)], 0);
        let l2 = laplacian_l1(&topo, two.clone()).into_scalar::<f32>() as f64;
        assert!(close(l2, 1.5 * l1_want));
        let e2 = edge_length2(&topo, two.clone()).into_scalar::<f32>() as f64;
        assert!(close(e2, 2.5 * edge * edge));
        let n2 = normal_consistency(&topo, two).into_scalar::<f32>() as f64;
        assert!(close(n2, 1.0 - cos));
    }
}
