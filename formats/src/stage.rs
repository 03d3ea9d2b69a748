//! Running one pipeline stage over many objects: a thread pool, a progress
//! bar, per-object failure records and the collection-level summary.
//! Shared by every stage binary so they all behave the same.

use crate::atomic::write_json_atomic;
use crate::summary::{Failure, StageSummary, Timings};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One object of the collection as listed by `rdsr-prep list` into `OUT/objects.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectEntry {
    pub object: String,
    pub category: String,
    pub split: String,
    /// Collection argument as given.
    pub collection: String,
    /// Mesh path inside the collection (zip member or path relative to the folder).
    pub path: String,
}

/// `OUT/objects.json`: the listed collection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectList {
    pub schema_version: u32,
    pub collection: String,
    pub objects: Vec<ObjectEntry>,
    /// Files that could not become objects (duplicate id, unknown category), with why.
    pub rejected: Vec<Failure>,
}

/// Why a stage's command could not run (one object's failure is its
/// [`Outcome`], not this): the object list, the selection or the summary.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// `OUT/objects.json` cannot be read: `rdsr-prep list` has not run.
    #[error("{}: {source} (run `rdsr-prep list` first)", path.display())]
    NoObjectList { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    BadObjectList { path: PathBuf, source: serde_json::Error },
    /// `--object` names one the list does not have.
    #[error("object '{0}' is not in OUT/objects.json")]
    UnknownObject(String),
    #[error("--shard-index must be below --num-shards (> 0)")]
    BadShard,
    /// The summary could not be written.
    #[error("{}: {source}", out.display())]
    Summary { out: PathBuf, source: std::io::Error },
}

impl ObjectList {
    pub fn path(out: &Path) -> PathBuf {
        out.join("objects.json")
    }

    /// Reads `OUT/objects.json`, with a message that says to run `rdsr-prep list` first.
    pub fn read(out: &Path) -> Result<Self, StageError> {
        let path = Self::path(out);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(source) => return Err(StageError::NoObjectList { path, source }),
        };
        serde_json::from_slice(&bytes).map_err(|source| StageError::BadObjectList { path, source })
    }

    /// The entries named in `select` (all when empty), or an error naming an unknown one.
    pub fn select(&self, select: &[String]) -> Result<Vec<ObjectEntry>, StageError> {
        if select.is_empty() {
            return Ok(self.objects.clone());
        }
        select
            .iter()
            .map(|id| {
                self.objects
                    .iter()
                    .find(|o| &o.object == id)
                    .cloned()
                    .ok_or_else(|| StageError::UnknownObject(id.clone()))
            })
            .collect()
    }
}

/// Path of the failure record of `object` in `stage`.
pub fn failure_path(out: &Path, stage: &str, object: &str) -> PathBuf {
    out.join("failed").join(stage).join(format!("{object}.json"))
}

/// Result of one object.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub object: String,
    pub source: String,
    pub error: Option<String>,
    pub seconds: f64,
}

/// Objects `k` of `n` in a cluster job array: every `n`-th object starting at `k`.
pub fn shard_select<T: Clone>(items: &[T], shard: Option<(usize, usize)>) -> Vec<T> {
    match shard {
        None => items.to_vec(),
        Some((k, n)) => items.iter().skip(k).step_by(n.max(1)).cloned().collect(),
    }
}

/// Runs `work` on every object with `threads` workers (0 = all cores),
/// showing a progress bar unless `quiet`. A failure is written to
/// `OUT/failed/<stage>/<object>.json` and removed when the object later succeeds.
pub fn run_objects<F>(
    stage: &str,
    out: &Path,
    objects: &[ObjectEntry],
    threads: usize,
    quiet: bool,
    work: F,
) -> Vec<Outcome>
where
    F: Fn(&ObjectEntry) -> Result<(), String> + Sync,
{
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(objects.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{prefix:>6} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta} {msg}")
            .unwrap()
            .progress_chars("=> "),
    );
    bar.set_prefix(stage.to_string());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let outcomes: Vec<Outcome> = pool.install(|| {
        objects
            .par_iter()
            .map(|o| {
                let t = Instant::now();
                // A panic in one object is a bug, but it must not take the others down.
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(o))).unwrap_or_else(|p| {
                    let msg = p
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    Err(format!("internal error (please report): {msg}"))
                });
                let fpath = failure_path(out, stage, &o.object);
                match &r {
                    Ok(()) => {
                        let _ = std::fs::remove_file(&fpath);
                    }
                    Err(e) => {
                        let f = Failure { object: o.object.clone(), source: o.path.clone(), error: e.clone() };
                        if let Err(io) = write_json_atomic(&fpath, &f) {
                            bar.println(format!("cannot record failure: {io}"));
                        }
                        bar.println(format!("{stage}: {} FAILED: {e}", o.object));
                    }
                }
                bar.set_message(o.object.clone());
                bar.inc(1);
                Outcome {
                    object: o.object.clone(),
                    source: o.path.clone(),
                    error: r.err(),
                    seconds: t.elapsed().as_secs_f64(),
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    outcomes
}

/// Builds the stage summary from the listed objects and what is on disk:
/// an object is done when `done(entry)` holds, failed when its failure
/// record exists. `outcomes` (this run's timings) may be empty.
pub fn summarise<D>(
    stage: &str,
    out: &Path,
    list: &ObjectList,
    outcomes: &[Outcome],
    wall_s: f64,
    stats: serde_json::Value,
    done: D,
) -> StageSummary
where
    D: Fn(&ObjectEntry) -> bool,
{
    let mut failed: Vec<Failure> = list.rejected.clone();
    let mut per_category: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    let mut n_done = 0;
    for o in &list.objects {
        if done(o) {
            n_done += 1;
            *per_category.entry(o.category.clone()).or_default().entry(o.split.clone()).or_default() += 1;
        } else {
            let f = std::fs::read(failure_path(out, stage, &o.object))
                .ok()
                .and_then(|b| serde_json::from_slice::<Failure>(&b).ok())
                .unwrap_or_else(|| Failure {
                    object: o.object.clone(),
                    source: o.path.clone(),
                    error: "not processed (stage interrupted or not run)".into(),
                });
            failed.push(f);
        }
    }
    let mut secs: Vec<f64> = outcomes.iter().map(|o| o.seconds).collect();
    secs.sort_by(|a, b| a.total_cmp(b));
    let timings = Timings {
        wall_s,
        per_object_median_s: secs.get(secs.len() / 2).copied().unwrap_or(0.0),
        per_object_max_s: secs.last().copied().unwrap_or(0.0),
    };
    StageSummary {
        schema_version: crate::meta::SCHEMA_VERSION,
        stage: stage.to_string(),
        objects: list.objects.len() + list.rejected.len(),
        done: n_done,
        failed,
        per_category,
        stats,
        timings,
    }
}

/// Writes `OUT/summary/<stage>.json`, prints the failures and a one-line
/// summary, and returns the process exit code (1 when anything failed,
/// unless `keep_going`).
pub fn report(out: &Path, summary: &StageSummary, keep_going: bool) -> std::io::Result<i32> {
    let path = out.join("summary").join(format!("{}.json", summary.stage));
    write_json_atomic(&path, summary)?;
    for f in &summary.failed {
        eprintln!("{}: FAILED {} ({}): {}", summary.stage, f.object, f.source, f.error);
    }
    let cats: Vec<String> =
        summary.per_category.iter().map(|(c, s)| format!("{c} {}", s.values().sum::<usize>())).collect();
    let splits =
        summary.per_category.values().flat_map(|s| s.iter()).fold(BTreeMap::<&str, usize>::new(), |mut m, (k, v)| {
            *m.entry(k.as_str()).or_default() += v;
            m
        });
    let took =
        if summary.timings.wall_s > 0.0 { format!(" in {:.1} s", summary.timings.wall_s) } else { String::new() };
    println!(
        "{}: {} of {} objects done, {} failed{took}; splits {:?}; categories: {} -> {}",
        summary.stage,
        summary.done,
        summary.objects,
        summary.failed.len(),
        splits,
        cats.join(", "),
        path.display()
    );
    Ok(if summary.failed.is_empty() || keep_going { 0 } else { 1 })
}

/// Options shared by the `run` commands.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Output folder (DESIGN.md section 1 layout).
    #[arg(long, default_value = "build")]
    pub out: PathBuf,
    /// Configuration file (default: the stage's built-in one, configs/prep.toml or configs/npr.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Process only these objects (repeatable); default all listed objects.
    #[arg(long = "object")]
    pub objects: Vec<String>,
    /// With --num-shards: process every N-th object starting at this index
    /// (for cluster job arrays).
    #[arg(long, requires = "num_shards")]
    pub shard_index: Option<usize>,
    #[arg(long, requires = "shard_index")]
    pub num_shards: Option<usize>,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Exit 0 even when some objects failed (they are still reported).
    #[arg(long)]
    pub keep_going: bool,
    /// Recompute objects whose outputs are current.
    #[arg(long)]
    pub force: bool,
    /// No progress bar; one line per object instead.
    #[arg(long)]
    pub quiet: bool,
    /// Do not write the collection summary (when make runs one object at a time).
    #[arg(long)]
    pub no_summary: bool,
}

impl RunArgs {
    /// The `(index, count)` cluster shard, validated.
    pub fn shard(&self) -> Result<Option<(usize, usize)>, StageError> {
        match (self.shard_index, self.num_shards) {
            (Some(k), Some(n)) if n == 0 || k >= n => Err(StageError::BadShard),
            (Some(k), Some(n)) => Ok(Some((k, n))),
            _ => Ok(None),
        }
    }
}

/// How a stage's summary is made: which objects count as done, and its statistics.
pub struct StageDef<'a> {
    pub name: &'static str,
    pub out: &'a Path,
    pub done: Box<dyn Fn(&ObjectEntry) -> bool + 'a>,
    pub stats: Box<dyn Fn(&ObjectList) -> serde_json::Value + 'a>,
}

impl StageDef<'_> {
    /// Writes and prints the summary from what is on disk; returns the exit code.
    pub fn summary(
        &self,
        list: &ObjectList,
        outcomes: &[Outcome],
        wall_s: f64,
        keep_going: bool,
    ) -> std::io::Result<i32> {
        let s = summarise(self.name, self.out, list, outcomes, wall_s, (self.stats)(list), |o| (self.done)(o));
        report(self.out, &s, keep_going)
    }
}

/// Runs `work` on the objects `args` selects (all by default, or `--object`,
/// or a cluster shard), printing one line per object with `--quiet`.
pub fn run_selected<F>(stage: &str, args: &RunArgs, list: &ObjectList, work: F) -> Result<Vec<Outcome>, StageError>
where
    F: Fn(&ObjectEntry) -> Result<(), String> + Sync,
{
    let selected = shard_select(&list.select(&args.objects)?, args.shard()?);
    let outcomes = run_objects(stage, &args.out, &selected, args.threads, args.quiet, work);
    if args.quiet {
        for o in outcomes.iter().filter(|o| o.error.is_none()) {
            println!("{stage} {}: ok ({:.2} s)", o.object, o.seconds);
        }
    }
    Ok(outcomes)
}

/// A whole `run` command over the listed objects of `args.out`: runs `work`
/// on the selected ones, then [`finish`]es; returns the exit code.
pub fn run_listed<F>(stage: &StageDef, args: &RunArgs, work: F) -> Result<i32, StageError>
where
    F: Fn(&ObjectEntry) -> Result<(), String> + Sync,
{
    let t = Instant::now();
    let list = ObjectList::read(&args.out)?;
    let outcomes = run_selected(stage.name, args, &list, work)?;
    finish(stage, args, &list, &outcomes, t).map_err(|source| StageError::Summary { out: args.out.clone(), source })
}

/// Writes the summary unless `--no-summary`; returns the exit code (1 when
/// objects failed, unless `--keep-going`).
pub fn finish(
    stage: &StageDef,
    args: &RunArgs,
    list: &ObjectList,
    outcomes: &[Outcome],
    t: Instant,
) -> std::io::Result<i32> {
    let failed = outcomes.iter().any(|o| o.error.is_some());
    let own_code = if failed && !args.keep_going { 1 } else { 0 };
    if args.no_summary {
        return Ok(own_code);
    }
    let code = stage.summary(list, outcomes, t.elapsed().as_secs_f64(), args.keep_going)?;
    // With a selection (--object, a cluster shard) only the selected objects
    // decide the exit code; the summary still covers the whole collection.
    let selected = !args.objects.is_empty() || args.shard_index.is_some();
    Ok(if selected { own_code } else { code })
}

/// Options of every stage's `summary` subcommand.
#[derive(Debug, Clone, Args)]
pub struct SummaryArgs {
    #[arg(long, default_value = "build")]
    pub out: PathBuf,
    /// Exit 0 even when some objects failed.
    #[arg(long)]
    pub keep_going: bool,
}

/// `<stage> summary`: rewrites `summary/<stage>.json` from the outputs on disk.
pub fn summary_from_disk(stage: &StageDef, args: &SummaryArgs) -> Result<i32, StageError> {
    let list = ObjectList::read(&args.out)?;
    stage
        .summary(&list, &[], 0.0, args.keep_going)
        .map_err(|source| StageError::Summary { out: args.out.clone(), source })
}

/// Ends a binary: exits with `code`, or prints `<tool>: error: <e>` (with
/// its causes) and exits 2.
pub fn exit<E: std::fmt::Display>(tool: &str, result: Result<i32, E>) -> ! {
    let code = result.unwrap_or_else(|e| {
        eprintln!("{tool}: error: {e:#}");
        2
    });
    std::process::exit(code)
}
