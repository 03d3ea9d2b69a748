//! What every training run is configured with, whatever the task: the
//! optimiser and its schedule ([`TrainConfig`], the `[train]` table) and the
//! streaming data pipeline ([`DataConfig`], `[data]`). Each task's config
//! (`tasks/*/config.rs`) holds them beside its model and loss tables.

use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Optimiser and schedule. A key left out takes its value from
/// [`TrainConfig::default`], where every default is written once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub batch_size: usize,
    /// Number of epochs (ignored when `steps` is set).
    pub epochs: usize,
    /// Total optimiser steps; 0 = run `epochs` epochs.
    pub steps: usize,
    pub learning_rate: f64,
    /// How the learning rate moves over the run (`constant`: the paper's).
    pub lr_schedule: LrSchedule,
    /// Steps of linear warm-up from 0 to `learning_rate` (cosine only).
    pub lr_warmup_steps: usize,
    /// The cosine schedule ends at `learning_rate` times this.
    pub lr_final_factor: f64,
    pub adam_beta1: f32,
    pub adam_beta2: f32,
    /// PyTorch's default 1e-8 (Burn's own default is 1e-5).
    pub adam_epsilon: f32,
    /// Seeds the weights and the data order.
    pub seed: u64,
    /// A checkpoint every this many steps (0 = only at the end).
    pub checkpoint_every: usize,
    /// Checkpoints kept (the newest).
    pub keep_checkpoints: usize,
    /// Validate every this many epochs (0 = never); also after the last step.
    pub validate_every: usize,
    /// At most this many validation samples (0 = the whole split), taken
    /// evenly spread in manifest order so that every run validates the same ones.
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
    pub fn validate_schedule(&self) -> Result<(), InvalidConfig> {
        if !(0.0..=1.0).contains(&self.lr_final_factor) {
            return Err("train: lr_final_factor must be in [0, 1]".into());
        }
        Ok(())
    }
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

/// The streaming data pipeline (defaults: [`DataConfig::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// Shuffle shard order per epoch and samples through the buffer; false
    /// = the deterministic manifest order (tests).
    pub shuffle: bool,
    /// Raw (still encoded) samples held for shuffling.
    pub shuffle_buffer: usize,
    /// Shards read from at the same time, their samples interleaved.
    pub open_shards: usize,
    /// PNG decoding threads.
    pub workers: usize,
    /// Decoded samples queued ahead of the trainer.
    pub prefetch: usize,
    pub missing_sketch: MissingSketch,
    /// Check each shard's SHA-256 against the manifest when it is opened.
    pub verify: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            batch_size: 16,
            epochs: 400,
            steps: 0,
            learning_rate: 1e-4,
            lr_schedule: LrSchedule::Constant,
            lr_warmup_steps: 0,
            lr_final_factor: 0.05,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_epsilon: 1e-8,
            seed: 1,
            checkpoint_every: 1000,
            keep_checkpoints: 2,
            validate_every: 1,
            val_max_samples: 0,
        }
    }
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            shuffle: true,
            shuffle_buffer: 512,
            open_shards: 4,
            workers: 2,
            prefetch: 64,
            missing_sketch: MissingSketch::Error,
            verify: true,
        }
    }
}
