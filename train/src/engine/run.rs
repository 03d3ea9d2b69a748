//! The training loop of every task: streams the train split of a shard
//! folder, steps Adam (DESIGN.md section 6), validates on the val split,
//! writes metrics, the loss curve and checkpoints into the run folder, and
//! resumes a stopped run bit for bit.

use super::checkpoint::{self, TrainState};
use super::config::TrainConfig;
use super::parallel::{Parallel, Replicas};
use super::report::{EpochRow, History, StepRow};
use super::{Init, Metrics, Task};
use crate::backend::Backend;
use crate::data::{Batches, EpochStream, Split, StreamOptions};
use anyhow::{anyhow, bail, Context, Result};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::hash::json_sha256;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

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
fn headline_text(m: &Metrics, names: &[String]) -> String {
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

/// The stream options of a task at the run's seed.
pub fn stream_options<T: Task>(task: &T, skip_corrupt: bool) -> StreamOptions {
    StreamOptions::new(task.data_config(), task.resolution(), task.train_config().seed, skip_corrupt)
}

/// Validation stream options: manifest order, at most `val_max_samples`.
pub fn validation_options<T: Task>(task: &T, skip_corrupt: bool) -> StreamOptions {
    let mut opts = stream_options(task, skip_corrupt);
    opts.shuffle = false;
    let keep = task.train_config().val_max_samples;
    opts.keep = (keep > 0).then_some(keep);
    opts
}

fn fresh_state<T: Task>(task: &T) -> TrainState {
    TrainState {
        step: 0,
        epoch: 0,
        next_seq: 0,
        sums: Default::default(),
        skipped: 0,
        seconds: 0.0,
        history: History::new(&task.terms(), &task.metrics()),
    }
}

/// Trains (or resumes) a run of `task`; see the module docs. The steps:
/// open (or resume) the run folder, train epoch by epoch (each ends with
/// its validation and its row of the history), finish.
pub fn train<T: Task>(task: T, o: &RunOptions) -> Result<RunSummary> {
    let mut s = Session::open(task, o)?;
    while !s.done() && s.state.epoch < s.epochs {
        match s.train_epoch()? {
            Some(epoch) => s.end_epoch(epoch)?,
            None => break,
        }
    }
    s.finish()
}

/// A training session: the run folder opened, the model and optimiser at
/// the newest checkpoint (or fresh), and the progress of this session.
struct Session<'a, T: Task> {
    task: T,
    o: &'a RunOptions,
    /// Taken only while Adam steps it (the optimiser consumes the model).
    model: Option<T::Model>,
    frozen: T::Frozen,
    optim: ModuleOptimizer,
    state: TrainState,
    train_split: Split,
    val_split: Split,
    tc: TrainConfig,
    opts: StreamOptions,
    warnings: Vec<String>,
    epochs: usize,
    total_steps: usize,
    pb: ProgressBar,
    session: Instant,
    seconds_before: f64,
    session_steps: usize,
    session_samples: usize,
    /// The step and the epoch rows of the newest checkpoint: the last epoch's
    /// row (with its validation) comes after a checkpoint taken at the last
    /// step, and must be saved too, or a resumed finished run loses it.
    last_checkpoint: Option<(usize, usize)>,
    title: String,
    headline: Vec<String>,
    stopped: bool,
    /// The replica threads of `--devices` / `--nodes` (none for one replica).
    replicas: Option<Replicas>,
}

/// What one epoch's steps leave for its end.
struct EpochSteps {
    start: Instant,
    train_secs: f64,
    samples: usize,
    stats: std::sync::Arc<crate::data::StreamStats>,
}

impl<'a, T: Task> Session<'a, T> {
    /// Opens the splits, builds the task, and opens the run folder: a new
    /// run writes `run.json` and `config.toml`; `--resume` checks that the
    /// run is of the same task, config and shards and loads its checkpoint.
    fn open(task: T, o: &'a RunOptions) -> Result<Self> {
        let name = task.name();
        let train_split = Split::open(&o.shards, "train").map_err(|e| anyhow!("{e}"))?.only_categories(&o.categories);
        if train_split.shards.is_empty() {
            bail!("{}: the manifest lists no train shards", o.shards.join("manifest.json").display());
        }
        let val_split = Split::open(&o.shards, "val").map_err(|e| anyhow!("{e}"))?.only_categories(&o.categories);
        let mut warnings = Vec::new();
        task.check_splits(&train_split, &val_split, &mut warnings)?;
        if val_split.shards.is_empty() {
            warnings.push("no val shards: no validation".to_string());
        }

        let device = o.backend.device();
        let ad = device.clone().autodiff();
        ad.seed(task.train_config().seed);
        let Init { mut model, frozen, provenance, warnings: init_warnings } = task.init(&ad)?;
        warnings.extend(init_warnings);
        let tc = task.train_config().clone();
        o.parallel.check(tc.batch_size)?;
        let replicas =
            if o.parallel.is_parallel() { Some(Replicas::start(&o.parallel, device.clone())?) } else { None };
        let mut optim = AdamConfig::new()
            .with_beta_1(tc.adam_beta1)
            .with_beta_2(tc.adam_beta2)
            .with_epsilon(tc.adam_epsilon)
            .init();

        let (git_revision, git_dirty) = git_revision();
        let config = task.config_json();
        let mut info = RunInfo {
            generator: rdsr_formats::meta::Generator::new("rdsr-train"),
            task: name.into(),
            config_sha256: json_sha256(&config),
            config,
            git_revision,
            git_dirty,
            shards: o.shards.display().to_string(),
            manifest_sha256: train_split.manifest_sha256.clone(),
            train_samples: train_split.samples(),
            val_samples: val_split.samples(),
            train_has_sketches: train_split.has_sketches,
            val_has_sketches: val_split.has_sketches,
            categories: o.categories.clone(),
            provenance,
            backend: o.backend.name().into(),
            parallel: o.parallel.clone(),
            init: None,
            warnings: warnings.clone(),
        };
        let info_path = o.out.join("run.json");
        let state = match (o.resume, checkpoint::latest(&o.out)?) {
            (false, Some(_)) => bail!(
                "{} already holds a run (checkpoints/latest): pass --resume to continue it, or choose another --out",
                o.out.display()
            ),
            (true, Some(dir)) => {
                let old = RunInfo::read(&o.out)?;
                let relength = check_resumable(&old, &info, o)?;
                info.init = old.init.clone();
                model = checkpoint::load_model(&dir, model)?;
                optim = checkpoint::load_optimizer(&dir, optim)?;
                let state = checkpoint::load_state(&dir)?;
                if relength {
                    // The record says how long the run was trained, and from where.
                    let (was, now) = (&old.config["train"]["steps"], &info.config["train"]["steps"]);
                    let line = format!("resumed at step {} with train.steps {now} (was {was})", state.step);
                    eprintln!("rdsr-train {name}: {line}");
                    info.warnings = old.warnings.iter().cloned().chain([line]).collect();
                    write_json_atomic(&info_path, &info)?;
                    write_atomic(&o.out.join("config.toml"), task.config_toml()?.as_bytes())?;
                }
                state
            }
            (resume, None) => {
                if resume {
                    eprintln!("rdsr-train {name}: no checkpoint in {}: starting a new run", o.out.display());
                }
                if let Some(from) = &o.init {
                    let (dir, record) = init_from(from, &info)?;
                    model = checkpoint::load_model(&dir, model)?;
                    eprintln!(
                        "rdsr-train {name}: starting from the weights of {} (step {})",
                        from.display(),
                        record.step
                    );
                    info.init = Some(record);
                }
                fresh_state(&task)
            }
        };
        std::fs::create_dir_all(&o.out).with_context(|| format!("{}", o.out.display()))?;
        if state.step == 0 {
            write_json_atomic(&info_path, &info)?;
            write_atomic(&o.out.join("config.toml"), task.config_toml()?.as_bytes())?;
        }
        for w in &warnings {
            eprintln!("warning: {w}");
        }

        let opts = stream_options(&task, o.skip_corrupt);
        let per_epoch = train_split.samples().div_ceil(tc.batch_size);
        let (epochs, total_steps) =
            if tc.steps > 0 { (usize::MAX, tc.steps) } else { (tc.epochs, tc.epochs * per_epoch) };
        let pb = if o.progress { ProgressBar::new(total_steps as u64) } else { ProgressBar::hidden() };
        if !o.progress {
            pb.set_draw_target(ProgressDrawTarget::hidden());
        }
        pb.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} steps {elapsed_precise} eta {eta} {msg}")
                .expect("valid template"),
        );
        pb.set_position(state.step as u64);
        Ok(Self {
            title: format!("{} ({})", task.title(), o.out.display()),
            headline: task.headline().iter().map(|s| s.to_string()).collect(),
            last_checkpoint: (state.step > 0).then_some((state.step, state.history.epochs.len())),
            seconds_before: state.seconds,
            task,
            o,
            model: Some(model),
            frozen,
            optim,
            state,
            train_split,
            val_split,
            tc,
            opts,
            warnings,
            epochs,
            total_steps,
            pb,
            session: Instant::now(),
            session_steps: 0,
            session_samples: 0,
            stopped: false,
            replicas,
        })
    }

    /// A line above the bar on a terminal; a plain line in a log (the bar is hidden there).
    fn say(&self, line: String) {
        if self.pb.is_hidden() {
            eprintln!("{line}")
        } else {
            self.pb.println(line)
        }
    }

    /// Whether every step of the run is taken.
    fn done(&self) -> bool {
        self.state.step >= self.total_steps
    }

    fn model(&self) -> &T::Model {
        self.model.as_ref().expect("the model is back after every step")
    }

    /// Saves a checkpoint of the current step.
    fn checkpoint(&mut self) -> Result<()> {
        checkpoint::save(&self.o.out, self.model(), &self.optim, &self.state, self.tc.keep_checkpoints)?;
        self.last_checkpoint = Some((self.state.step, self.state.history.epochs.len()));
        Ok(())
    }

    /// One optimiser step on a batch: the loss, backward, Adam at the
    /// schedule's learning rate, and the step's record.
    fn step(&mut self, hb: &crate::data::HostBatch) -> Result<f64> {
        let (grads, terms) = match &self.replicas {
            Some(r) => r.gradients(&self.task, &self.frozen, self.model(), hb)?,
            None => {
                let (total, terms) = self.task.step(self.model(), &self.frozen, hb)?;
                (GradientsParams::from_grads(total.backward(), self.model()), terms)
            }
        };
        let loss = terms.total();
        if !loss.is_finite() {
            bail!("the loss is {loss} at step {} (lower train.learning_rate?)", self.state.step + 1);
        }
        let lr = self.tc.lr_at(self.state.step, self.total_steps);
        let model = self.model.take().expect("the model is back after every step");
        self.model = Some(self.optim.step(lr, model, grads));
        let st = &mut self.state;
        st.step += 1;
        st.next_seq = hb.last_seq + 1;
        st.sums.add(&terms, hb.len());
        st.history.steps.push(StepRow { step: st.step, epoch: st.epoch + 1, loss });
        self.session_steps += 1;
        self.session_samples += hb.len();
        Ok(loss)
    }

    /// The steps of one epoch (or up to the last step, or to `stop_after`,
    /// checkpointing on the way); `None` when the session stopped early.
    fn train_epoch(&mut self) -> Result<Option<EpochSteps>> {
        let start = Instant::now();
        let stream = EpochStream::start(&self.train_split, &self.opts, self.state.epoch as u64, self.state.next_seq);
        let mut e = EpochSteps { start, train_secs: 0.0, samples: 0, stats: stream.stats.clone() };
        let mut t0 = Instant::now();
        for hb in Batches::new(stream, self.tc.batch_size, self.task.resolution()) {
            let hb = hb.map_err(|e| anyhow!("{e}"))?;
            let loss = self.step(&hb)?;
            e.samples += hb.len();
            e.train_secs += t0.elapsed().as_secs_f64();
            t0 = Instant::now();
            self.pb.set_position(self.state.step as u64);
            self.pb.set_message(format!(
                "epoch {} loss {:.4} {:.1} samples/s",
                self.state.epoch + 1,
                loss,
                e.samples as f64 / e.train_secs.max(1e-9)
            ));
            let stop_now = self.o.stop_after.is_some_and(|n| self.session_steps >= n) && !self.done();
            let every = self.tc.checkpoint_every;
            if (every > 0 && self.state.step % every == 0) || stop_now {
                self.state.skipped = e.stats.skipped.load(Ordering::Relaxed);
                self.state.seconds = self.seconds_before + self.session.elapsed().as_secs_f64();
                self.checkpoint()?;
            }
            if stop_now {
                self.stopped = true;
                return Ok(None);
            }
            if self.done() {
                break;
            }
        }
        Ok(Some(e))
    }

    /// The end of an epoch (or of the steps): the skipped samples, the
    /// validation when due, the epoch's row and line, the history written.
    fn end_epoch(&mut self, e: EpochSteps) -> Result<()> {
        let skipped = self.state.skipped + e.stats.skipped.load(Ordering::Relaxed);
        for why in e.stats.skip_reasons.lock().unwrap().iter() {
            self.say(format!("skipped: {why}"));
        }
        let last = self.done() || self.state.epoch + 1 >= self.epochs;
        let every = self.tc.validate_every;
        let due = (every > 0 && (self.state.epoch + 1) % every == 0) || last;
        let val = if !self.val_split.shards.is_empty() && due {
            Some(self.task.validate(self.model(), &self.frozen, &self.val_split, self.o.skip_corrupt)?)
        } else {
            None
        };
        let row = EpochRow {
            epoch: self.state.epoch + 1,
            step: self.state.step,
            train: self.state.sums.means(&self.state.history.terms),
            val,
            samples_per_s: e.samples as f64 / e.train_secs.max(1e-9),
            seconds: e.start.elapsed().as_secs_f64(),
            skipped,
        };
        if self.o.progress {
            let mut line = format!("epoch {}: step {} train loss {:.4}", row.epoch, row.step, row.train["loss"]);
            if let Some(v) = &row.val {
                line += &format!(", val loss {:.4}", v.get("loss").copied().unwrap_or(f64::NAN));
                line += &headline_text(v, &self.headline);
            }
            line += &format!(", {:.1} samples/s", row.samples_per_s);
            if skipped > 0 {
                line += &format!(", {skipped} skipped");
            }
            self.say(line);
        }
        let st = &mut self.state;
        st.history.epochs.push(row);
        st.epoch += 1;
        st.next_seq = 0;
        st.sums = Default::default();
        st.skipped = 0;
        st.history.write(&self.o.out, &self.title)?;
        Ok(())
    }

    /// The last checkpoint (unless the newest one holds everything), the
    /// history, and `summary.json`.
    fn finish(mut self) -> Result<RunSummary> {
        self.state.seconds = self.seconds_before + self.session.elapsed().as_secs_f64();
        let current = Some((self.state.step, self.state.history.epochs.len()));
        if !self.stopped && self.last_checkpoint != current && self.state.step > 0 {
            self.checkpoint()?;
        }
        self.state.history.write(&self.o.out, &self.title)?;
        self.pb.finish_and_clear();
        let h = &self.state.history;
        let summary = RunSummary {
            task: self.task.name().into(),
            run: self.o.out.display().to_string(),
            steps: self.state.step,
            epochs: h.epochs.len(),
            finished: !self.stopped,
            seconds: self.state.seconds,
            samples_per_s: self.session_samples as f64 / self.session.elapsed().as_secs_f64().max(1e-9),
            first_train_loss: h.epochs.first().and_then(|r| r.train.get("loss").copied()),
            last_train_loss: h.epochs.last().and_then(|r| r.train.get("loss").copied()),
            first_val_loss: h.epochs.iter().find_map(|r| r.val.as_ref()?.get("loss").copied()),
            last_val: h.epochs.iter().rev().find_map(|r| r.val.clone()),
            headline: self.headline,
            warnings: self.warnings,
        };
        write_json_atomic(&self.o.out.join("summary.json"), &summary)?;
        Ok(summary)
    }
}

/// The newest checkpoint of the run `from` that `--init` starts from, and
/// its record; refuses a run of another task or another model config.
fn init_from(from: &Path, new: &RunInfo) -> Result<(PathBuf, InitRecord)> {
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
fn check_resumable(old: &RunInfo, new: &RunInfo, o: &RunOptions) -> Result<bool> {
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
