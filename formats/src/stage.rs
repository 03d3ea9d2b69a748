//! Running one pipeline stage over many objects: a thread pool, a progress
//! bar, per-object failure records and the collection-level summary.
//! Shared by every stage binary so they all behave the same.

use crate::atomic::write_json_atomic;
use crate::summary::{Failure, StageSummary, Timings};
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

impl ObjectList {
    pub fn path(out: &Path) -> PathBuf {
        out.join("objects.json")
    }

    /// Reads `OUT/objects.json`, with a message that says to run `rdsr-prep list` first.
    pub fn read(out: &Path) -> Result<Self, String> {
        let p = Self::path(out);
        let bytes = std::fs::read(&p)
            .map_err(|e| format!("{}: {e} (run `rdsr-prep list` first)", p.display()))?;
        serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", p.display()))
    }

    /// The entries named in `select` (all when empty), or an error naming an unknown one.
    pub fn select(&self, select: &[String]) -> Result<Vec<ObjectEntry>, String> {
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
                    .ok_or_else(|| {
                        format!(
                            "object '{id}' is not in {}",
                            Self::path(Path::new("OUT")).display()
                        )
                    })
            })
            .collect()
    }
}

/// Path of the failure record of `object` in `stage`.
pub fn failure_path(out: &Path, stage: &str, object: &str) -> PathBuf {
    out.join("failed")
        .join(stage)
        .join(format!("{object}.json"))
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
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(objects.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>6} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta} {msg}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    bar.set_prefix(stage.to_string());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let outcomes: Vec<Outcome> = pool.install(|| {
        objects
            .par_iter()
            .map(|o| {
                let t = Instant::now();
                // A panic in one object is a bug, but it must not take the others down.
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(o)))
                    .unwrap_or_else(|p| {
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
                        let f = Failure {
                            object: o.object.clone(),
                            source: o.path.clone(),
                            error: e.clone(),
                        };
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
            *per_category
                .entry(o.category.clone())
                .or_default()
                .entry(o.split.clone())
                .or_default() += 1;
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
        eprintln!(
            "{}: FAILED {} ({}): {}",
            summary.stage, f.object, f.source, f.error
        );
    }
    let cats: Vec<String> = summary
        .per_category
        .iter()
        .map(|(c, s)| format!("{c} {}", s.values().sum::<usize>()))
        .collect();
    let splits = summary.per_category.values().flat_map(|s| s.iter()).fold(
        BTreeMap::<&str, usize>::new(),
        |mut m, (k, v)| {
            *m.entry(k.as_str()).or_default() += v;
            m
        },
    );
    let took = if summary.timings.wall_s > 0.0 { format!(" in {:.1} s", summary.timings.wall_s) } else { String::new() };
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
    Ok(if summary.failed.is_empty() || keep_going {
        0
    } else {
        1
    })
}
