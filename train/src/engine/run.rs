//! The training loop of every task: streams the train split of a shard
//! folder, steps Adam (DESIGN.md section 6), validates on the val split,
//! writes metrics, the loss curve and checkpoints into the run folder, and
//! resumes a stopped run bit for bit. The run's record and the resume
//! checks are in [`super::record`].

use super::checkpoint::{self, TrainState};
use super::config::TrainConfig;
use super::parallel::Replicas;
use super::record::{check_resumable, headline_text, init_from};
pub use super::record::{git_revision, InitRecord, RunInfo, RunOptions, RunSummary};
use super::report::{EpochRow, History, StepRow};
use super::{Init, Task};
use crate::data::{Batches, EpochStream, Split, StreamOptions};
use anyhow::{bail, Context, Result};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::hash::json_sha256;
use std::sync::atomic::Ordering;
use std::time::Instant;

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

/// The validation pass of every task: `f` gets each batch of `split` in
/// turn ([`validation_options`]), at the training's batch size; what it
/// measures, and how it sums, is the task's.
pub fn validation_batches<T: Task>(
    task: &T,
    split: &Split,
    skip_corrupt: bool,
    mut f: impl FnMut(crate::data::HostBatch) -> Result<()>,
) -> Result<()> {
    let opts = validation_options(task, skip_corrupt);
    for hb in Batches::new(EpochStream::start(split, &opts, 0, 0), task.train_config().batch_size, task.resolution()) {
        f(hb?)?;
    }
    Ok(())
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
    while !s.done() && s.state.epoch < s.plan.epochs {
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
    /// The step and the epoch rows of the newest checkpoint: the last epoch's
    /// row (with its validation) comes after a checkpoint taken at the last
    /// step, and must be saved too, or a resumed finished run loses it.
    last_checkpoint: Option<(usize, usize)>,
    data: Data,
    plan: Plan,
    clock: Clock,
    show: Show,
    warnings: Vec<String>,
    /// The replica threads of `--devices` / `--nodes` (none for one replica).
    replicas: Option<Replicas>,
}

/// The splits a session streams, and how.
struct Data {
    train: Split,
    val: Split,
    opts: StreamOptions,
}

/// How long the run is.
struct Plan {
    tc: TrainConfig,
    epochs: usize,
    total_steps: usize,
}

/// This session's time and work (the run's earlier sessions' seconds too).
struct Clock {
    start: Instant,
    seconds_before: f64,
    steps: usize,
    samples: usize,
    /// `stop_after` stopped it early.
    stopped: bool,
}

/// What a person sees: the bar, the plot's title and the headline metrics.
struct Show {
    pb: ProgressBar,
    title: String,
    headline: Vec<String>,
}

/// What one epoch's steps leave for its end.
struct EpochSteps {
    start: Instant,
    train_secs: f64,
    samples: usize,
    stats: std::sync::Arc<crate::data::StreamStats>,
}

/// The train and val splits of the run's shards (and categories), checked
/// by the task; what they lack joins `warnings`.
fn open_splits<T: Task>(task: &T, o: &RunOptions, warnings: &mut Vec<String>) -> Result<(Split, Split)> {
    let train_split = Split::open(&o.shards, "train")?.only_categories(&o.categories);
    if train_split.shards.is_empty() {
        bail!("{}: the manifest lists no train shards", o.shards.join("manifest.json").display());
    }
    let val_split = Split::open(&o.shards, "val")?.only_categories(&o.categories);
    task.check_splits(&train_split, &val_split, warnings)?;
    if val_split.shards.is_empty() {
        warnings.push("no val shards: no validation".to_string());
    }
    Ok((train_split, val_split))
}

/// `run.json` of a new session (its `init` is filled in by [`restore`]).
fn run_info<T: Task>(
    task: &T,
    o: &RunOptions,
    (train, val): (&Split, &Split),
    provenance: serde_json::Value,
    warnings: &[String],
) -> RunInfo {
    let (git_revision, git_dirty) = git_revision();
    let config = task.config_json();
    RunInfo {
        generator: rdsr_formats::meta::Generator::new("rdsr-train"),
        task: task.name().into(),
        config_sha256: json_sha256(&config),
        config,
        git_revision,
        git_dirty,
        shards: o.shards.display().to_string(),
        manifest_sha256: train.manifest_sha256.clone(),
        train_samples: train.samples(),
        val_samples: val.samples(),
        train_has_sketches: train.has_sketches,
        val_has_sketches: val.has_sketches,
        categories: o.categories.clone(),
        provenance,
        backend: o.backend.name().into(),
        parallel: o.parallel.clone(),
        init: None,
        warnings: warnings.to_vec(),
    }
}

/// The model, optimiser and state a session starts from: the newest
/// checkpoint with `--resume` (after [`check_resumable`]; a new length is
/// recorded), else the weights of `--init`, else fresh. A folder that
/// already holds a run needs `--resume`.
fn restore<T: Task>(
    task: &T,
    o: &RunOptions,
    info: &mut RunInfo,
    mut model: T::Model,
    mut optim: ModuleOptimizer,
) -> Result<(T::Model, ModuleOptimizer, TrainState)> {
    let name = task.name();
    let info_path = o.out.join("run.json");
    let state = match (o.resume, checkpoint::latest(&o.out)?) {
        (false, Some(_)) => bail!(
            "{} already holds a run (checkpoints/latest): pass --resume to continue it, or choose another --out",
            o.out.display()
        ),
        (true, Some(dir)) => {
            let old = RunInfo::read(&o.out)?;
            let relength = check_resumable(&old, info, o)?;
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
                write_json_atomic(&info_path, &*info)?;
                write_atomic(&o.out.join("config.toml"), task.config_toml()?.as_bytes())?;
            }
            state
        }
        (resume, None) => {
            if resume {
                eprintln!("rdsr-train {name}: no checkpoint in {}: starting a new run", o.out.display());
            }
            if let Some(from) = &o.init {
                let (dir, record) = init_from(from, info)?;
                model = checkpoint::load_model(&dir, model)?;
                eprintln!("rdsr-train {name}: starting from the weights of {} (step {})", from.display(), record.step);
                info.init = Some(record);
            }
            fresh_state(task)
        }
    };
    Ok((model, optim, state))
}

/// The steps' bar at `step` of `total_steps` (hidden unless `progress`).
fn progress_bar(progress: bool, total_steps: usize, step: usize) -> ProgressBar {
    let pb = if progress { ProgressBar::new(total_steps as u64) } else { ProgressBar::hidden() };
    if !progress {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps {elapsed_precise} eta {eta} {msg}")
            .expect("valid template"),
    );
    pb.set_position(step as u64);
    pb
}

impl<'a, T: Task> Session<'a, T> {
    /// Opens the splits, builds the task, and opens the run folder: a new
    /// run writes `run.json` and `config.toml`; `--resume` checks that the
    /// run is of the same task, config and shards and loads its checkpoint.
    fn open(task: T, o: &'a RunOptions) -> Result<Self> {
        let mut warnings = Vec::new();
        let (train_split, val_split) = open_splits(&task, o, &mut warnings)?;

        let device = o.backend.device();
        let ad = device.clone().autodiff();
        super::draw_device(&ad).seed(task.train_config().seed);
        let Init { model, frozen, provenance, warnings: init_warnings } = task.init(&ad)?;
        // Ids by position, not Burn's random draw: the same run writes the same checkpoints.
        let model = super::ids::number_params(model);
        warnings.extend(init_warnings);
        let tc = task.train_config().clone();
        o.parallel.check(tc.batch_size)?;
        let replicas =
            if o.parallel.is_parallel() { Some(Replicas::start(&o.parallel, device.clone())?) } else { None };
        let optim = AdamConfig::new()
            .with_beta_1(tc.adam_beta1)
            .with_beta_2(tc.adam_beta2)
            .with_epsilon(tc.adam_epsilon)
            .init();

        let mut info = run_info(&task, o, (&train_split, &val_split), provenance, &warnings);
        let (model, optim, state) = restore(&task, o, &mut info, model, optim)?;
        std::fs::create_dir_all(&o.out).with_context(|| format!("{}", o.out.display()))?;
        if state.step == 0 {
            write_json_atomic(&o.out.join("run.json"), &info)?;
            write_atomic(&o.out.join("config.toml"), task.config_toml()?.as_bytes())?;
        }
        for w in &warnings {
            eprintln!("warning: {w}");
        }

        let opts = stream_options(&task, o.skip_corrupt);
        let per_epoch = train_split.samples().div_ceil(tc.batch_size);
        let (epochs, total_steps) =
            if tc.steps > 0 { (usize::MAX, tc.steps) } else { (tc.epochs, tc.epochs * per_epoch) };
        let pb = progress_bar(o.progress, total_steps, state.step);
        Ok(Self {
            show: Show {
                pb,
                title: format!("{} ({})", task.title(), o.out.display()),
                headline: task.headline().iter().map(|s| s.to_string()).collect(),
            },
            last_checkpoint: (state.step > 0).then_some((state.step, state.history.epochs.len())),
            clock: Clock { start: Instant::now(), seconds_before: state.seconds, steps: 0, samples: 0, stopped: false },
            task,
            o,
            model: Some(model),
            frozen,
            optim,
            state,
            data: Data { train: train_split, val: val_split, opts },
            plan: Plan { tc, epochs, total_steps },
            warnings,
            replicas,
        })
    }

    /// A line above the bar on a terminal; a plain line in a log (the bar is hidden there).
    fn say(&self, line: String) {
        if self.show.pb.is_hidden() {
            eprintln!("{line}")
        } else {
            self.show.pb.println(line)
        }
    }

    /// Whether every step of the run is taken.
    fn done(&self) -> bool {
        self.state.step >= self.plan.total_steps
    }

    fn model(&self) -> &T::Model {
        self.model.as_ref().expect("the model is back after every step")
    }

    /// Saves a checkpoint of the current step.
    fn checkpoint(&mut self) -> Result<()> {
        checkpoint::save(&self.o.out, self.model(), &self.optim, &self.state, self.plan.tc.keep_checkpoints)?;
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
        let lr = self.plan.tc.lr_at(self.state.step, self.plan.total_steps);
        let model = self.model.take().expect("the model is back after every step");
        self.model = Some(self.optim.step(lr, model, grads));
        let st = &mut self.state;
        st.step += 1;
        st.next_seq = hb.last_seq + 1;
        st.sums.add(&terms, hb.len());
        st.history.steps.push(StepRow { step: st.step, epoch: st.epoch + 1, loss });
        self.clock.steps += 1;
        self.clock.samples += hb.len();
        Ok(loss)
    }

    /// The steps of one epoch (or up to the last step, or to `stop_after`,
    /// checkpointing on the way); `None` when the session stopped early.
    fn train_epoch(&mut self) -> Result<Option<EpochSteps>> {
        let start = Instant::now();
        let stream =
            EpochStream::start(&self.data.train, &self.data.opts, self.state.epoch as u64, self.state.next_seq);
        let mut e = EpochSteps { start, train_secs: 0.0, samples: 0, stats: stream.stats.clone() };
        let mut t0 = Instant::now();
        for hb in Batches::new(stream, self.plan.tc.batch_size, self.task.resolution()) {
            let hb = hb?;
            let loss = self.step(&hb)?;
            e.samples += hb.len();
            e.train_secs += t0.elapsed().as_secs_f64();
            t0 = Instant::now();
            self.show.pb.set_position(self.state.step as u64);
            self.show.pb.set_message(format!(
                "epoch {} loss {:.4} {:.1} samples/s",
                self.state.epoch + 1,
                loss,
                e.samples as f64 / e.train_secs.max(1e-9)
            ));
            let stop_now = self.o.stop_after.is_some_and(|n| self.clock.steps >= n) && !self.done();
            let every = self.plan.tc.checkpoint_every;
            if (every > 0 && self.state.step % every == 0) || stop_now {
                self.state.skipped = e.stats.skipped.load(Ordering::Relaxed);
                self.state.seconds = self.clock.seconds_before + self.clock.start.elapsed().as_secs_f64();
                self.checkpoint()?;
            }
            if stop_now {
                self.clock.stopped = true;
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
        let last = self.done() || self.state.epoch + 1 >= self.plan.epochs;
        let every = self.plan.tc.validate_every;
        let due = (every > 0 && (self.state.epoch + 1) % every == 0) || last;
        let val = if !self.data.val.shards.is_empty() && due {
            Some(self.task.validate(self.model(), &self.frozen, &self.data.val, self.o.skip_corrupt)?)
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
                line += &headline_text(v, &self.show.headline);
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
        st.history.write(&self.o.out, &self.show.title)?;
        Ok(())
    }

    /// The last checkpoint (unless the newest one holds everything), the
    /// history, and `summary.json`.
    fn finish(mut self) -> Result<RunSummary> {
        self.state.seconds = self.clock.seconds_before + self.clock.start.elapsed().as_secs_f64();
        let current = Some((self.state.step, self.state.history.epochs.len()));
        if !self.clock.stopped && self.last_checkpoint != current && self.state.step > 0 {
            self.checkpoint()?;
        }
        self.state.history.write(&self.o.out, &self.show.title)?;
        self.show.pb.finish_and_clear();
        let h = &self.state.history;
        let summary = RunSummary {
            task: self.task.name().into(),
            run: self.o.out.display().to_string(),
            steps: self.state.step,
            epochs: h.epochs.len(),
            finished: !self.clock.stopped,
            seconds: self.state.seconds,
            samples_per_s: self.clock.samples as f64 / self.clock.start.elapsed().as_secs_f64().max(1e-9),
            first_train_loss: h.epochs.first().and_then(|r| r.train.get("loss").copied()),
            last_train_loss: h.epochs.last().and_then(|r| r.train.get("loss").copied()),
            first_val_loss: h.epochs.iter().find_map(|r| r.val.as_ref()?.get("loss").copied()),
            last_val: h.epochs.iter().rev().find_map(|r| r.val.clone()),
            headline: self.show.headline,
            warnings: self.warnings,
        };
        write_json_atomic(&self.o.out.join("summary.json"), &summary)?;
        Ok(summary)
    }
}
