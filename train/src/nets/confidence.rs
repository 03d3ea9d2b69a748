//! The confidence net (the paper's Sec. 3.3 and Table 1): an
//! encoder-decoder from the input sketch to six confidence maps, one per
//! silhouette view, in (0, 1). It learns only through the confidence-
//! weighted silhouette loss (Eq. 7), which lets it lower the weight of the
//! pixels a single sketch cannot determine (the views it does not show).
//!
//! Layers, as we read Table 1 (its exact widths are config values):
//! * encoder: per level, conv 4x4 stride 2 padding 1 + GroupNorm + LeakyReLU(0.2);
//! * decoder: per level, transposed conv 4x4 stride 2 padding 1 + GroupNorm + ReLU;
//! * head: conv 3x3 padding 1 to 6 channels + sigmoid.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, PaddingConfig2d};
use burn::tensor::activation::{leaky_relu, relu, sigmoid};
use burn::tensor::{Device, Tensor};
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Widths of the confidence net.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceConfig {
    /// Output widths of the down levels (each halves the image).
    pub encoder_widths: Vec<usize>,
    /// Output widths of the up levels (each doubles it); as many as the encoder's.
    pub decoder_widths: Vec<usize>,
    /// GroupNorm groups (must divide every width).
    #[serde(default = "d_groups")]
    pub groups: usize,
}

fn d_groups() -> usize {
    8
}

impl ConfidenceConfig {
    /// Paper size.
    pub fn paper() -> Self {
        Self { encoder_widths: vec![64, 128, 256, 512], decoder_widths: vec![256, 128, 64, 32], groups: 8 }
    }

    pub fn validate(&self, resolution: usize) -> Result<(), InvalidConfig> {
        let (e, d) = (&self.encoder_widths, &self.decoder_widths);
        if e.is_empty() || e.len() != d.len() {
            return Err(
                "confidence: encoder_widths and decoder_widths need the same, positive, number of levels".into()
            );
        }
        if self.groups == 0 || e.iter().chain(d).any(|&w| w == 0 || w % self.groups != 0) {
            return Err(
                format!("confidence: every width must be a positive multiple of groups = {}", self.groups).into()
            );
        }
        if !resolution.is_multiple_of(1 << e.len()) {
            return Err(format!("confidence: resolution {resolution} must divide by 2^{} levels", e.len()).into());
        }
        Ok(())
    }
}

/// One level: a (transposed) conv and its GroupNorm.
#[derive(Module, Debug)]
pub struct DownBlock {
    pub conv: Conv2d,
    pub norm: GroupNorm,
}

#[derive(Module, Debug)]
pub struct UpBlock {
    pub conv: ConvTranspose2d,
    pub norm: GroupNorm,
}

/// The confidence net.
#[derive(Module, Debug)]
pub struct ConfidenceNet {
    pub down: Vec<DownBlock>,
    pub up: Vec<UpBlock>,
    pub head: Conv2d,
}

/// Number of confidence maps (the six silhouette views).
pub const VIEWS: usize = 6;

impl ConfidenceNet {
    pub fn new(cfg: &ConfidenceConfig, device: &Device) -> Self {
        let gn = |c: usize| GroupNormConfig::new(cfg.groups, c).init(device);
        let mut cin = 1;
        let down = cfg
            .encoder_widths
            .iter()
            .map(|&c| {
                let conv = Conv2dConfig::new([cin, c], [4, 4])
                    .with_stride([2, 2])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init(device);
                cin = c;
                DownBlock { conv, norm: gn(c) }
            })
            .collect();
        let up = cfg
            .decoder_widths
            .iter()
            .map(|&c| {
                let conv =
                    ConvTranspose2dConfig::new([cin, c], [4, 4]).with_stride([2, 2]).with_padding([1, 1]).init(device);
                cin = c;
                UpBlock { conv, norm: gn(c) }
            })
            .collect();
        let head =
            Conv2dConfig::new([cin, VIEWS], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(device);
        Self { down, up, head }
    }

    /// Confidence maps `[B, 6, H, W]` in (0, 1) of a sketch `[B, 1, H, W]`.
    pub fn forward(&self, sketch: Tensor<4>) -> Tensor<4> {
        let mut x = sketch;
        for b in &self.down {
            x = leaky_relu(b.norm.forward(b.conv.forward(x)), 0.2);
        }
        for b in &self.up {
            x = relu(b.norm.forward(b.conv.forward(x)));
        }
        sigmoid(self.head.forward(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_range() {
        let device = Device::flex();
        let cfg = ConfidenceConfig { encoder_widths: vec![8, 16], decoder_widths: vec![16, 8], groups: 4 };
        cfg.validate(32).unwrap();
        assert!(cfg.validate(30).is_err());
        let net = ConfidenceNet::new(&cfg, &device);
        let y = net.forward(Tensor::ones([2, 1, 32, 32], &device));
        assert_eq!(y.dims(), [2, 6, 32, 32]);
        let v = y.into_data().try_to_vec::<f32>().unwrap();
        assert!(v.iter().all(|&x| x > 0.0 && x < 1.0));
        let paper = ConfidenceNet::new(&ConfidenceConfig::paper(), &device);
        assert_eq!(paper.forward(Tensor::zeros([1, 1, 128, 128], &device)).dims(), [1, 6, 128, 128]);
        println!("confidence net at paper size: {} parameters", paper.num_params());
    }
}
