//! Host-side tensor helpers: numbers and vertex buffers in and out of
//! Burn tensors. Below every other module of the crate (it depends on
//! nothing of it), so that losses, the renderer, refinement and the tasks
//! can all share them.

use anyhow::Result;
use burn::tensor::{Device, Tensor, TensorData};
use glam::DVec3;

/// A one-element tensor as a number.
pub fn scalar(t: &Tensor<1>) -> f64 {
    t.clone().into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 loss")[0] as f64
}

/// A tensor's values on the host, as f32.
pub fn to_host<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().map_err(|e| anyhow::anyhow!("{e:?}"))
}

/// Flat xyz triples (as [`to_host`] gives vertex tensors) as points.
pub fn points(xyz: &[f32]) -> Vec<DVec3> {
    xyz.chunks(3).map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64)).collect()
}

/// Host vertex positions as f32 `x, y, z` runs (the renderers' layout).
pub fn xyz(positions: &[DVec3]) -> Vec<f32> {
    positions.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect()
}

/// A tensor of host vertex positions `[1, V, 3]` (f32).
pub fn positions_tensor(positions: &[DVec3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(xyz(positions), [1, positions.len(), 3]), device)
}
