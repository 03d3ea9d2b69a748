//! Checkpoints of any task's model: `RUN/checkpoints/step-<8 digits>/` with the model
//! (`model.bpk`, Burn's burnpack: weights, BatchNorm running statistics
//! and parameter ids), the Adam state (`optimizer.bpk`) and where training
//! stands (`state.json`: step, epoch, position in the epoch's sample order,
//! the epoch's running sums and the history). A checkpoint is written into
//! a temporary folder that is renamed into place, then
//! `checkpoints/latest` (written atomically) names it, so a run killed at
//! any moment leaves either the previous or the new checkpoint, never half
//! of one. Resuming from it gives the same weights, bit for bit, as a run
//! that never stopped (same seed; the data order is a function of the
//! seed, the epoch and the position).

use super::report::{EpochSums, History};
use anyhow::{anyhow, Context, Result};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use rdsr_formats::atomic::write_atomic;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where training stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Optimiser steps done.
    pub step: usize,
    /// 0-based epoch in progress (or about to start).
    pub epoch: usize,
    /// Next position in the epoch's sample order.
    pub next_seq: usize,
    /// The epoch's training sums so far.
    pub sums: EpochSums,
    /// Samples skipped as corrupt in the epoch so far.
    pub skipped: usize,
    /// Wall-clock seconds of training before this checkpoint (all sessions).
    pub seconds: f64,
    pub history: History,
}

fn checkpoints(run: &Path) -> PathBuf {
    run.join("checkpoints")
}

/// The folder name of the checkpoint at `step`.
pub fn name(step: usize) -> String {
    format!("step-{step:08}")
}

/// Writes a checkpoint and keeps the newest `keep` (at least 1).
pub fn save<M: Module>(
    run: &Path,
    model: &M,
    optim: &ModuleOptimizer,
    state: &TrainState,
    keep: usize,
) -> Result<PathBuf> {
    let dir = checkpoints(run);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
    let final_dir = dir.join(name(state.step));
    let tmp = dir.join(format!(".{}.tmp-{}", name(state.step), std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).with_context(|| format!("{}", tmp.display()))?;
    let write = |file: &str, bytes: &[u8]| -> Result<()> {
        let p = tmp.join(file);
        let mut f = std::fs::File::create(&p).with_context(|| format!("{}", p.display()))?;
        f.write_all(bytes).and_then(|_| f.sync_data()).with_context(|| format!("{}", p.display()))
    };
    // The record is of `model.valid()`, which folds the pending BatchNorm
    // running-statistics update into the stored value (Burn keeps the newest
    // one per thread until the next update), without changing it; the record
    // would lag one step otherwise. The running statistics get their position
    // as id (super::ids), so identical runs write identical files.
    let model_bytes = super::ids::numbered_record(model)?;
    write("model.bpk", &model_bytes)?;
    let optim_bytes = super::ids::ordered_optimizer(optim)?;
    write("optimizer.bpk", &optim_bytes)?;
    let mut json = serde_json::to_vec_pretty(state)?;
    json.push(b'\n');
    write("state.json", &json)?;
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir).with_context(|| format!("{}", final_dir.display()))?;
    }
    std::fs::rename(&tmp, &final_dir).with_context(|| format!("{}", final_dir.display()))?;
    write_atomic(&dir.join("latest"), format!("{}\n", name(state.step)).as_bytes())?;
    // Older checkpoints beyond `keep`.
    let mut all = list(run)?;
    all.sort();
    let keep = keep.max(1);
    if all.len() > keep {
        for old in &all[..all.len() - keep] {
            if *old != final_dir {
                let _ = std::fs::remove_dir_all(old);
            }
        }
    }
    Ok(final_dir)
}

/// The finished checkpoint folders of a run.
pub fn list(run: &Path) -> Result<Vec<PathBuf>> {
    let dir = checkpoints(run);
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).with_context(|| format!("{}", dir.display()))? {
        let e = e?;
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with("step-") && e.path().is_dir() {
            out.push(e.path());
        }
    }
    out.sort();
    Ok(out)
}

/// The checkpoint `checkpoints/latest` names, if any.
pub fn latest(run: &Path) -> Result<Option<PathBuf>> {
    let p = checkpoints(run).join("latest");
    match std::fs::read_to_string(&p) {
        Ok(s) => {
            let d = checkpoints(run).join(s.trim());
            if !d.join("state.json").exists() {
                return Err(anyhow!("{} names {}, which is not a checkpoint", p.display(), d.display()));
            }
            Ok(Some(d))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow!("{}: {e}", p.display())),
    }
}

/// Loads the weights of checkpoint `dir` into `model` (of the same config).
pub fn load_model<M: Module>(dir: &Path, model: M) -> Result<M> {
    let p = dir.join("model.bpk");
    let record = ModuleRecord::load(&p).map_err(|e| anyhow!("{}: {e}", p.display()))?;
    model
        .try_load_record(record)
        .map_err(|e| anyhow!("{}: {e} (was it trained with another model config?)", p.display()))
}

/// Loads the optimiser state of checkpoint `dir`.
pub fn load_optimizer(dir: &Path, optim: ModuleOptimizer) -> Result<ModuleOptimizer> {
    let p = dir.join("optimizer.bpk");
    optim.load(&p).map_err(|e| anyhow!("{}: {e}", p.display()))
}

/// Reads the state of checkpoint `dir`.
pub fn load_state(dir: &Path) -> Result<TrainState> {
    let p = dir.join("state.json");
    let b = std::fs::read(&p).with_context(|| format!("{}", p.display()))?;
    serde_json::from_slice(&b).with_context(|| format!("{}", p.display()))
}
