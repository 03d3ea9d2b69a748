//! SD-Net (the paper's Sec. 3.2, DESIGN.md section 6): a sketch and its
//! mask to per-vertex offsets of the template sphere. ResNet-50 on
//! (sketch, mask, blank) gives a feature map; vertex-align pooling takes
//! the features under each template vertex and appends its xyz; three
//! graph convolutions (Eq. 5) with LeakyReLU and a linear layer with tanh
//! give the xyz offsets, times `offset_scale`.

use super::graph::{GraphConv, Neighbours};
use super::pool::VertexAlign;
use super::resnet::{ResNet, ResNetConfig};
use burn::module::Module;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::activation::{leaky_relu, tanh};
use burn::tensor::{Device, Tensor};
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};

/// LeakyReLU's negative slope (PyTorch's default).
pub const LEAKY_SLOPE: f64 = 0.01;

/// The last layer's initial weights are PyTorch's `Linear` default,
/// uniform in `±1/sqrt(fan_in)`, times this.
pub const HEAD_INIT_SCALE: f64 = 0.01;

/// SD-Net's sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdNetConfig {
    pub resnet: ResNetConfig,
    /// Width of the graph convolutions (paper 2048).
    #[serde(default = "d_width")]
    pub graph_width: usize,
    /// Number of graph convolutions (paper 3).
    #[serde(default = "d_layers")]
    pub graph_layers: usize,
    /// The tanh offsets are multiplied by this (frame units).
    #[serde(default = "d_scale")]
    pub offset_scale: f64,
    /// Pool the features of all four ResNet stages under each vertex
    /// (Pixel2Mesh, Mesh R-CNN), not only the last map (the paper's choice,
    /// `false`): at 32x32 the last map is 4x4, a few pixels per leg.
    #[serde(default)]
    pub multi_scale: bool,
}

fn d_width() -> usize {
    2048
}
fn d_layers() -> usize {
    3
}
fn d_scale() -> f64 {
    1.0
}

impl SdNetConfig {
    pub fn paper() -> Self {
        Self {
            resnet: ResNetConfig::paper(),
            graph_width: 2048,
            graph_layers: 3,
            offset_scale: 1.0,
            multi_scale: false,
        }
    }

    pub fn validate(&self) -> Result<(), InvalidConfig> {
        self.resnet.validate()?;
        if self.resnet.in_channels != 3 {
            return Err("sdnet: resnet.in_channels must be 3 (sketch, mask, blank)".into());
        }
        if self.graph_width == 0 || self.graph_layers == 0 {
            return Err("sdnet: graph_width and graph_layers must be positive".into());
        }
        if !(self.offset_scale > 0.0 && self.offset_scale.is_finite()) {
            return Err("sdnet: offset_scale must be positive".into());
        }
        Ok(())
    }
}

/// SD-Net.
#[derive(Module, Debug)]
pub struct SdNet {
    pub trunk: ResNet,
    pub graph: Vec<GraphConv>,
    pub head: Linear,
    offset_scale: f64,
    multi_scale: bool,
}

impl SdNet {
    /// A network with a freshly initialised trunk (see [`SdNet::with_trunk`]).
    pub fn new(cfg: &SdNetConfig, device: &Device) -> Self {
        Self::with_trunk(cfg, ResNet::new(&cfg.resnet, device), device)
    }

    /// A network around a given (e.g. pretrained) trunk.
    pub fn with_trunk(cfg: &SdNetConfig, trunk: ResNet, device: &Device) -> Self {
        let pooled = if cfg.multi_scale { cfg.resnet.all_stage_channels() } else { cfg.resnet.out_channels() };
        let mut cin = pooled + 3;
        let graph = (0..cfg.graph_layers)
            .map(|_| {
                let g = GraphConv::new(cin, cfg.graph_width, device);
                cin = cfg.graph_width;
                g
            })
            .collect();
        // A small last layer, so that training starts from (nearly) the
        // template sphere while every layer still gets a gradient.
        let bound = HEAD_INIT_SCALE / (cin as f64).sqrt();
        let head =
            LinearConfig::new(cin, 3).with_initializer(Initializer::Uniform { min: -bound, max: bound }).init(device);
        Self { trunk, graph, head, offset_scale: cfg.offset_scale, multi_scale: cfg.multi_scale }
    }

    /// The trunk's feature map of (sketch, mask, blank) `[B, 3, r, r]`.
    pub fn features(&self, input: Tensor<4>) -> Tensor<4> {
        self.trunk.forward(input)
    }

    /// Offsets `[B, V, 3]` of the template (pooled at `align`, neighbours
    /// `nb`) for input `[B, 3, r, r]`.
    pub fn forward(&self, input: Tensor<4>, align: &VertexAlign, nb: &Neighbours) -> Tensor<3> {
        let mut x = if self.multi_scale {
            align.pool_all(self.trunk.forward_stages(input).into())
        } else {
            align.pool(self.features(input))
        };
        for g in &self.graph {
            x = leaky_relu(g.forward(x, nb), LEAKY_SLOPE);
        }
        tanh(self.head.forward(x)).mul_scalar(self.offset_scale)
    }
}
