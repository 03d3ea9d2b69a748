//! What every training run is configured with, whatever the task: the
//! optimiser and its schedule ([`TrainConfig`], the `[train]` table) and the
//! streaming data pipeline ([`DataConfig`], `[data]`). Each task's config
//! (`tasks/*/config.rs`) holds them beside its model and loss tables.

use serde::{Deserialize, Serialize};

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
