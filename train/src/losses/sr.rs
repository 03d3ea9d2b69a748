//! SR-Net's loss (the paper's Eq. 1-4, DESIGN.md section 6):
//!
//! * Eq. 1: `L_sketch = mean |S_hat - S|` over the pixels of the sketch;
//! * Eq. 2: `L_sil = mean |M_hat - M|` over the pixels of the front silhouette;
//! * Eq. 3: `L_perc = sum_l mean (phi_l(S_hat) - phi_l(S))^2`, phi_l the frozen
//!   VGG16 activations after relu1_2, relu2_2, relu3_3 and relu4_3 of the
//!   sketch repeated to three channels;
//! * Eq. 4: `L = w_s L_sketch + w_m L_sil + w_p L_perc` with weights 1, 1, 3.
//!
//! Samples without a sketch (shards made before the NPR stage ran, with
//! `data.missing_sketch = "mask"`) are left out of Eq. 1 and 3: both are
//! averaged over the samples that have one, and are 0 when none has.

use crate::batch::TensorBatch;
use crate::host::scalar;
use crate::nets::unet::{SILHOUETTE, SKETCH};
use crate::nets::vgg::Vgg16Features;
use burn::tensor::Tensor;

/// Loss weights (Eq. 1-4) and the VGG16 weights of the perceptual term.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SrLossConfig {
    #[serde(default = "one")]
    pub sketch_weight: f64,
    #[serde(default = "one")]
    pub silhouette_weight: f64,
    #[serde(default = "three")]
    pub perceptual_weight: f64,
    /// torchvision `vgg16` checkpoint (`.pth`) or safetensors with the same
    /// keys (`features.<i>.weight|bias`); relative paths are relative to the
    /// working directory. Empty: random frozen features (with a warning).
    #[serde(default)]
    pub vgg_weights: String,
}

fn one() -> f64 {
    1.0
}
fn three() -> f64 {
    3.0
}

impl Default for SrLossConfig {
    fn default() -> Self {
        Self { sketch_weight: 1.0, silhouette_weight: 1.0, perceptual_weight: 3.0, vgg_weights: String::new() }
    }
}

/// The loss and its terms for one batch.
#[derive(Debug, Clone)]
pub struct Loss {
    /// Eq. 4, a one-element tensor (what backward runs on).
    pub total: Tensor<1>,
    pub sketch: Option<Tensor<1>>,
    pub silhouette: Tensor<1>,
    pub perceptual: Option<Tensor<1>>,
}

/// The loss terms as numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossValues {
    pub total: f64,
    /// `None` when no sample of the batch has a sketch.
    pub sketch: Option<f64>,
    pub silhouette: f64,
    pub perceptual: Option<f64>,
}

impl Loss {
    pub fn values(&self) -> LossValues {
        LossValues {
            total: scalar(&self.total),
            sketch: self.sketch.as_ref().map(scalar),
            silhouette: scalar(&self.silhouette),
            perceptual: self.perceptual.as_ref().map(scalar),
        }
    }
}

/// Channel `c` of `[B, C, H, W]` as `[B, 1, H, W]`.
pub fn channel(x: &Tensor<4>, c: usize) -> Tensor<4> {
    let [b, _, h, w] = x.dims();
    x.clone().slice([0..b, c..c + 1, 0..h, 0..w])
}

/// Eq. 3 between two `[B, 1, H, W]` sketches.
pub fn perceptual(vgg: &Vgg16Features, pred: Tensor<4>, target: Tensor<4>) -> Tensor<1> {
    let rgb = |x: Tensor<4>| Tensor::cat(vec![x.clone(), x.clone(), x], 1);
    let fp = vgg.features(rgb(pred));
    let ft = vgg.features(rgb(target).detach());
    let mut sum: Option<Tensor<1>> = None;
    for (p, t) in fp.into_iter().zip(ft) {
        let d = (p - t.detach()).powi_scalar(2).mean();
        sum = Some(match sum {
            Some(s) => s + d,
            None => d,
        });
    }
    sum.expect("four levels")
}

/// Eq. 1-4 for a batch of SR-Net outputs `[B, 2, H, W]` (after the sigmoid).
pub fn sr_loss(out: Tensor<4>, batch: &TensorBatch, vgg: &Vgg16Features, w: &SrLossConfig) -> Loss {
    let silhouette = (channel(&out, SILHOUETTE) - batch.mask.clone()).abs().mean();
    let mut total = silhouette.clone().mul_scalar(w.silhouette_weight);
    let (mut sketch, mut perc) = (None, None);
    if batch.sketches > 0 {
        let (mut ps, mut ts) = (channel(&out, SKETCH), batch.sketch.clone());
        if let Some(idx) = &batch.sketch_index {
            ps = ps.select(0, idx.clone());
            ts = ts.select(0, idx.clone());
        }
        let l1 = (ps.clone() - ts.clone()).abs().mean();
        total = total + l1.clone().mul_scalar(w.sketch_weight);
        sketch = Some(l1);
        if w.perceptual_weight > 0.0 {
            let p = perceptual(vgg, ps, ts);
            total = total + p.clone().mul_scalar(w.perceptual_weight);
            perc = Some(p);
        }
    }
    Loss { total, sketch, silhouette, perceptual: perc }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{HostBatch, Item, Sample};
    use burn::tensor::Device;
    use std::path::PathBuf;

    fn batch(with_sketch: &[bool], r: usize) -> HostBatch {
        let rr = r * r;
        let items = with_sketch
            .iter()
            .enumerate()
            .map(|(i, &s)| Item {
                seq: i,
                sample: Sample {
                    key: format!("k{i}"),
                    shard: PathBuf::from("x.tar"),
                    normal: vec![0.5; 3 * rr],
                    sketch: s.then(|| (0..rr).map(|p| (p % 3 == 0) as u8 as f32).collect()),
                    mask: (0..rr).map(|p| (p % 2) as f32).collect(),
                    silhouettes: vec![1.0; 6 * rr],
                    depth: vec![0.0; rr],
                    meta: None,
                },
            })
            .collect();
        HostBatch::new(items, r)
    }

    #[test]
    fn terms_and_masking() {
        let device = Device::flex();
        let vgg = Vgg16Features::random(&device);
        let w = SrLossConfig::default();
        let r = 16;
        // Prediction 0.5 everywhere: every L1 is 0.5 against binary targets.
        let out = Tensor::<4>::ones([3, 2, r, r], &device).mul_scalar(0.5);
        let all = TensorBatch::new(&batch(&[true, true, true], r), &device);
        let v = sr_loss(out.clone(), &all, &vgg, &w).values();
        assert!((v.silhouette - 0.5).abs() < 1e-6 && (v.sketch.unwrap() - 0.5).abs() < 1e-6, "{v:?}");
        let p = v.perceptual.unwrap();
        assert!(p > 0.0);
        assert!((v.total - (0.5 + 0.5 + 3.0 * p)).abs() < 1e-4 * v.total.max(1.0), "{v:?}");
        // One sample without a sketch: the sketch terms average over the other two.
        let some = TensorBatch::new(&batch(&[true, false, true], r), &device);
        assert_eq!(some.sketches, 2);
        let v2 = sr_loss(out.clone(), &some, &vgg, &w).values();
        assert!((v2.sketch.unwrap() - 0.5).abs() < 1e-6);
        assert!((v2.perceptual.unwrap() - p).abs() < 1e-4 * p, "same per-sample content");
        // None with a sketch: silhouette only.
        let none = TensorBatch::new(&batch(&[false, false, false], r), &device);
        let v3 = sr_loss(out, &none, &vgg, &w).values();
        assert_eq!((v3.sketch, v3.perceptual), (None, None));
        assert!((v3.total - 0.5).abs() < 1e-6);
    }

    #[test]
    fn perfect_prediction_has_zero_loss() {
        let device = Device::flex();
        let vgg = Vgg16Features::random(&device);
        let b = batch(&[true, true], 16);
        let tb = TensorBatch::new(&b, &device);
        let out = Tensor::cat(vec![tb.sketch.clone(), tb.mask.clone()], 1);
        let v = sr_loss(out, &tb, &vgg, &SrLossConfig::default()).values();
        assert!(v.total.abs() < 1e-9, "{v:?}");
    }
}
