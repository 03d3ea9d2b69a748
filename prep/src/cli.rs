//! Command-line front ends of `rdsr-prep` and `rdsr-views` (the binaries
//! are thin `main`s over these functions, which tests call directly).

use crate::collection::Collection;
use crate::config::PrepConfig;
use crate::object::{meta_path, prep_object, read_meta, views_object, views_path};
use crate::split::{assign, SplitFile};
use anyhow::{bail, Context, Result};
use rdsr_formats::atomic::write_atomic;
use rdsr_formats::stage::{finish, run_listed, run_selected, ObjectEntry, ObjectList, RunArgs, StageDef};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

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
    let list = ObjectList {
        schema_version: rdsr_formats::meta::SCHEMA_VERSION,
        collection: col.arg.clone(),
        objects,
        rejected,
    };
    write_if_changed(&ObjectList::path(out), &json_bytes(&list)?)?;
    write_if_changed(&split_path, &json_bytes(&split)?)?;
    let mut mk = String::from("# Written by `rdsr-prep list`; the object list of the collection for the Makefile.\n");
    mk.push_str("OBJECTS :=");
    for o in &list.objects {
        mk.push_str(" \\\n  ");
        mk.push_str(&o.object);
    }
    mk.push('\n');
    mk.push_str("SHARDS :=");
    for o in &list.objects {
        mk.push_str(&format!(" \\\n  $(OUT)/shards/{}/{}.tar", o.split, o.object));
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

/// Counts of closed, open, non-manifold, multi-component objects and the
/// genus histogram over a set of topologies.
fn topology_stats<'a>(ts: impl Iterator<Item = &'a rdsr_formats::topology::Topology>) -> serde_json::Value {
    let mut genus: BTreeMap<String, usize> = BTreeMap::new();
    let (mut closed, mut open, mut nonmanifold, mut multi) = (0, 0, 0, 0);
    for t in ts {
        if t.closed {
            closed += 1
        } else {
            open += 1
        }
        if !t.edge_manifold {
            nonmanifold += 1
        }
        if t.components > 1 {
            multi += 1
        }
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
    let outcomes = run_selected("prep", args, &list, |o| prep_object(&col, o, &cfg, &args.out, args.force))
        .map_err(anyhow::Error::from)?;
    Ok(finish(&prep_stage(&args.out), args, &list, &outcomes, t)?)
}

/// `rdsr-views run`: the PCA views of the selected prepared objects.
pub fn views_run(args: &RunArgs) -> Result<i32> {
    let cfg = PrepConfig::load_or_default(args.config.as_deref())?;
    run_listed(&views_stage(&args.out), args, |o| views_object(o, &cfg, &args.out)).map_err(anyhow::Error::from)
}

/// The prep stage's summary rules: done when `meta.json` exists; topology statistics.
pub fn prep_stage(out: &Path) -> StageDef<'_> {
    StageDef {
        name: "prep",
        out,
        done: Box::new(move |o| meta_path(out, &o.object).is_file()),
        stats: Box::new(move |list| prep_stats(out, list)),
    }
}

/// The views stage's summary rules: done when `views/<object>.json` exists.
pub fn views_stage(out: &Path) -> StageDef<'_> {
    StageDef {
        name: "views",
        out,
        done: Box::new(move |o| views_path(out, &o.object).is_file()),
        stats: Box::new(|_| serde_json::json!({})),
    }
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
