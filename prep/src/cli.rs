//! Command-line front ends of `rdsr-prep` and `rdsr-views` (the binaries
//! are thin `main`s over these functions, which tests call directly).

use crate::collection::Collection;
use crate::config::PrepConfig;
use crate::object::{meta_path, prep_object, read_meta, views_object, views_path};
use crate::split::{assign, SplitFile};
use anyhow::{bail, Context, Result};
use clap::Args;
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::stage::{report, run_objects, shard_select, summarise, ObjectEntry, ObjectList};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options shared by the `run` commands.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Output folder (DESIGN.md section 1 layout).
    #[arg(long, default_value = "build")]
    pub out: PathBuf,
    /// Configuration file (default: the built-in configs/prep.toml).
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
    fn shard(&self) -> Result<Option<(usize, usize)>> {
        match (self.shard_index, self.num_shards) {
            (Some(k), Some(n)) if n == 0 || k >= n => bail!("--shard-index must be below --num-shards (> 0)"),
            (Some(k), Some(n)) => Ok(Some((k, n))),
            _ => Ok(None),
        }
    }
}

/// `rdsr-prep list`: enumerates the collection, assigns the split (keeping
/// recorded assignments) and writes `OUT/objects.json`, `OUT/split.json`
/// and `OUT/objects.mk` (the object list for the Makefile).
pub fn list(collection: &Path, out: &Path, cfg: &PrepConfig) -> Result<ObjectList> {
    let col = Collection::open(collection)?;
    let (members, rejected) = col.members()?;
    let split_path = out.join("split.json");
    let previous: SplitFile = match std::fs::read(&split_path) {
        Ok(b) => serde_json::from_slice(&b).with_context(|| format!("{}: not a split file", split_path.display()))?,
        Err(_) => SplitFile::default(),
    };
    if !previous.assignments.is_empty() && previous.seed != cfg.split.seed {
        bail!(
            "{}: recorded with seed {}, config has seed {}; remove the file to re-split",
            split_path.display(),
            previous.seed,
            cfg.split.seed
        );
    }
    let pairs: Vec<(String, String)> = members.iter().map(|m| (m.object.clone(), m.category.clone())).collect();
    let mut split = assign(&pairs, &cfg.split, &previous);
    // Objects no longer in the collection keep their record, so they return to the same split.
    for (o, s) in previous.assignments {
        split.assignments.entry(o).or_insert(s);
    }
    let objects: Vec<ObjectEntry> = members
        .iter()
        .map(|m| ObjectEntry {
            object: m.object.clone(),
            category: m.category.clone(),
            split: split.assignments[&m.object].clone(),
            collection: col.arg.clone(),
            path: m.path.clone(),
        })
        .collect();
    let list = ObjectList { schema_version: rdsr_formats::meta::SCHEMA_VERSION, collection: col.arg.clone(), objects, rejected };
    write_if_changed(&ObjectList::path(out), &json_bytes(&list)?)?;
    write_if_changed(&split_path, &json_bytes(&split)?)?;
    let mut mk = String::from("# Written by `rdsr-prep list`; the object list of the collection for the Makefile.\n");
    mk.push_str("OBJECTS :=");
    for o in &list.objects {
        mk.push_str(" \\\n  ");
        mk.push_str(&o.object);
    }
    mk.push('\n');
    for o in &list.objects {
        let dep = col.dependency(&o.path);
        mk.push_str(&format!("$(OUT)/prep/{}/meta.json: {}\n", o.object, make_escape(&dep.to_string_lossy())));
    }
    write_if_changed(&out.join("objects.mk"), mk.as_bytes())?;
    Ok(list)
}

fn make_escape(s: &str) -> String {
    s.replace(' ', "\\ ").replace('$', "$$").replace('#', "\\#")
}

fn json_bytes<T: serde::Serialize>(v: &T) -> Result<Vec<u8>> {
    let mut b = serde_json::to_vec_pretty(v)?;
    b.push(b'\n');
    Ok(b)
}

/// Writes atomically unless the file already has these bytes (keeps make's timestamps).
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<()> {
    if std::fs::read(path).map(|b| b == bytes).unwrap_or(false) {
        return Ok(());
    }
    write_atomic(path, bytes).map_err(Into::into)
}

fn print_outcomes(stage: &str, outcomes: &[rdsr_formats::stage::Outcome], quiet: bool) {
    if quiet {
        for o in outcomes.iter().filter(|o| o.error.is_none()) {
            println!("{stage} {}: ok ({:.2} s)", o.object, o.seconds);
        }
    }
}

/// Counts of closed, open, non-manifold, multi-component objects and the
/// genus histogram over a set of topologies.
fn topology_stats<'a>(ts: impl Iterator<Item = &'a rdsr_formats::topology::Topology>) -> serde_json::Value {
    let mut genus: BTreeMap<String, usize> = BTreeMap::new();
    let (mut closed, mut open, mut nonmanifold, mut multi) = (0, 0, 0, 0);
    for t in ts {
        if t.closed { closed += 1 } else { open += 1 }
        if !t.edge_manifold { nonmanifold += 1 }
        if t.components > 1 { multi += 1 }
        let g = t.genus.map(|g| g.to_string()).unwrap_or_else(|| "undefined".into());
        *genus.entry(g).or_default() += 1;
    }
    serde_json::json!({
        "closed": closed, "open": open, "non_manifold": nonmanifold,
        "multiple_components": multi, "genus": genus,
    })
}

/// Topology statistics over the prepared objects, as read from their files
/// (`source`) and after cleaning (`cleaned`), for `summary/prep.json`.
fn prep_stats(out: &Path, list: &ObjectList) -> serde_json::Value {
    let metas: Vec<_> = list.objects.iter().filter_map(|o| read_meta(out, &o.object)).collect();
    let warned: Vec<&str> = metas.iter().filter(|m| !m.warnings.is_empty()).map(|m| m.object.as_str()).collect();
    serde_json::json!({
        "source": topology_stats(metas.iter().map(|m| &m.source_topology)),
        "cleaned": topology_stats(metas.iter().map(|m| &m.topology)),
        "with_warnings": warned,
    })
}

/// `rdsr-prep run`: prepares the selected objects, then (unless
/// `--no-summary`) writes `summary/prep.json`. Returns the exit code.
pub fn prep_run(collection: &Path, args: &RunArgs) -> Result<i32> {
    let cfg = PrepConfig::load_or_default(args.config.as_deref())?;
    let t = Instant::now();
    // One object at a time (make): the listing is already there.
    let listed = ObjectList::read(&args.out).ok().filter(|l| l.collection == collection.to_string_lossy());
    let list = match listed {
        Some(l) if !args.objects.is_empty() => l,
        _ => list(collection, &args.out, &cfg)?,
    };
    let col = Collection::open(collection)?;
    let selected = shard_select(&list.select(&args.objects).map_err(anyhow::Error::msg)?, args.shard()?);
    let outcomes = run_objects("prep", &args.out, &selected, args.threads, args.quiet, |o| {
        prep_object(&col, o, &cfg, &args.out, args.force)
    });
    print_outcomes("prep", &outcomes, args.quiet);
    finish("prep", &args.out, &list, &outcomes, t, args)
}

fn finish(
    stage: &str,
    out: &Path,
    list: &ObjectList,
    outcomes: &[rdsr_formats::stage::Outcome],
    t: Instant,
    args: &RunArgs,
) -> Result<i32> {
    if args.no_summary {
        let failed = outcomes.iter().any(|o| o.error.is_some());
        return Ok(if failed && !args.keep_going { 1 } else { 0 });
    }
    summary(stage, out, list, outcomes, t.elapsed().as_secs_f64(), args.keep_going)
}

/// Writes and prints the summary of `stage` from what is on disk.
pub fn summary(
    stage: &str,
    out: &Path,
    list: &ObjectList,
    outcomes: &[rdsr_formats::stage::Outcome],
    wall_s: f64,
    keep_going: bool,
) -> Result<i32> {
    let s = match stage {
        "prep" => summarise(stage, out, list, outcomes, wall_s, prep_stats(out, list), |o| meta_path(out, &o.object).is_file()),
        _ => summarise(stage, out, list, outcomes, wall_s, serde_json::json!({}), |o| views_path(out, &o.object).is_file()),
    };
    Ok(report(out, &s, keep_going)?)
}

/// `rdsr-views run`: the PCA views of the selected prepared objects.
pub fn views_run(args: &RunArgs) -> Result<i32> {
    let cfg = PrepConfig::load_or_default(args.config.as_deref())?;
    let t = Instant::now();
    let list = ObjectList::read(&args.out).map_err(anyhow::Error::msg)?;
    let selected = shard_select(&list.select(&args.objects).map_err(anyhow::Error::msg)?, args.shard()?);
    let outcomes = run_objects("views", &args.out, &selected, args.threads, args.quiet, |o| views_object(o, &cfg, &args.out));
    print_outcomes("views", &outcomes, args.quiet);
    // Only objects that prep completed count for the views summary's "objects".
    finish("views", &args.out, &list, &outcomes, t, args)
}

/// Writes `value` as JSON to `path` (re-exported for the binaries).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_json_atomic(path, value).map_err(Into::into)
}

/// `rdsr-prep smooth`: one mesh file through a smoothing level (cleaned,
/// not normalised), written by extension; returns the median filter time.
pub fn smooth_file(mesh: &Path, out: &Path, level: u32, cfg: &PrepConfig, repeat: usize) -> Result<f64> {
    let params = match level {
        1 => &cfg.level1,
        2 => &cfg.level2,
        _ => bail!("--level must be 1 or 2"),
    };
    let name = mesh.display().to_string();
    let raw = rdsr_formats::io::read_mesh(mesh)?;
    let (m, _) = rdsr_formats::clean::clean(&raw, &name)?;
    let mut times = Vec::new();
    let mut result = m.clone();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        result = crate::bilateral::bilateral_filter(&m, params);
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    rdsr_formats::io::write_mesh(out, &result)?;
    Ok(times[times.len() / 2])
}
