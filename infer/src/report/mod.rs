//! What `rdsr-eval` writes into `--out`, every file atomically:
//!
//! * `samples.csv`: one row per evaluated sample (identity and every metric);
//! * `failed.csv`: one row per sample (or unreadable shard) that failed, with the error;
//! * `report.md`: overall and per-category means and medians, the four-legs
//!   figures beside the paper's Table 3, the failures;
//! * `eval.json`: the same tables for programs;
//! * `plot_<metric>.png`: a bar per category (mean) with its median;
//! * `gallery.png`: the best, median and worst samples by normal distance.
//!
//! None of them holds a time, so they have the same bytes for any thread count.
//!
//! The parts: the numbers and CSV files ([`tables`]), `report.md`
//! ([`markdown`]), the bar charts ([`plots`], plotters) and the gallery
//! ([`gallery`]).

pub mod gallery;
pub mod markdown;
pub mod plots;
pub mod tables;

pub use gallery::{gallery, sketch_panel, vertex_distances, GALLERY_SCALE};
pub use markdown::report_md;
pub use plots::{bar_plot, nice_ceil, nice_ceil_fine, PLOT_H, PLOT_W};
pub use tables::{
    failed_csv, metrics, samples_csv, stat, tables, Metric, Stat, Tables, PAPER_CATEGORY, PAPER_DEPTH_ERROR,
    PAPER_NORMAL_DEG,
};

use crate::eval::{EvalArgs, EvalOutcome};
use anyhow::{anyhow, Result};
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::picture::Draw as _;

/// Writes every output of an evaluation into `args.out`.
pub fn write_outputs(args: &EvalArgs, outcome: &EvalOutcome) -> Result<()> {
    let out = &args.out;
    std::fs::create_dir_all(out)?;
    let t = tables(&outcome.results);
    write_atomic(&out.join("samples.csv"), samples_csv(&outcome.results).as_bytes())?;
    write_atomic(&out.join("failed.csv"), failed_csv(&outcome.failed).as_bytes())?;
    write_atomic(&out.join("report.md"), report_md(args, outcome, &t).as_bytes())?;
    let json = serde_json::json!({
        "method": args.method.name(),
        "shards": args.shards,
        "split": args.split,
        "categories": args.categories,
        "levels": args.levels,
        "every": args.every,
        "limit": args.limit,
        "points": args.points,
        "samples": outcome.results.len(),
        "failed": outcome.failed,
        "tables": t.iter().map(|(g, n, st)| serde_json::json!({"group": g, "samples": n, "metrics": st})).collect::<Vec<_>>(),
        "paper_fourleg": {"depth_error": PAPER_DEPTH_ERROR, "normal_distance_deg": PAPER_NORMAL_DEG},
    });
    write_json_atomic(&out.join("eval.json"), &json)?;
    let subtitle = format!("{} on split {}: {} samples", args.method.name(), args.split, outcome.results.len());
    if !outcome.results.is_empty() {
        for m in metrics() {
            let png = bar_plot(&m, &t, &subtitle).map_err(|e| anyhow!("{}: {e}", out.display()))?;
            write_atomic(&out.join(format!("plot_{}.png", m.id)), &png)?;
        }
    }
    if !outcome.gallery.is_empty() {
        write_atomic(&out.join("gallery.png"), &gallery(&outcome.gallery, args.method.name()).png())?;
    }
    Ok(())
}
