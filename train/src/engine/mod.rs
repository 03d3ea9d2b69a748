//! One training loop for every network (in the spirit of Burn's examples:
//! config, model, training). A [`Task`] says what a network learns from a
//! batch (its named loss terms) and how it is validated (its named
//! metrics); [`run::train`] streams the shards, steps Adam, validates,
//! writes the run folder ([`report`]) and checkpoints ([`checkpoint`]) and
//! resumes a stopped run bit for bit, whatever the task. A new network is a
//! new task in `tasks/`; a new loss term is one more name in its list.

pub mod checkpoint;
pub mod config;
pub mod ids;
pub mod parallel;
pub mod record;
pub mod report;
pub mod run;

use crate::data::{HostBatch, Split};
use anyhow::Result;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use config::{DataConfig, TrainConfig};
use std::collections::BTreeMap;

/// Named validation metrics of a split (absent = not defined for it, e.g.
/// no sample had a sketch).
pub type Metrics = BTreeMap<String, f64>;

/// The loss terms of one batch, in the order of [`Task::terms`]: the mean
/// value and how many samples it averages over (0 = not computed).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Terms(pub Vec<(f64, usize)>);

impl Terms {
    /// The first term, the total loss that backward runs on.
    pub fn total(&self) -> f64 {
        self.0.first().map(|t| t.0).unwrap_or(f64::NAN)
    }
}

/// What [`Task::init`] builds: the model to train and everything else the
/// loss needs (frozen networks, the renderer), with what `run.json` records.
pub struct Init<M, F> {
    pub model: M,
    /// The task's frozen helpers, passed back to [`Task::step`] and [`Task::validate`].
    pub frozen: F,
    /// Task-specific records for `run.json` (pretrained weights, frozen
    /// networks, measured statistics).
    pub provenance: serde_json::Value,
    /// What the run should warn about (random weights, ...).
    pub warnings: Vec<String>,
}

/// What the loop reads from every task's configuration file.
pub trait RunConfig: serde::Serialize {
    /// The optimiser and schedule (`[train]`).
    fn train(&self) -> &TrainConfig;
    /// The streaming pipeline (`[data]`).
    fn data(&self) -> &DataConfig;
    /// The side of the images the task streams (`model.resolution`).
    fn resolution(&self) -> usize;
}

/// A network to train: its model, its frozen helpers, its loss and its
/// validation. `Model` holds every trainable parameter (one optimiser).
pub trait Task: Sync {
    type Model: Module + Clone + Sync;
    /// The frozen networks and fixed tensors the loss needs, built with the
    /// model (shared by the replicas of `--devices`).
    type Frozen: Sync;
    /// The whole configuration file, recorded (`run.json`, `config.toml`) and hashed.
    type Config: RunConfig;

    /// Short name for messages and the summary line (`sr`, `sd`).
    fn name(&self) -> &'static str;
    /// The plot title.
    fn title(&self) -> String;
    fn config(&self) -> &Self::Config;
    fn train_config(&self) -> &TrainConfig {
        self.config().train()
    }
    fn data_config(&self) -> &DataConfig {
        self.config().data()
    }
    /// The side of the images the task streams.
    fn resolution(&self) -> usize {
        self.config().resolution()
    }
    /// The canonical JSON of the whole config (recorded and hashed).
    fn config_json(&self) -> serde_json::Value {
        serde_json::to_value(self.config()).expect("serialisable config")
    }
    /// The config as the TOML a resumed run is given back.
    fn config_toml(&self) -> Result<String> {
        toml::to_string_pretty(self.config()).map_err(|e| anyhow::anyhow!("config: {e}"))
    }
    /// Names of the loss terms, the total first (`loss`).
    fn terms(&self) -> Vec<&'static str>;
    /// Names of the validation metrics, in the column order of `metrics.csv`;
    /// `loss` first.
    fn metrics(&self) -> Vec<&'static str>;
    /// The metrics the per-epoch line and the summary line show.
    fn headline(&self) -> Vec<&'static str>;
    /// Checks the splits before training (adds warnings, or refuses).
    fn check_splits(&self, train: &Split, val: &Split, warnings: &mut Vec<String>) -> Result<()>;
    /// The model on `device` (autodiff) and every frozen helper the task
    /// needs; the same calls give the same weights (seed the device first).
    fn init(&self, device: &Device) -> Result<Init<Self::Model, Self::Frozen>>;
    /// The total loss of a batch (backward runs on it) and its terms.
    fn step(&self, model: &Self::Model, frozen: &Self::Frozen, batch: &HostBatch) -> Result<(Tensor<1>, Terms)>;
    /// Validation of (the validation copy of) `model` on `split`.
    fn validate(
        &self,
        model: &Self::Model,
        frozen: &Self::Frozen,
        split: &Split,
        skip_corrupt: bool,
    ) -> Result<Metrics>;
}

/// The device a task draws its random weights on: flex, with autodiff where
/// `device` has it. Each backend's RNG draws other numbers from the same
/// seed; weights drawn on flex and moved ([`on_device`]) make a run start
/// from the same weights on flex, wgpu and cuda (seed this device).
pub fn draw_device(device: &Device) -> Device {
    let host = Device::flex();
    if device.is_autodiff() {
        host.autodiff()
    } else {
        host
    }
}

/// `m` (built on [`draw_device`]) on `device`, every parameter drawn
/// first ([`materialize`]); on flex, `m` itself.
pub fn on_device<M: Module>(m: M, device: &Device) -> M {
    let m = materialize(m);
    if crate::backend::is_flex(device) {
        m
    } else {
        m.fork(device)
    }
}

/// Initialises every lazy parameter of a module (in visiting order), so
/// that weights drawn after it do not depend on when it is first used.
pub fn materialize<M: Module>(m: M) -> M {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<burn::tensor::Tensor<D>>) {
            let _ = param.val();
        }
    }
    m.visit(&mut Touch);
    m
}
