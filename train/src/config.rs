//! The SR-Net training configuration (`configs/sr-*.toml`): every width,
//! the resolution, the loss weights of Eq. 1-4, the optimiser, the schedule
//! and the data pipeline's bounds (DESIGN.md section 6). Unknown keys are
//! errors so that a typo does not silently train with a default.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SrConfig {
    pub model: ModelConfig,
    #[serde(default)]
    pub loss: LossConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub data: DataConfig,
}

/// SR-Net's U-Net (DESIGN.md section 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Side of the square images the network sees; the 128x128 shards are
    /// reduced by an integer factor (area average for the normal map, any-pixel
    /// for sketch lines, majority for silhouettes). Must divide by 2^levels.
    #[serde(default = "d_resolution")]
    pub resolution: usize,
    /// Output widths of the first double conv and of the four down levels
    /// (five values; the last is the bottleneck). Paper: 64 128 256 512 512.
    pub encoder_widths: Vec<usize>,
    /// Output widths of the four up levels, deepest first. Paper: 256 128 64 64.
    pub decoder_widths: Vec<usize>,
    /// BatchNorm running-statistics momentum (PyTorch's default 0.1).
    #[serde(default = "d_bn_momentum")]
    pub batch_norm_momentum: f64,
}

/// Loss weights (Eq. 1-4) and the VGG16 weights of the perceptual term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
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

/// Optimiser and schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    #[serde(default = "d_batch")]
    pub batch_size: usize,
    /// Number of epochs (ignored when `steps` is set).
    #[serde(default = "d_epochs")]
    pub epochs: usize,
    /// Total optimiser steps; 0 = run `epochs` epochs.
    #[serde(default)]
    pub steps: usize,
    #[serde(default = "d_lr")]
    pub learning_rate: f64,
    /// How the learning rate moves over the run (`constant`: the paper's).
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// Steps of linear warm-up from 0 to `learning_rate` (cosine only).
    #[serde(default)]
    pub lr_warmup_steps: usize,
    /// The cosine schedule ends at `learning_rate` times this.
    #[serde(default = "d_lr_floor")]
    pub lr_final_factor: f64,
    #[serde(default = "d_beta1")]
    pub adam_beta1: f32,
    #[serde(default = "d_beta2")]
    pub adam_beta2: f32,
    /// PyTorch's default 1e-8 (Burn's own default is 1e-5).
    #[serde(default = "d_eps")]
    pub adam_epsilon: f32,
    /// Seeds the weights and the data order.
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// A checkpoint every this many steps (0 = only at the end).
    #[serde(default = "d_ckpt")]
    pub checkpoint_every: usize,
    /// Checkpoints kept (the newest).
    #[serde(default = "d_keep")]
    pub keep_checkpoints: usize,
    /// Validate every this many epochs (0 = never); also after the last step.
    #[serde(default = "one_usize")]
    pub validate_every: usize,
    /// At most this many validation samples (0 = the whole split), taken
    /// evenly spread in manifest order so that every run validates the same ones.
    #[serde(default)]
    pub val_max_samples: usize,
}

/// The learning-rate schedule of [`TrainConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// `learning_rate` at every step.
    #[default]
    Constant,
    /// Linear warm-up over `lr_warmup_steps`, then a half cosine from
    /// `learning_rate` down to `learning_rate * lr_final_factor` at the last
    /// step (Loshchilov and Hutter 2017, without restarts).
    Cosine,
}

impl TrainConfig {
    /// The learning rate of step `step` (0-based) of a run of `total` steps.
    pub fn lr_at(&self, step: usize, total: usize) -> f64 {
        let lr = self.learning_rate;
        match self.lr_schedule {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                if step < self.lr_warmup_steps {
                    return lr * (step + 1) as f64 / self.lr_warmup_steps as f64;
                }
                let span = total.saturating_sub(self.lr_warmup_steps).max(1) as f64;
                let t = ((step - self.lr_warmup_steps) as f64 / span).min(1.0);
                let floor = lr * self.lr_final_factor;
                floor + (lr - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }

    /// Checks the schedule's values.
    pub fn validate_schedule(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.lr_final_factor) {
            return Err("train: lr_final_factor must be in [0, 1]".into());
        }
        Ok(())
    }
}

fn d_lr_floor() -> f64 {
    0.05
}

/// What to do with a sample that has no `sketch.png`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissingSketch {
    /// Keep the sample; its sketch and perceptual terms are left out of the
    /// loss (they are averaged over the samples that have a sketch).
    Mask,
    /// Stop with an error naming the shard and the sample.
    Error,
}

/// The streaming data pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// Shuffle shard order per epoch and samples through the buffer; false
    /// = the deterministic manifest order (tests).
    #[serde(default = "yes")]
    pub shuffle: bool,
    /// Raw (still encoded) samples held for shuffling.
    #[serde(default = "d_buffer")]
    pub shuffle_buffer: usize,
    /// Shards read from at the same time, their samples interleaved.
    #[serde(default = "d_open")]
    pub open_shards: usize,
    /// PNG decoding threads.
    #[serde(default = "d_workers")]
    pub workers: usize,
    /// Decoded samples queued ahead of the trainer.
    #[serde(default = "d_prefetch")]
    pub prefetch: usize,
    #[serde(default = "d_missing")]
    pub missing_sketch: MissingSketch,
    /// Check each shard's SHA-256 against the manifest when it is opened.
    #[serde(default = "yes")]
    pub verify: bool,
}

fn d_resolution() -> usize {
    128
}
fn d_bn_momentum() -> f64 {
    0.1
}
fn one() -> f64 {
    1.0
}
fn three() -> f64 {
    3.0
}
fn one_u64() -> u64 {
    1
}
fn one_usize() -> usize {
    1
}
fn d_batch() -> usize {
    16
}
fn d_epochs() -> usize {
    400
}
fn d_lr() -> f64 {
    1e-4
}
fn d_beta1() -> f32 {
    0.9
}
fn d_beta2() -> f32 {
    0.999
}
fn d_eps() -> f32 {
    1e-8
}
fn d_ckpt() -> usize {
    1000
}
fn d_keep() -> usize {
    2
}
fn yes() -> bool {
    true
}
fn d_buffer() -> usize {
    512
}
fn d_open() -> usize {
    4
}
fn d_workers() -> usize {
    2
}
fn d_prefetch() -> usize {
    64
}
fn d_missing() -> MissingSketch {
    MissingSketch::Error
}

impl Default for LossConfig {
    fn default() -> Self {
        Self { sketch_weight: 1.0, silhouette_weight: 1.0, perceptual_weight: 3.0, vgg_weights: String::new() }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            batch_size: d_batch(),
            epochs: d_epochs(),
            steps: 0,
            learning_rate: d_lr(),
            lr_schedule: LrSchedule::Constant,
            lr_warmup_steps: 0,
            lr_final_factor: d_lr_floor(),
            adam_beta1: d_beta1(),
            adam_beta2: d_beta2(),
            adam_epsilon: d_eps(),
            seed: 1,
            checkpoint_every: d_ckpt(),
            keep_checkpoints: d_keep(),
            validate_every: 1,
            val_max_samples: 0,
        }
    }
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            shuffle: true,
            shuffle_buffer: d_buffer(),
            open_shards: d_open(),
            workers: d_workers(),
            prefetch: d_prefetch(),
            missing_sketch: d_missing(),
            verify: true,
        }
    }
}

impl ModelConfig {
    /// The paper's widths at 128x128.
    pub fn paper() -> Self {
        Self {
            resolution: 128,
            encoder_widths: vec![64, 128, 256, 512, 512],
            decoder_widths: vec![256, 128, 64, 64],
            batch_norm_momentum: 0.1,
        }
    }

    /// The U-Net's widths.
    pub fn unet(&self) -> crate::nets::unet::UNetConfig {
        crate::nets::unet::UNetConfig {
            encoder_widths: self.encoder_widths.clone(),
            decoder_widths: self.decoder_widths.clone(),
            batch_norm_momentum: self.batch_norm_momentum,
        }
    }

    /// Number of down (and up) levels.
    pub fn levels(&self) -> usize {
        self.decoder_widths.len()
    }
}

impl SrConfig {
    /// Reads and checks a TOML file.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let cfg: SrConfig = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        cfg.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    /// The values a run cannot work with, as one message.
    pub fn validate(&self) -> Result<(), String> {
        let m = &self.model;
        if m.encoder_widths.len() != m.decoder_widths.len() + 1 || m.decoder_widths.is_empty() {
            return Err(format!(
                "model: encoder_widths needs one value more than decoder_widths (got {} and {})",
                m.encoder_widths.len(),
                m.decoder_widths.len()
            ));
        }
        if m.encoder_widths.iter().chain(&m.decoder_widths).any(|&w| w == 0) {
            return Err("model: widths must be positive".into());
        }
        let div = 1usize << m.levels();
        if m.resolution == 0 || m.resolution % div != 0 {
            return Err(format!("model: resolution {} must be a positive multiple of 2^levels = {div}", m.resolution));
        }
        if !(0.0..=1.0).contains(&m.batch_norm_momentum) {
            return Err("model: batch_norm_momentum must be in [0, 1]".into());
        }
        let t = &self.train;
        if t.batch_size == 0 {
            return Err("train: batch_size must be positive".into());
        }
        if t.epochs == 0 && t.steps == 0 {
            return Err("train: set epochs or steps".into());
        }
        if !(t.learning_rate > 0.0 && t.learning_rate.is_finite()) {
            return Err("train: learning_rate must be positive".into());
        }
        t.validate_schedule()?;
        let l = &self.loss;
        if [l.sketch_weight, l.silhouette_weight, l.perceptual_weight].iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err("loss: weights must be finite and non-negative".into());
        }
        let d = &self.data;
        if d.shuffle_buffer == 0 || d.open_shards == 0 || d.workers == 0 || d.prefetch == 0 {
            return Err("data: shuffle_buffer, open_shards, workers and prefetch must be positive".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_and_validate() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        for name in ["sr-paper.toml", "sr-small.toml"] {
            let c = SrConfig::read(&root.join(name)).unwrap();
            assert_eq!(c.model.levels(), 4, "{name}");
        }
        let paper = SrConfig::read(&root.join("sr-paper.toml")).unwrap();
        assert_eq!(paper.model, ModelConfig::paper());
        assert_eq!((paper.train.batch_size, paper.train.epochs, paper.train.learning_rate), (16, 400, 1e-4));
        assert_eq!(paper.loss.perceptual_weight, 3.0);
    }

    #[test]
    fn rejects_bad_values_and_unknown_keys() {
        let ok = "[model]\nencoder_widths = [4, 8, 8]\ndecoder_widths = [4, 4]\nresolution = 32\n";
        let c: SrConfig = toml::from_str(ok).unwrap();
        c.validate().unwrap();
        let mut bad = c.clone();
        bad.model.resolution = 30;
        assert!(bad.validate().unwrap_err().contains("multiple of 2^levels = 4"));
        let mut bad = c.clone();
        bad.model.decoder_widths.push(4);
        assert!(bad.validate().is_err());
        assert!(toml::from_str::<SrConfig>(&format!("{ok}typo = 1\n")).is_err());
        assert!(toml::from_str::<SrConfig>(&format!("{ok}[train]\nbatchsize = 3\n")).is_err());
    }
}
