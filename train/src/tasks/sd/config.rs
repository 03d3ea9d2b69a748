//! The mesh generator's configuration (`configs/sd-*.toml`): the networks
//! and the template (`[model]`), the loss of the chosen ablation variant
//! (`[loss]`, [`crate::losses::sd::SdLossConfig`]), the silhouette renderer
//! (`[render]`) and the run's `[train]` and `[data]` tables.

use crate::engine::config::{DataConfig, TrainConfig};
use crate::losses::sd::SdLossConfig;
use crate::nets::confidence::ConfidenceConfig;
use crate::nets::sdnet::SdNetConfig;
use crate::nets::unet::UNetConfig;
use anyhow::{anyhow, Result};
use rdsr_formats::frame::frame_cameras;
use rdsr_formats::toml_file::InvalidConfig;
use rdsr_npr::render::silhouette::{SilhouetteConfig, SilhouetteKind};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole configuration file (`configs/sd-*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdConfig {
    pub model: SdModelConfig,
    #[serde(default)]
    pub loss: SdLossConfig,
    #[serde(default)]
    pub render: RenderConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub data: DataConfig,
}

/// The networks and the template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdModelConfig {
    /// Side of the images streamed and rendered (the shards' 128 reduced by
    /// an integer factor); the frozen SR-Net must have been trained at it.
    #[serde(default = "d_resolution")]
    pub resolution: usize,
    /// Icosphere subdivision level of the template (4: 2562 vertices, 5120 faces).
    #[serde(default = "d_level")]
    pub template_level: u32,
    /// The template's radius in frame units. The dataset's objects fit the
    /// unit sphere; 0.5 starts the sphere inside most silhouettes (the
    /// `fit` experiments converge from it).
    #[serde(default = "d_radius")]
    pub template_radius: f64,
    pub sdnet: SdNetConfig,
    /// DM-Net: the U-Net from (sketch, mask) to one displacement channel.
    pub dm: UNetConfig,
    /// The tanh displacement is multiplied by this (frame units).
    #[serde(default = "d_disp")]
    pub displacement_scale: f64,
    pub confidence: ConfidenceConfig,
}

/// The silhouette renderer's settings (see `rdsr_npr::render::silhouette::SilhouetteConfig`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Sharpness in NDC units squared: 1e-4 is 0.41 px^2 at 128x128; scale
    /// it by (128 / resolution)^2 to keep the same blur in pixels.
    #[serde(default = "d_sigma")]
    pub sigma: f64,
    #[serde(default = "d_eps")]
    pub eps: f64,
    #[serde(default = "d_near")]
    pub near: f64,
    /// `antialias` (the hard outline, antialiased: no size bias; the
    /// default) or `soft_union` (SoftRas' union of the paper, which makes
    /// the learnt meshes too small); `sigma` and `eps` are the union's.
    #[serde(default)]
    pub silhouette: SilhouetteKind,
}

fn d_resolution() -> usize {
    128
}
fn d_level() -> u32 {
    4
}
fn d_radius() -> f64 {
    0.5
}
fn d_disp() -> f64 {
    0.05
}
fn d_sigma() -> f64 {
    1e-4
}
fn d_eps() -> f64 {
    1e-4
}
fn d_near() -> f64 {
    0.1
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self { sigma: d_sigma(), eps: d_eps(), near: d_near(), silhouette: SilhouetteKind::default() }
    }
}

impl RenderConfig {
    pub fn soft(&self) -> SilhouetteConfig {
        SilhouetteConfig {
            sigma: self.sigma,
            eps: self.eps,
            near: self.near,
            silhouette: self.silhouette,
            ..SilhouetteConfig::default()
        }
    }
}

/// The frame's cameras (DESIGN.md section 6), owned by `rdsr_formats::frame`.
pub use rdsr_formats::frame::{CAMERA_DISTANCE, FOV_Y_DEG};

impl SdConfig {
    /// Reads and checks a TOML file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let cfg: SdConfig = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        cfg.validate().map_err(|e| anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    /// The values a run cannot work with, as one message.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let m = &self.model;
        if m.resolution == 0 || 128 % m.resolution != 0 {
            return Err(format!("model: resolution {} must divide the shards' 128", m.resolution).into());
        }
        if m.template_level > 6 || !(m.template_radius > 0.0 && m.template_radius < CAMERA_DISTANCE - self.render.near)
        {
            return Err("model: template_level must be at most 6 and template_radius inside the cameras".into());
        }
        m.sdnet.validate()?;
        m.dm.validate().map_err(|e| format!("model.dm: {e}"))?;
        if !m.resolution.is_multiple_of(1 << m.dm.decoder_widths.len()) {
            return Err(format!("model.dm: resolution {} must divide by 2^levels", m.resolution).into());
        }
        m.confidence.validate(m.resolution)?;
        if !(m.displacement_scale >= 0.0 && m.displacement_scale.is_finite()) {
            return Err("model: displacement_scale must be finite and non-negative".into());
        }
        self.loss.validate()?;
        self.render.soft().validate().map_err(|e| format!("render: {e}"))?;
        let t = &self.train;
        if t.batch_size == 0 || (t.epochs == 0 && t.steps == 0) || !(t.learning_rate > 0.0) {
            return Err("train: batch_size, epochs or steps, and learning_rate must be positive".into());
        }
        t.validate_schedule()?;
        Ok(())
    }

    /// The six cameras of the frame at the model's resolution (front first).
    pub fn cameras(&self) -> [rdsr_formats::Camera; 6] {
        let r = self.model.resolution as u32;
        frame_cameras(r)
    }
}

impl crate::engine::RunConfig for SdConfig {
    fn train(&self) -> &TrainConfig {
        &self.train
    }
    fn data(&self) -> &DataConfig {
        &self.data
    }
    fn resolution(&self) -> usize {
        self.model.resolution
    }
}
