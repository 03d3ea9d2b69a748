//! SR-Net (DESIGN.md section 6; the paper's sketch renderer, Sec. 3.1): a
//! U-Net with four levels that maps a normal map (3 x H x W in [0, 1]) to
//! a sketch and a silhouette (2 x H x W, sigmoid).
//!
//! * double conv = (conv 3x3, padding 1 + BatchNorm + ReLU) x 2;
//! * down = 2x2 max-pool + double conv;
//! * up = bilinear x2 (corners aligned) + concatenation with the skip
//!   (skip first) + double conv whose middle width is half its input width;
//! * a double conv at each end: the first on the input, the last inside the
//!   top up level, then a 1x1 conv to the two outputs and a sigmoid.
//!
//! With the paper's widths (encoder 64 128 256 512 512, decoder 256 128 64
//! 64) this is the common bilinear U-Net of 17.3 M parameters.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::module::{interpolate, max_pool2d};
use burn::tensor::ops::{InterpolateMode, InterpolateOptions, MaxPoolOptions};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Output channel of the sketch.
pub const SKETCH: usize = 0;
/// Output channel of the silhouette.
pub const SILHOUETTE: usize = 1;

/// (conv 3x3 + BatchNorm + ReLU) x 2.
#[derive(Module, Debug)]
pub struct DoubleConv {
    pub conv1: Conv2d,
    pub bn1: BatchNorm,
    pub conv2: Conv2d,
    pub bn2: BatchNorm,
}

fn conv3x3(cin: usize, cout: usize, device: &Device) -> Conv2d {
    // No bias: the BatchNorm after it has one.
    Conv2dConfig::new([cin, cout], [3, 3])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .with_bias(false)
        .init(device)
}

impl DoubleConv {
    pub fn new(cin: usize, cmid: usize, cout: usize, momentum: f64, device: &Device) -> Self {
        let bn = |c| BatchNormConfig::new(c).with_momentum(momentum).init(device);
        Self { conv1: conv3x3(cin, cmid, device), bn1: bn(cmid), conv2: conv3x3(cmid, cout, device), bn2: bn(cout) }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = relu(self.bn1.forward(self.conv1.forward(x)));
        relu(self.bn2.forward(self.conv2.forward(x)))
    }
}

/// 2x2 max-pool, then a double conv.
#[derive(Module, Debug)]
pub struct Down {
    pub conv: DoubleConv,
}

impl Down {
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.conv.forward(max_pool2d(x, MaxPoolOptions::new([2, 2])))
    }
}

/// Bilinear x2 up-sampling, concatenation with the skip, double conv.
#[derive(Module, Debug)]
pub struct Up {
    pub conv: DoubleConv,
}

/// Bilinear up-sampling by 2 with aligned corners (PyTorch's
/// `Upsample(scale_factor=2, mode="bilinear", align_corners=True)`).
///
/// On flex, Burn's `interpolate` (its fastest form there). CubeCL's
/// backends (wgpu, cuda) have no backward for it in Burn 0.22
/// (tracel-ai/burn#3863), so there it is [`upsample2_separable`], whose
/// backward is `select`'s scatter-add, which every backend has.
pub fn upsample2(x: Tensor<4>) -> Tensor<4> {
    if crate::backend::is_flex(&x.device()) {
        upsample2_interpolate(x)
    } else {
        upsample2_separable(x)
    }
}

/// [`upsample2`] by Burn's `interpolate`.
pub fn upsample2_interpolate(x: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Bilinear).with_align_corners(true).with_output_size([2 * h, 2 * w]),
    )
}

/// [`upsample2`] as two separable passes, rows then columns, each a
/// `select` (a gather with fixed indices) and a fixed-weight blend. Equal
/// to [`upsample2_interpolate`] within rounding: the unit test below holds
/// it to 1e-6, forward and backward.
pub fn upsample2_separable(x: Tensor<4>) -> Tensor<4> {
    let x = upsample2_axis(x, 2);
    upsample2_axis(x, 3)
}

/// One axis of [`upsample2`]: output `i` of `2n` blends inputs `lo[i]` and
/// `lo[i] + 1` at the aligned-corners source `i (n - 1) / (2n - 1)`.
fn upsample2_axis(x: Tensor<4>, dim: usize) -> Tensor<4> {
    let n = x.dims()[dim];
    let device = x.device();
    let (lo, hi, frac) = upsample2_taps(n);
    let mut shape = [1; 4];
    shape[dim] = 2 * n;
    let int = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v, [2 * n]), &device);
    let frac = Tensor::<1>::from_data(TensorData::new(frac, [2 * n]), &device).reshape(shape);
    let a = x.clone().select(dim, int(lo));
    let b = x.select(dim, int(hi));
    a.clone() + (b - a) * frac
}

/// The taps of one axis of [`upsample2`] from `n` to `2n` samples: the
/// lower and upper source index and the upper one's weight, per output.
fn upsample2_taps(n: usize) -> (Vec<i64>, Vec<i64>, Vec<f32>) {
    let m = 2 * n;
    let scale = if m > 1 { (n - 1) as f64 / (m - 1) as f64 } else { 0.0 };
    let mut lo = Vec::with_capacity(m);
    let mut hi = Vec::with_capacity(m);
    let mut frac = Vec::with_capacity(m);
    for i in 0..m {
        let src = i as f64 * scale;
        let a = (src.floor() as usize).min(n - 1);
        lo.push(a as i64);
        hi.push((a + 1).min(n - 1) as i64);
        frac.push((src - a as f64) as f32);
    }
    (lo, hi, frac)
}

impl Up {
    pub fn forward(&self, x: Tensor<4>, skip: Tensor<4>) -> Tensor<4> {
        self.conv.forward(Tensor::cat(vec![skip, upsample2(x)], 1))
    }
}

/// The U-Net's widths, any input and output channels: SR-Net is 3 -> 2
/// (normal map to sketch and silhouette), DM-Net 2 -> 1 (sketch and mask to
/// the displacement map).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UNetConfig {
    /// Output widths of the first double conv and of the down levels (one
    /// more than `decoder_widths`; the last is the bottleneck).
    pub encoder_widths: Vec<usize>,
    /// Output widths of the up levels, deepest first.
    pub decoder_widths: Vec<usize>,
    /// BatchNorm running-statistics momentum (PyTorch's default 0.1).
    #[serde(default = "bn_momentum")]
    pub batch_norm_momentum: f64,
}

fn bn_momentum() -> f64 {
    0.1
}

impl UNetConfig {
    /// The values a U-Net cannot be built with, as one message.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if self.encoder_widths.len() != self.decoder_widths.len() + 1 || self.decoder_widths.is_empty() {
            return Err(format!(
                "encoder_widths needs one value more than decoder_widths (got {} and {})",
                self.encoder_widths.len(),
                self.decoder_widths.len()
            )
            .into());
        }
        if self.encoder_widths.iter().chain(&self.decoder_widths).any(|&w| w == 0) {
            return Err("widths must be positive".into());
        }
        if !(0.0..=1.0).contains(&self.batch_norm_momentum) {
            return Err("batch_norm_momentum must be in [0, 1]".into());
        }
        Ok(())
    }
}

/// SR-Net's U-Net (DESIGN.md section 6): its widths (`encoder_widths`,
/// `decoder_widths`, `batch_norm_momentum`, the keys of [`UNetConfig`]) at
/// a resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SrModelConfig {
    /// Side of the square images the network sees; the 128x128 shards are
    /// reduced by an integer factor (area average for the normal map, any-pixel
    /// for sketch lines, majority for silhouettes). Must divide by 2^levels.
    #[serde(default = "d_resolution")]
    pub resolution: usize,
    /// Paper: encoder 64 128 256 512 512, decoder 256 128 64 64.
    #[serde(flatten)]
    pub unet: UNetConfig,
}

fn d_resolution() -> usize {
    128
}

impl SrModelConfig {
    /// The paper's widths at 128x128.
    pub fn paper() -> Self {
        Self {
            resolution: 128,
            unet: UNetConfig {
                encoder_widths: vec![64, 128, 256, 512, 512],
                decoder_widths: vec![256, 128, 64, 64],
                batch_norm_momentum: 0.1,
            },
        }
    }

    /// Number of down (and up) levels.
    pub fn levels(&self) -> usize {
        self.unet.decoder_widths.len()
    }
}

/// SR-Net is the U-Net from normal maps to sketch and silhouette.
pub type SrNet = UNet;

/// The U-Net (SR-Net, DM-Net).
#[derive(Module, Debug)]
pub struct UNet {
    pub inc: DoubleConv,
    pub downs: Vec<Down>,
    pub ups: Vec<Up>,
    /// 1x1 conv to the sketch and silhouette logits.
    pub head: Conv2d,
}

impl UNet {
    /// A freshly initialised SR-Net (3 -> 2; Kaiming-uniform convs, as
    /// PyTorch); seed the device first for reproducible weights.
    pub fn new(cfg: &SrModelConfig, device: &Device) -> Self {
        Self::with_channels(&cfg.unet, 3, 2, device)
    }

    /// A freshly initialised U-Net from `cin` to `cout` channels.
    pub fn with_channels(cfg: &UNetConfig, cin: usize, cout: usize, device: &Device) -> Self {
        let (e, d, m) = (&cfg.encoder_widths, &cfg.decoder_widths, cfg.batch_norm_momentum);
        let inc = DoubleConv::new(cin, e[0], e[0], m, device);
        let downs = (1..e.len()).map(|k| Down { conv: DoubleConv::new(e[k - 1], e[k], e[k], m, device) }).collect();
        // Up level k (deepest first) takes the previous output and encoder level L-1-k.
        let levels = d.len();
        let mut prev = e[levels];
        let ups = (0..levels)
            .map(|k| {
                let cin = prev + e[levels - 1 - k];
                prev = d[k];
                Up { conv: DoubleConv::new(cin, cin / 2, d[k], m, device) }
            })
            .collect();
        let head = Conv2dConfig::new([d[levels - 1], cout], [1, 1]).init(device);
        Self { inc, downs, ups, head }
    }

    /// The output logits, `[batch, cout, H, W]` (SR-Net: sketch and silhouette).
    pub fn logits(&self, input: Tensor<4>) -> Tensor<4> {
        let mut skips = vec![self.inc.forward(input)];
        for down in &self.downs {
            let x = down.forward(skips.last().expect("inc output").clone());
            skips.push(x);
        }
        let mut x = skips.pop().expect("bottleneck");
        for up in &self.ups {
            x = up.forward(x, skips.pop().expect("one skip per up level"));
        }
        self.head.forward(x)
    }

    /// Sketch (channel [`SKETCH`]) and silhouette (channel [`SILHOUETTE`]) in (0, 1).
    pub fn forward(&self, normal: Tensor<4>) -> Tensor<4> {
        sigmoid(self.logits(normal))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn small() -> SrModelConfig {
        SrModelConfig {
            resolution: 32,
            unet: UNetConfig {
                encoder_widths: vec![4, 6, 8, 10, 10],
                decoder_widths: vec![8, 6, 4, 4],
                batch_norm_momentum: 0.1,
            },
        }
    }

    fn ramp(shape: [usize; 4], device: &Device) -> Tensor<4> {
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    #[test]
    fn double_conv_shape_and_relu() {
        let device = Device::flex();
        let dc = DoubleConv::new(3, 5, 7, 0.1, &device);
        let y = dc.forward(ramp([2, 3, 9, 11], &device));
        assert_eq!(y.dims(), [2, 7, 9, 11]);
        let v = y.into_data().try_to_vec::<f32>().unwrap();
        assert!(v.iter().all(|&x| x >= 0.0), "ReLU output is non-negative");
    }

    #[test]
    fn down_and_up_shapes() {
        let device = Device::flex();
        let down = Down { conv: DoubleConv::new(4, 6, 6, 0.1, &device) };
        assert_eq!(down.forward(ramp([1, 4, 16, 16], &device)).dims(), [1, 6, 8, 8]);
        let up = Up { conv: DoubleConv::new(10, 5, 3, 0.1, &device) };
        let y = up.forward(ramp([1, 6, 8, 8], &device), ramp([1, 4, 16, 16], &device));
        assert_eq!(y.dims(), [1, 3, 16, 16]);
    }

    #[test]
    fn bilinear_upsampling_aligns_corners() {
        let device = Device::flex();
        let x = Tensor::<4>::from_data(TensorData::new(vec![0.0f32, 1.0, 2.0, 3.0], [1, 1, 2, 2]), &device);
        let y = upsample2(x).into_data().try_to_vec::<f32>().unwrap();
        // Corners kept; the row between 0 and 1 is 0, 1/3, 2/3, 1.
        assert_eq!(y.len(), 16);
        for (got, want) in y[..4].iter().zip([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]) {
            assert!((got - want).abs() < 1e-6, "{y:?}");
        }
        assert!((y[15] - 3.0).abs() < 1e-6);
    }

    /// The separable `upsample2` against Burn's `interpolate` (bilinear,
    /// aligned corners) on flex, forward and backward (a weighted sum's gradient), at even,
    /// odd and one-sample sides.
    #[test]
    fn upsample2_separable_equals_interpolate_forward_and_backward() {
        let device = Device::flex().autodiff();
        for [h, w] in [[8usize, 8], [5, 7], [1, 4], [16, 3]] {
            let shape = [2, 3, h, w];
            let x = ramp(shape, &device).require_grad();
            let weight = ramp([2, 3, 2 * h, 2 * w], &device) - 0.5;
            let y = upsample2_separable(x.clone());
            let y_ref = upsample2_interpolate(x.clone());
            let grads = (y.clone() * weight.clone()).sum().backward();
            let gx = x.grad(&grads).unwrap();
            let x2 = ramp(shape, &device).require_grad();
            let grads_ref = (upsample2_interpolate(x2.clone()) * weight).sum().backward();
            let gx_ref = x2.grad(&grads_ref).unwrap();
            let close = |a: Vec<f32>, b: Vec<f32>, what: &str| {
                assert_eq!(a.len(), b.len());
                let worst = a.iter().zip(&b).map(|(a, b)| (a - b).abs() / (1.0 + b.abs())).fold(0.0f32, f32::max);
                assert!(worst <= 1e-6, "{what} at {h}x{w}: {worst:e}");
            };
            close(
                y.into_data().try_to_vec::<f32>().unwrap(),
                y_ref.into_data().try_to_vec::<f32>().unwrap(),
                "forward",
            );
            close(
                gx.into_data().try_to_vec::<f32>().unwrap(),
                gx_ref.into_data().try_to_vec::<f32>().unwrap(),
                "backward",
            );
        }
    }

    #[test]
    fn unet_output_size_and_sigmoid_range() {
        let device = Device::flex();
        device.seed(3);
        let net = SrNet::new(&small(), &device);
        for side in [32usize, 128] {
            let y = net.forward(ramp([2, 3, side, side], &device));
            assert_eq!(y.dims(), [2, 2, side, side]);
            let v = y.into_data().try_to_vec::<f32>().unwrap();
            assert!(v.iter().all(|&x| x > 0.0 && x < 1.0), "sigmoid range");
        }
    }

    #[test]
    fn paper_widths_have_the_usual_parameter_count() {
        let device = Device::flex();
        let net = SrNet::new(&SrModelConfig::paper(), &device);
        // The bilinear U-Net without conv biases before BatchNorm.
        let n = net.num_params();
        assert!((17_200_000..17_300_000).contains(&n), "{n}");
    }
}
