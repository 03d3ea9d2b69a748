//! A run's record and the checks on it: where a run reads and writes
//! ([`RunOptions`]), what produced it (`run.json`, [`RunInfo`]), how a
//! session ended ([`RunSummary`]), and whether a run folder may be resumed
//! or fine-tuned from.

use super::checkpoint;
use super::parallel::Parallel;
use super::Metrics;
use crate::backend::Backend;
use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where a run reads and writes, and how it is driven (the task carries the config).
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub shards: PathBuf,
    pub out: PathBuf,
    pub resume: bool,
    pub skip_corrupt: bool,
    pub backend: Backend,
    /// Stop this session after this many steps, with a checkpoint there
    /// (what a killed run leaves; used by the resume tests).
    pub stop_after: Option<usize>,
    /// Draw the progress bar (on a terminal) and print a line per epoch.
    pub progress: bool,
    /// Train and validate on the shards of these categories only (all when empty).
    pub categories: Vec<String>,
    /// Data-parallel replicas and nodes (`--devices`, `--nodes`).
    pub parallel: Parallel,
    /// Start a new run from the weights of this run's newest checkpoint
    /// (`--init`: fine-tuning), with a fresh optimiser and schedule.
    pub init: Option<PathBuf>,
}

impl RunOptions {
    /// A run of the shards in `shards` into `out`: a new run (no resume), on
    /// the CPU backend, to the end, quiet, every category.
    pub fn new(shards: &Path, out: &Path) -> Self {
        Self {
            shards: shards.into(),
            out: out.into(),
            resume: false,
            skip_corrupt: false,
            backend: Backend::Flex,
            stop_after: None,
            progress: false,
            categories: Vec::new(),
            parallel: Parallel::default(),
            init: None,
        }
    }
}

/// `RUN/run.json`: what produced the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub generator: rdsr_formats::meta::Generator,
    /// `sr`, `sd`, ...
    pub task: String,
    pub config: serde_json::Value,
    pub config_sha256: String,
    pub git_revision: String,
    pub git_dirty: Option<bool>,
    pub shards: String,
    pub manifest_sha256: String,
    pub train_samples: usize,
    pub val_samples: usize,
    pub train_has_sketches: bool,
    pub val_has_sketches: bool,
    /// The categories trained on (empty: all).
    pub categories: Vec<String>,
    /// The task's own records (pretrained weights, frozen networks, ...).
    pub provenance: serde_json::Value,
    pub backend: String,
    /// The replicas and nodes of the newest session (any count trains the same run).
    #[serde(default)]
    pub parallel: Parallel,
    /// The run whose weights this one started from (`--init`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<InitRecord>,
    pub warnings: Vec<String>,
}

impl RunInfo {
    /// The `run.json` of the run folder `run`.
    pub fn read(run: &Path) -> Result<Self> {
        let path = run.join("run.json");
        let bytes = std::fs::read(&path).with_context(|| format!("{}", path.display()))?;
        serde_json::from_slice(&bytes).with_context(|| format!("{}: not a run.json of this version", path.display()))
    }
}

/// Where a fine-tuned run's first weights came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitRecord {
    /// The run folder, as given.
    pub run: String,
    /// The step of its checkpoint.
    pub step: usize,
    /// The sha256 of its `run.json` config.
    pub config_sha256: String,
}

/// How a session ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub task: String,
    pub run: String,
    pub steps: usize,
    pub epochs: usize,
    /// False when `stop_after` stopped the session early.
    pub finished: bool,
    pub seconds: f64,
    pub samples_per_s: f64,
    pub first_train_loss: Option<f64>,
    pub last_train_loss: Option<f64>,
    pub first_val_loss: Option<f64>,
    pub last_val: Option<Metrics>,
    /// The metrics the summary line shows.
    pub headline: Vec<String>,
    pub warnings: Vec<String>,
}

/// `name value` pairs of the headline metrics that a row has.
pub(super) fn headline_text(m: &Metrics, names: &[String]) -> String {
    names.iter().filter_map(|n| m.get(n).map(|v| format!(", {n} {v:.3}"))).collect()
}

impl RunSummary {
    /// The one-line summary printed at the end.
    pub fn line(&self) -> String {
        let f = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into());
        let mut s = format!(
            "rdsr-train {}: {} {} steps, {} epochs in {:.0} s ({:.1} samples/s); train loss {} -> {}",
            self.task,
            if self.finished { "finished" } else { "stopped after" },
            self.steps,
            self.epochs,
            self.seconds,
            self.samples_per_s,
            f(self.first_train_loss),
            f(self.last_train_loss),
        );
        if let Some(v) = &self.last_val {
            s += &format!(", val loss {} -> {}", f(self.first_val_loss), f(v.get("loss").copied()));
            s += &headline_text(v, &self.headline);
        }
        s += &format!("; {}", self.run);
        if !self.warnings.is_empty() {
            s += &format!(" ({} warning{})", self.warnings.len(), if self.warnings.len() == 1 { "" } else { "s" });
        }
        s
    }
}

/// The git revision of the working directory (`unknown` outside a checkout).
pub fn git_revision() -> (String, Option<bool>) {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(rev) => (rev, run(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty())),
        None => ("unknown".into(), None),
    }
}

/// The newest checkpoint of the run `from` that `--init` starts from, and
/// its record; refuses a run of another task or another model config.
pub(super) fn init_from(from: &Path, new: &RunInfo) -> Result<(PathBuf, InitRecord)> {
    let old = RunInfo::read(from)?;
    if old.task != new.task {
        bail!("--init {}: an `rdsr-train {}` run, not `{}`", from.display(), old.task, new.task);
    }
    if old.config.get("model") != new.config.get("model") {
        bail!("--init {}: its [model] config differs from this run's (the weights would not fit)", from.display());
    }
    let dir = checkpoint::latest(from)?.ok_or_else(|| anyhow!("--init {}: no checkpoint in it", from.display()))?;
    let step = checkpoint::load_state(&dir)?.step;
    Ok((dir, InitRecord { run: from.display().to_string(), step, config_sha256: old.config_sha256 }))
}

/// The config without the run's length (`train.steps`, `train.epochs`):
/// what must match for a run to be resumed.
fn without_length(config: &serde_json::Value) -> serde_json::Value {
    let mut c = config.clone();
    if let Some(t) = c.get_mut("train").and_then(|t| t.as_object_mut()) {
        t.remove("steps");
        t.remove("epochs");
    }
    c
}

/// Refuses to resume a run of another task, config or shards. Only the
/// run's length may change (`--steps`): the learning-rate schedule is then
/// that of the new length from the step it resumes at. Returns whether it
/// changed.
pub(super) fn check_resumable(old: &RunInfo, new: &RunInfo, o: &RunOptions) -> Result<bool> {
    if old.task != new.task {
        bail!("{}: the run is an `rdsr-train {}` run, not `{}`", o.out.display(), old.task, new.task);
    }
    let length_only =
        old.config_sha256 != new.config_sha256 && without_length(&old.config) == without_length(&new.config);
    if old.config_sha256 != new.config_sha256 && !length_only {
        bail!(
            "{}: the run was trained with another config; resume it with the config in its config.toml",
            o.out.display()
        );
    }
    if old.manifest_sha256 != new.manifest_sha256 {
        bail!("{}: the shards' manifest changed since the run started ({})", o.out.display(), o.shards.display());
    }
    Ok(length_only)
}
