//! A host batch ([`HostBatch`]) as Burn tensors on a device: normal map
//! `[B, 3, r, r]`, sketch and mask `[B, 1, r, r]`, six silhouettes
//! `[B, 6, r, r]`, all in [0, 1], and which samples have a sketch.

use crate::data::HostBatch;
use burn::tensor::{Device, Int, Tensor, TensorData};

/// One batch on the device.
#[derive(Debug, Clone)]
pub struct TensorBatch {
    pub normal: Tensor<4>,
    pub sketch: Tensor<4>,
    pub mask: Tensor<4>,
    pub silhouettes: Tensor<4>,
    /// Indices of the samples that have a sketch, `None` when all have one.
    pub sketch_index: Option<Tensor<1, Int>>,
    /// How many samples have a sketch.
    pub sketches: usize,
}

impl TensorBatch {
    pub fn new(b: &HostBatch, device: &Device) -> Self {
        let (n, r) = (b.len(), b.resolution);
        let t = |v: &[f32], c: usize| Tensor::<4>::from_data(TensorData::new(v.to_vec(), [n, c, r, r]), device);
        let idx: Vec<i64> = (0..n).filter(|&i| b.has_sketch[i]).map(|i| i as i64).collect();
        let sketches = idx.len();
        Self {
            normal: t(&b.normal, 3),
            sketch: t(&b.sketch, 1),
            mask: t(&b.mask, 1),
            silhouettes: t(&b.silhouettes, 6),
            sketch_index: (sketches != n && sketches > 0)
                .then(|| Tensor::<1, Int>::from_data(TensorData::new(idx, [sketches]), device)),
            sketches,
        }
    }

    pub fn len(&self) -> usize {
        self.normal.dims()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
