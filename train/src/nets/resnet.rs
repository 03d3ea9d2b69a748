//! ResNet-50, the trunk of SD-Net (the paper's sketch-to-depth network):
//! torchvision's `resnet50()` (v1.5) without the average pool and the
//! classifier, mapping `[B, in_channels, H, W]` to
//! `[B, out_channels, H / stride, W / stride]`.
//!
//! * stem: conv 7x7 (stride 2, padding 3, no bias) + BatchNorm + ReLU +
//!   max-pool 3x3 (stride 2, padding 1); with `stem_downsample = false` the
//!   conv has stride 1 and there is no max-pool (output stride 8 instead of
//!   32, for small images);
//! * four layers of bottleneck blocks (1x1, 3x3, 1x1 convs, each followed
//!   by BatchNorm; ReLU after the first two and after the residual add).
//!   Layer k has width `width * 2^(k-1)` and outputs 4x that; the first
//!   block of layers 2-4 has stride 2 on its 3x3 conv (v1.5), and the first
//!   block of every layer has a downsample shortcut (1x1 conv with the
//!   block's stride, no bias, + BatchNorm).
//!
//! The module tree gives torchvision's parameter paths (`conv1.weight`,
//! `bn1.*`, `layer<k>.<i>.conv1` ... `bn3`) except the shortcut, which
//! torchvision keeps in an `nn.Sequential` (`layer<k>.0.downsample.0` the
//! conv, `.1` the BatchNorm) and we in [`Downsample`] (`conv`, `bn`): the
//! loader remaps those keys, Burn's store maps BatchNorm's `weight`/`bias`
//! to `gamma`/`beta`, and `fc.*` and the `num_batches_tracked` counters of
//! the file are counted as unused. BatchNorm epsilon is PyTorch's 1e-5.
//!
//! Weights come from a local file (DESIGN.md section 6: nothing is
//! downloaded): torchvision's `resnet50` checkpoint (`.pth`) or a
//! safetensors file with the same keys.

use crate::nets::weights::{load_torchvision, WeightsProvenance};
use anyhow::{anyhow, bail, Result};
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::store::{ApplyError, KeyRemapper};
use burn::tensor::activation::relu;
use burn::tensor::module::max_pool2d;
use burn::tensor::ops::MaxPoolOptions;
use burn::tensor::{Device, Tensor};
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Channel expansion of a bottleneck block (its output is 4x its width).
pub const EXPANSION: usize = 4;

/// ResNet trunk configuration; every field defaults to the paper's
/// (torchvision resnet50) value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResNetConfig {
    /// Input channels (3: sketch, mask, blank). Default 3.
    pub in_channels: usize,
    /// Width of the stem and of layer1's bottleneck (torchvision 64); layer
    /// k has width `width * 2^(k-1)`, output 4x that. Default 64.
    pub width: usize,
    /// Bottleneck blocks per layer (ResNet-50: [3, 4, 6, 3]); four entries,
    /// each at least 1.
    pub blocks: Vec<usize>,
    /// true (torchvision): conv1 7x7 stride 2 + 3x3 max-pool stride 2
    /// (output stride 32). false: conv1 stride 1, no max-pool (output
    /// stride 8), for small images. Default true.
    pub stem_downsample: bool,
    /// BatchNorm running-statistics momentum (PyTorch's default 0.1).
    pub batch_norm_momentum: f64,
    /// torchvision resnet50 checkpoint (`.pth`) or safetensors with the same
    /// keys; relative paths are relative to the working directory. Empty
    /// (default): random weights (with a warning in the provenance).
    pub weights: String,
}

impl Default for ResNetConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl ResNetConfig {
    /// torchvision's resnet50 on a 3-channel input, random weights.
    pub fn paper() -> Self {
        Self {
            in_channels: 3,
            width: 64,
            blocks: vec![3, 4, 6, 3],
            stem_downsample: true,
            batch_norm_momentum: 0.1,
            weights: String::new(),
        }
    }

    /// Bottleneck width of layer `k` (0-based).
    pub fn layer_width(&self, k: usize) -> usize {
        self.width << k
    }

    /// Channels of the output (`width * 8 * 4`, 2048 at paper size).
    pub fn out_channels(&self) -> usize {
        self.layer_width(3) * EXPANSION
    }

    /// Channels of the four stages together (`width * 15 * 4`, 3840 at paper size).
    pub fn all_stage_channels(&self) -> usize {
        (0..4).map(|k| self.layer_width(k) * EXPANSION).sum()
    }

    /// Output stride: 32 with the stem's down-sampling, 8 without.
    pub fn stride(&self) -> usize {
        if self.stem_downsample {
            32
        } else {
            8
        }
    }

    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if self.in_channels == 0 {
            return Err("resnet: in_channels must be at least 1".into());
        }
        if self.width == 0 {
            return Err("resnet: width must be at least 1".into());
        }
        if self.blocks.len() != 4 || self.blocks.contains(&0) {
            return Err(format!("resnet: blocks must be four counts, each at least 1 (got {:?})", self.blocks).into());
        }
        if !(0.0..=1.0).contains(&self.batch_norm_momentum) {
            return Err(
                format!("resnet: batch_norm_momentum must be in [0, 1] (got {})", self.batch_norm_momentum).into()
            );
        }
        Ok(())
    }
}

fn bn(c: usize, momentum: f64, device: &Device) -> BatchNorm {
    BatchNormConfig::new(c).with_momentum(momentum).with_epsilon(1e-5).init(device)
}

/// A convolution without bias (the BatchNorm after it has one).
fn conv(cin: usize, cout: usize, kernel: usize, stride: usize, device: &Device) -> Conv2d {
    let p = kernel / 2;
    Conv2dConfig::new([cin, cout], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(false)
        .init(device)
}

/// The projection shortcut: 1x1 conv with the block's stride + BatchNorm
/// (torchvision's `downsample.0`, `downsample.1`).
#[derive(Module, Debug)]
pub struct Downsample {
    pub conv: Conv2d,
    pub bn: BatchNorm,
}

impl Downsample {
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.bn.forward(self.conv.forward(x))
    }
}

/// torchvision's `Bottleneck` (v1.5: the stride on the 3x3 conv).
#[derive(Module, Debug)]
pub struct Bottleneck {
    pub conv1: Conv2d,
    pub bn1: BatchNorm,
    pub conv2: Conv2d,
    pub bn2: BatchNorm,
    pub conv3: Conv2d,
    pub bn3: BatchNorm,
    pub downsample: Option<Downsample>,
}

impl Bottleneck {
    /// A block from `cin` channels with bottleneck `width` (output `4 * width`);
    /// it has a shortcut projection when `stride != 1` or `cin != 4 * width`.
    pub fn new(cin: usize, width: usize, stride: usize, momentum: f64, device: &Device) -> Self {
        let cout = width * EXPANSION;
        let downsample = (stride != 1 || cin != cout)
            .then(|| Downsample { conv: conv(cin, cout, 1, stride, device), bn: bn(cout, momentum, device) });
        Self {
            conv1: conv(cin, width, 1, 1, device),
            bn1: bn(width, momentum, device),
            conv2: conv(width, width, 3, stride, device),
            bn2: bn(width, momentum, device),
            conv3: conv(width, cout, 1, 1, device),
            bn3: bn(cout, momentum, device),
            downsample,
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.downsample {
            Some(d) => d.forward(x.clone()),
            None => x.clone(),
        };
        let y = relu(self.bn1.forward(self.conv1.forward(x)));
        let y = relu(self.bn2.forward(self.conv2.forward(y)));
        let y = self.bn3.forward(self.conv3.forward(y));
        relu(y + identity)
    }
}

/// The ResNet trunk (torchvision's module names).
#[derive(Module, Debug)]
pub struct ResNet {
    pub conv1: Conv2d,
    pub bn1: BatchNorm,
    pub layer1: Vec<Bottleneck>,
    pub layer2: Vec<Bottleneck>,
    pub layer3: Vec<Bottleneck>,
    pub layer4: Vec<Bottleneck>,
    /// conv1 has stride 2 and is followed by the max-pool.
    #[module(skip)]
    pub stem_downsample: bool,
}

/// torchvision's name of one of our parameter paths (the inverse of the
/// loader's remapping): `downsample.conv`/`.bn` -> `downsample.0`/`.1`,
/// BatchNorm `gamma`/`beta` -> `weight`/`bias`.
pub fn torchvision_name(path: &str) -> String {
    let p = path.replace(".downsample.conv.", ".downsample.0.").replace(".downsample.bn.", ".downsample.1.");
    if let Some(stem) = p.strip_suffix(".gamma") {
        format!("{stem}.weight")
    } else if let Some(stem) = p.strip_suffix(".beta") {
        format!("{stem}.bias")
    } else {
        p
    }
}

impl ResNet {
    /// Fresh weights (Kaiming-uniform convs as Burn's default, BatchNorm 1/0);
    /// seed the device first for reproducible weights. Panics on an invalid
    /// config (see [`ResNetConfig::validate`]).
    pub fn new(cfg: &ResNetConfig, device: &Device) -> Self {
        if let Err(e) = cfg.validate() {
            panic!("{e}");
        }
        let m = cfg.batch_norm_momentum;
        let stem_stride = if cfg.stem_downsample { 2 } else { 1 };
        let mut cin = cfg.width;
        let mut layers = (0..4).map(|k| {
            let width = cfg.layer_width(k);
            let stride = if k == 0 { 1 } else { 2 };
            let blocks: Vec<Bottleneck> = (0..cfg.blocks[k])
                .map(|i| {
                    let b = Bottleneck::new(cin, width, if i == 0 { stride } else { 1 }, m, device);
                    cin = width * EXPANSION;
                    b
                })
                .collect();
            blocks
        });
        let (layer1, layer2, layer3, layer4) = (
            layers.next().expect("layer1"),
            layers.next().expect("layer2"),
            layers.next().expect("layer3"),
            layers.next().expect("layer4"),
        );
        drop(layers);
        Self {
            conv1: conv(cfg.in_channels, cfg.width, 7, stem_stride, device),
            bn1: bn(cfg.width, m, device),
            layer1,
            layer2,
            layer3,
            layer4,
            stem_downsample: cfg.stem_downsample,
        }
    }

    /// The four layers in order.
    pub fn layers(&self) -> [&Vec<Bottleneck>; 4] {
        [&self.layer1, &self.layer2, &self.layer3, &self.layer4]
    }

    /// Every BatchNorm, in torchvision's order.
    pub fn batch_norms(&self) -> Vec<&BatchNorm> {
        let mut v = vec![&self.bn1];
        for layer in self.layers() {
            for b in layer {
                v.extend([&b.bn1, &b.bn2, &b.bn3]);
                v.extend(b.downsample.as_ref().map(|d| &d.bn));
            }
        }
        v
    }

    /// Elements of the BatchNorm running statistics (mean and variance),
    /// which Burn's `num_params` counts but are not trained.
    pub fn num_running_stats(&self) -> usize {
        self.batch_norms().iter().map(|b| 2 * b.running_mean.value().dims()[0]).sum()
    }

    /// Trainable parameters (conv weights, BatchNorm gamma and beta): what
    /// PyTorch's `sum(p.numel() for p in m.parameters())` counts.
    pub fn num_trainable_params(&self) -> usize {
        self.num_params() - self.num_running_stats()
    }

    /// `[B, in_channels, H, W]` -> `[B, out_channels, H / stride, W / stride]`
    /// (PyTorch's floor rounding for sizes that do not divide).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [.., last] = self.forward_stages(x);
        last
    }

    /// The output of each of the four stages (`layer1` .. `layer4`), finest
    /// first: what multi-scale vertex alignment pools (Pixel2Mesh, Mesh R-CNN).
    pub fn forward_stages(&self, x: Tensor<4>) -> [Tensor<4>; 4] {
        let mut x = relu(self.bn1.forward(self.conv1.forward(x)));
        if self.stem_downsample {
            x = max_pool2d(x, MaxPoolOptions::new([3, 3]).with_stride([2, 2]).with_padding([1, 1]));
        }
        let mut out = Vec::with_capacity(4);
        for layer in self.layers() {
            for block in layer {
                x = block.forward(x);
            }
            out.push(x.clone());
        }
        out.try_into().unwrap_or_else(|_| unreachable!("four stages"))
    }

    /// The network of the config, with the weights of `cfg.weights` when it
    /// is not empty (random weights and a warning otherwise).
    pub fn from_config(cfg: &ResNetConfig, device: &Device) -> Result<(Self, WeightsProvenance)> {
        cfg.validate().map_err(|e| anyhow!(e))?;
        if cfg.weights.is_empty() {
            let prov = WeightsProvenance::random(
                "no ResNet-50 weights file (weights): SD-Net's trunk starts from random weights",
            );
            return Ok((Self::new(cfg, device), prov));
        }
        Self::load(cfg, Path::new(&cfg.weights), device)
    }

    /// The network of the config with the weights of a torchvision
    /// checkpoint (`.pth`/`.pt`/`.bin`) or safetensors file. Every tensor
    /// of the network must be in the file with its shape; the file's other
    /// tensors (`fc.*`, `num_batches_tracked`) are counted as unused.
    pub fn load(cfg: &ResNetConfig, path: &Path, device: &Device) -> Result<(Self, WeightsProvenance)> {
        let remap = KeyRemapper::new()
            .add_pattern(r"^(layer\d+\.\d+)\.downsample\.0\.(.+)$", "$1.downsample.conv.$2")
            .and_then(|r| r.add_pattern(r"^(layer\d+\.\d+)\.downsample\.1\.(.+)$", "$1.downsample.bn.$2"))
            .map_err(|e| anyhow!("key pattern: {e}"))?;
        let mut model = Self::new(cfg, device);
        let (result, prov) = load_torchvision(&mut model, path, remap, true, "ResNet")?;
        if !result.errors.is_empty() || !result.missing.is_empty() {
            let mut msg = format!("{}: not a torchvision resnet checkpoint for this config", path.display());
            if !result.missing.is_empty() {
                let names: Vec<String> = result.missing.iter().map(|(p, _)| torchvision_name(p)).collect();
                msg += &format!("\n  missing keys ({}): {}", names.len(), names.join(", "));
            }
            for e in &result.errors {
                msg += &match e {
                    ApplyError::ShapeMismatch { path, expected, found } => format!(
                        "\n  shape mismatch for {}: expected {:?}, found {:?}",
                        torchvision_name(path),
                        expected.as_slice(),
                        found.as_slice()
                    ),
                    other => format!("\n  {other}"),
                };
            }
            bail!("{msg}");
        }
        Ok((model, prov))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn small(stem_downsample: bool) -> ResNetConfig {
        ResNetConfig { width: 4, blocks: vec![1, 1, 1, 1], stem_downsample, ..ResNetConfig::paper() }
    }

    fn ramp(shape: [usize; 4], device: &Device) -> Tensor<4> {
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    #[test]
    fn config_defaults_stride_and_validation() {
        let cfg: ResNetConfig = toml::from_str("").unwrap();
        assert_eq!(cfg, ResNetConfig::paper());
        assert_eq!((cfg.out_channels(), cfg.stride()), (2048, 32));
        assert!(cfg.validate().is_ok());
        assert!(toml::from_str::<ResNetConfig>("widht = 3").is_err(), "unknown keys are errors");
        let s = small(false);
        assert_eq!((s.out_channels(), s.stride()), (128, 8));
        for bad in [
            ResNetConfig { blocks: vec![1, 1, 1], ..ResNetConfig::paper() },
            ResNetConfig { blocks: vec![1, 0, 1, 1], ..ResNetConfig::paper() },
            ResNetConfig { width: 0, ..ResNetConfig::paper() },
            ResNetConfig { in_channels: 0, ..ResNetConfig::paper() },
            ResNetConfig { batch_norm_momentum: 1.5, ..ResNetConfig::paper() },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn bottleneck_shapes_with_and_without_downsample() {
        let device = Device::flex();
        // Same width in and out, stride 1: identity shortcut.
        let b = Bottleneck::new(16, 4, 1, 0.1, &device);
        assert!(b.downsample.is_none());
        let y = b.forward(ramp([2, 16, 9, 10], &device));
        assert_eq!(y.dims(), [2, 16, 9, 10]);
        assert!(y.into_data().try_to_vec::<f32>().unwrap().iter().all(|&v| v >= 0.0), "ReLU after the add");
        // Stride 2 and a change of width: projection shortcut.
        let b = Bottleneck::new(16, 8, 2, 0.1, &device);
        let d = b.downsample.as_ref().expect("projection");
        assert_eq!(d.conv.weight.dims(), [32, 16, 1, 1]);
        assert!(d.conv.bias.is_none());
        assert_eq!(b.conv2.stride, [2, 2], "v1.5: the stride is on the 3x3 conv");
        assert_eq!(b.conv1.stride, [1, 1]);
        assert_eq!(b.forward(ramp([2, 16, 9, 10], &device)).dims(), [2, 32, 5, 5]);
        // Stride 1 but a change of width (layer1's first block).
        assert!(Bottleneck::new(4, 4, 1, 0.1, &device).downsample.is_some());
    }

    #[test]
    fn output_shapes_for_both_stems() {
        let device = Device::flex();
        device.seed(5);
        let net = ResNet::new(&small(true), &device);
        assert_eq!(net.forward(ramp([2, 3, 64, 64], &device)).dims(), [2, 128, 2, 2]);
        // Sizes that do not divide round as PyTorch: 70 -> 35 -> 18 -> 18 -> 9 -> 5 -> 3.
        assert_eq!(net.forward(ramp([1, 3, 70, 70], &device)).dims(), [1, 128, 3, 3]);
        let net = ResNet::new(&small(false), &device);
        assert_eq!(net.forward(ramp([2, 3, 32, 48], &device)).dims(), [2, 128, 4, 6]);
        let cfg = ResNetConfig { in_channels: 5, ..small(true) };
        assert_eq!(ResNet::new(&cfg, &device).forward(ramp([1, 5, 32, 32], &device)).dims(), [1, 128, 1, 1]);
    }

    #[test]
    fn paper_size_shapes_and_parameter_count() {
        let device = Device::flex();
        let cfg = ResNetConfig::paper();
        let net = ResNet::new(&cfg, &device);
        let counts: Vec<usize> = net.layers().iter().map(|l| l.len()).collect();
        assert_eq!(counts, vec![3, 4, 6, 3]);
        // torchvision resnet50 has 25,557,032 parameters, fc's 2048 * 1000 + 1000 included.
        let trainable = net.num_trainable_params();
        let (all, stats) = (net.num_params(), net.num_running_stats());
        println!("ResNet-50 trunk (paper config): {trainable} trainable parameters; Burn's num_params {all} includes {stats} BatchNorm running statistics");
        assert_eq!(trainable, 25_557_032 - 2_048 * 1000 - 1000);
        assert_eq!(trainable, 23_508_032);
        // Running mean and variance of 53 BatchNorms with 26,560 channels.
        assert_eq!(net.batch_norms().len(), 53);
        assert_eq!(stats, 2 * 26_560);
        assert_eq!(all, 23_561_152, "Burn's num_params counts the RunningState buffers too");
        let y = net.forward(ramp([1, 3, 64, 96], &device));
        assert_eq!(y.dims(), [1, 2048, 2, 3]);
    }

    #[test]
    fn torchvision_names() {
        assert_eq!(torchvision_name("layer2.0.downsample.conv.weight"), "layer2.0.downsample.0.weight");
        assert_eq!(torchvision_name("layer2.0.downsample.bn.gamma"), "layer2.0.downsample.1.weight");
        assert_eq!(torchvision_name("layer3.4.bn2.beta"), "layer3.4.bn2.bias");
        assert_eq!(torchvision_name("bn1.running_var"), "bn1.running_var");
    }

    #[test]
    fn random_weights_warn_and_bad_files_are_errors() {
        let device = Device::flex();
        let (_, prov) = ResNet::from_config(&small(true), &device).unwrap();
        assert!(prov.warning.unwrap().contains("random weights"));
        assert_eq!(prov.format, "random");
        let cfg = ResNetConfig { weights: "/nonexistent/resnet50.pth".into(), ..small(true) };
        let e = ResNet::from_config(&cfg, &device).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/resnet50.pth"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.onnx");
        std::fs::write(&p, b"x").unwrap();
        assert!(ResNet::load(&small(true), &p, &device).unwrap_err().to_string().contains(".safetensors"));
    }
}
