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

use crate::eval::{EvalArgs, EvalOutcome, Failed, SampleResult, VIEW_NAMES};
use crate::shading::{colour_map, shade, Rgb};
use anyhow::Result;
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use rdsr_formats::font::{text_width, GLYPH_H};
use rdsr_formats::Mesh;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The paper's Table 3, full architecture, four-legs: depth map error.
pub const PAPER_DEPTH_ERROR: f64 = 0.014;
/// The paper's Table 3, full architecture, four-legs: normal distance, degrees.
pub const PAPER_NORMAL_DEG: f64 = 8.7;
/// The category the paper's figures are for.
pub const PAPER_CATEGORY: &str = "fourleg";

/// A metric of the tables and plots.
pub struct Metric {
    /// Column and file name.
    pub id: &'static str,
    /// Heading (the 5x7 font's characters only).
    pub title: &'static str,
    pub higher_is_better: bool,
    /// Values are in [0, 1].
    pub unit_range: bool,
    pub get: fn(&SampleResult) -> f64,
    /// Digits after the point in the tables (`None`: scientific, 3 digits).
    pub digits: Option<usize>,
    /// The paper's four-legs figure.
    pub paper: Option<f64>,
}

/// The metrics of the tables and plots, in order.
pub fn metrics() -> Vec<Metric> {
    let m = |id, title, higher_is_better, unit_range, get: fn(&SampleResult) -> f64, digits, paper| Metric {
        id,
        title,
        higher_is_better,
        unit_range,
        get,
        digits,
        paper,
    };
    vec![
        m("depth_error", "depth map error", false, false, |r| r.depth_error, Some(4), Some(PAPER_DEPTH_ERROR)),
        m("mask_iou", "front mask iou", true, true, |r| r.mask_iou, Some(3), None),
        m(
            "normal_distance_deg",
            "normal distance (deg)",
            false,
            false,
            |r| r.normal_distance_deg,
            Some(2),
            Some(PAPER_NORMAL_DEG),
        ),
        m("chamfer_l2", "chamfer-l2", false, false, |r| r.chamfer_l2, None, None),
        m("fscore_0.01", "f-score at 0.01", true, true, |r| r.fscore_01, Some(3), None),
        m("fscore_0.02", "f-score at 0.02", true, true, |r| r.fscore_02, Some(3), None),
        m("iou_front", "six-view iou: front", true, true, |r| r.iou[0], Some(3), None),
        m("iou_mean", "six-view iou: mean", true, true, |r| r.iou_mean, Some(3), None),
    ]
}

/// Mean and median of the finite values, with how many there were and how many were not.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stat {
    pub n: usize,
    pub non_finite: usize,
    pub mean: f64,
    pub median: f64,
}

pub fn stat(values: impl Iterator<Item = f64>) -> Stat {
    let all: Vec<f64> = values.collect();
    let mut v: Vec<f64> = all.iter().copied().filter(|x| x.is_finite()).collect();
    let non_finite = all.len() - v.len();
    let n = v.len();
    if n == 0 {
        return Stat { n, non_finite, mean: f64::NAN, median: f64::NAN };
    }
    // Sum in sorted order, so the mean does not depend on anything but the values.
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / n as f64;
    let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    Stat { n, non_finite, mean, median }
}

/// Per group ("all" first, then the categories in order), per metric id, its [`Stat`].
pub type Tables = Vec<(String, usize, BTreeMap<String, Stat>)>;

pub fn tables(results: &[SampleResult]) -> Tables {
    let ms = metrics();
    let mut cats: Vec<&str> = results.iter().map(|r| r.category.as_str()).collect();
    cats.sort();
    cats.dedup();
    let group = |name: &str, rs: Vec<&SampleResult>| {
        let stats = ms.iter().map(|m| (m.id.to_string(), stat(rs.iter().map(|r| (m.get)(r))))).collect();
        (name.to_string(), rs.len(), stats)
    };
    let mut t = vec![group("all", results.iter().collect())];
    for c in cats {
        t.push(group(c, results.iter().filter(|r| r.category == c).collect()));
    }
    t
}

fn fmt_value(v: f64, digits: Option<usize>) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    match digits {
        Some(d) => format!("{v:.d$}"),
        None => format!("{v:.3e}"),
    }
}

/// `samples.csv`.
pub fn samples_csv(results: &[SampleResult]) -> String {
    let mut s = String::from(
        "key,object,category,level,view,depth_error,depth_pixels,mask_iou,normal_distance_deg,chamfer_l2,fscore_0.01,fscore_0.02",
    );
    for v in VIEW_NAMES {
        write!(s, ",iou_{v}").unwrap();
    }
    s.push_str(",iou_mean,gt_check_iou,pred_vertices,pred_faces\n");
    for r in results {
        write!(
            s,
            "{},{},{},{},{},{:.6},{},{:.6},{:.4},{:.6e},{:.6},{:.6}",
            r.key,
            r.object,
            r.category,
            r.level,
            r.view,
            r.depth_error,
            r.depth_pixels,
            r.mask_iou,
            r.normal_distance_deg,
            r.chamfer_l2,
            r.fscore_01,
            r.fscore_02
        )
        .unwrap();
        for v in r.iou {
            write!(s, ",{v:.6}").unwrap();
        }
        writeln!(s, ",{:.6},{:.6},{},{}", r.iou_mean, r.gt_check_iou, r.pred_vertices, r.pred_faces).unwrap();
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_string()
    }
}

/// `failed.csv`.
pub fn failed_csv(failed: &[Failed]) -> String {
    let mut s = String::from("key,error\n");
    for f in failed {
        writeln!(s, "{},{}", csv_field(&f.key), csv_field(&f.error)).unwrap();
    }
    s
}

/// `report.md`.
pub fn report_md(args: &EvalArgs, outcome: &EvalOutcome, t: &Tables) -> String {
    let ms = metrics();
    let res = &outcome.results;
    let mut objects: Vec<&str> = res.iter().map(|r| r.object.as_str()).collect();
    objects.sort();
    objects.dedup();
    let mut s = String::new();
    writeln!(s, "# rdsr-eval: `{}` on the `{}` split\n", args.method.name(), args.split).unwrap();
    writeln!(s, "* Method: `{}`, {}.", args.method.name(), args.method.describe()).unwrap();
    writeln!(
        s,
        "* Data: `{}`, split `{}`: **{} samples** evaluated ({} objects, {} categories), {} failed.",
        args.shards.display(),
        args.split,
        res.len(),
        objects.len(),
        t.len().saturating_sub(1),
        outcome.failed.len()
    )
    .unwrap();
    let mut sel = Vec::new();
    if !args.categories.is_empty() {
        sel.push(format!("categories {}", args.categories.join(", ")));
    }
    if !args.levels.is_empty() {
        sel.push(format!("levels {}", args.levels.iter().map(|l| l.to_string()).collect::<Vec<_>>().join(", ")));
    }
    if args.every > 1 {
        sel.push(format!("every {}th sample of each shard", args.every));
    }
    if let Some(n) = args.limit {
        sel.push(format!("the first {n} samples"));
    }
    writeln!(
        s,
        "* Selection: {}.",
        if sel.is_empty() { "every sample of the split".to_string() } else { sel.join("; ") }
    )
    .unwrap();
    writeln!(
        s,
        "* Mesh metrics on {} area-uniform points per surface (seed 0); F-score at 0.01 and 0.02 of the unit radius.",
        args.points
    )
    .unwrap();
    let gt_min = res.iter().map(|r| r.gt_check_iou).fold(f64::INFINITY, f64::min);
    if gt_min.is_finite() {
        writeln!(
            s,
            "* Check: the ground truth's six silhouettes rendered in the front frame against the shards' sil0..5: smallest IoU {gt_min:.4}."
        )
        .unwrap();
    }
    let depth_nan: usize = res.iter().filter(|r| !r.depth_error.is_finite()).count();
    if depth_nan > 0 {
        writeln!(
            s,
            "* {depth_nan} samples have no pixel inside both front masks: no depth error (left out of its mean)."
        )
        .unwrap();
    }
    s.push('\n');

    // Overall.
    writeln!(s, "## Overall\n").unwrap();
    writeln!(s, "| metric | mean | median | better |").unwrap();
    writeln!(s, "|---|---:|---:|---|").unwrap();
    if let Some((_, _, all)) = t.first() {
        for m in &ms {
            let st = all[m.id];
            writeln!(
                s,
                "| {} | {} | {} | {} |",
                m.title,
                fmt_value(st.mean, m.digits),
                fmt_value(st.median, m.digits),
                if m.higher_is_better { "higher" } else { "lower" }
            )
            .unwrap();
        }
    }
    s.push('\n');

    // Per category.
    for (which, pick) in [("mean", true), ("median", false)] {
        writeln!(s, "## Per category ({which})\n").unwrap();
        write!(s, "| category | samples |").unwrap();
        for m in &ms {
            write!(s, " {} |", m.title).unwrap();
        }
        s.push('\n');
        write!(s, "|---|---:|").unwrap();
        for _ in &ms {
            write!(s, "---:|").unwrap();
        }
        s.push('\n');
        for (name, n, stats) in t.iter().skip(1).chain(t.first()) {
            write!(s, "| {name} | {n} |").unwrap();
            for m in &ms {
                let st = stats[m.id];
                write!(s, " {} |", fmt_value(if pick { st.mean } else { st.median }, m.digits)).unwrap();
            }
            s.push('\n');
        }
        s.push('\n');
    }

    // The paper.
    writeln!(s, "## Four-legs against the paper (Table 3, full architecture)\n").unwrap();
    match t.iter().find(|g| g.0 == PAPER_CATEGORY) {
        Some((_, n, stats)) => {
            let (d, a) = (stats["depth_error"], stats["normal_distance_deg"]);
            writeln!(s, "| | samples | depth map error | normal distance (deg) |").unwrap();
            writeln!(s, "|---|---:|---:|---:|").unwrap();
            writeln!(
                s,
                "| paper, full architecture (four-legs test set) | 240 | {PAPER_DEPTH_ERROR} | {PAPER_NORMAL_DEG} |"
            )
            .unwrap();
            writeln!(s, "| ours, `{}`, mean | {n} | {:.4} | {:.2} |", args.method.name(), d.mean, a.mean).unwrap();
            writeln!(s, "| ours, `{}`, median | {n} | {:.4} | {:.2} |", args.method.name(), d.median, a.median)
                .unwrap();
            s.push('\n');
            writeln!(
                s,
                "Our depth is the camera-space distance along the view axis in the dataset's units (the object \
                 normalised to the unit sphere, times its view scale 0.8, 1.0 or 1.2); DESIGN.md does not say how the \
                 paper scaled its depth maps, so the depth figures may be in different units."
            )
            .unwrap();
        }
        None => writeln!(s, "No four-legs (`{PAPER_CATEGORY}`) samples in this selection.").unwrap(),
    }
    s.push('\n');

    writeln!(s, "## Definitions\n").unwrap();
    writeln!(
        s,
        "* **depth map error**: both front depth maps rendered by the same z-buffer (npr's, at the sample's \
         front camera); over the pixels inside both masks, each map minus its mean there, then the mean absolute \
         difference. **front mask iou**: IoU of the two z-buffer masks. Read the two together: the depth \
         error sees only the pixels both masks cover, so a prediction that covers only the middle of the \
         object (the sphere baseline, mask IoU about 0.4) is compared only there, where the object is \
         flattest, and can score a lower depth error than one that matches the whole silhouette.\n\
         * **normal distance**: mean angle between the shading normal at each sampled point and at its closest \
         point on the other surface, both directions averaged (degrees).\n\
         * **chamfer-l2**: mean squared closest-point distance, prediction to ground truth plus ground truth \
         to prediction. **f-score at tau**: harmonic mean of the shares of points within tau of the other surface.\n\
         * **six-view iou**: hard silhouettes of both meshes in the front frame's six cameras (front, back, \
         left, right, top, bottom; raster, every face); the front view and the mean of the six are tabled, \
         every view is in `samples.csv`."
    )
    .unwrap();
    s.push('\n');
    writeln!(s, "## Files\n").unwrap();
    writeln!(
        s,
        "`samples.csv` (one row per sample), `failed.csv`, `eval.json`, `plot_<metric>.png` (mean per \
         category as bars, median as a black tick), `gallery.png` (best, median and worst by normal distance){}.",
        if args.save_meshes { ", `meshes/<key>.obj`" } else { "" }
    )
    .unwrap();
    if !outcome.failed.is_empty() {
        writeln!(s, "\n## Failed\n").unwrap();
        writeln!(s, "| sample | error |").unwrap();
        writeln!(s, "|---|---|").unwrap();
        for f in &outcome.failed {
            writeln!(s, "| {} | {} |", f.key, f.error.replace('|', "/").replace('\n', " ")).unwrap();
        }
    }
    s
}

// --- pictures -----------------------------------------------------------------

const INK: [u8; 3] = [40, 40, 40];
const GRID: [u8; 3] = [225, 225, 225];
const BAR: [u8; 3] = [70, 120, 190];
const BAR_ALL: [u8; 3] = [120, 120, 120];
const PAPER: [u8; 3] = [210, 60, 30];

fn line(img: &mut Rgb, a: (i64, i64), b: (i64, i64), c: [u8; 3], dashed: bool) {
    rdsr_formats::draw::line_pixels(a, b, |x, y, k| {
        if x >= 0 && y >= 0 && (!dashed || k % 8 < 5) {
            img.set(x as usize, y as usize, c);
        }
    });
}

/// The smallest of 1, 2, 2.5, 5 times a power of ten at or above `v`.
pub fn nice_ceil(v: f64) -> f64 {
    if !(v > 0.0) || !v.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m * p >= v * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten at or above `v`.
pub fn nice_ceil_fine(v: f64) -> f64 {
    if !(v > 0.0) || !v.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    for m in [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0] {
        if m * p >= v * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// A number for an axis: no trailing zeros after the point.
fn fmt_axis(v: f64) -> String {
    let s = fmt_axis_raw(v);
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_axis_raw(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else if v.abs() >= 0.001 {
        format!("{v:.4}")
    } else {
        format!("{v:.1e}")
    }
}

pub const PLOT_W: usize = 640;
pub const PLOT_H: usize = 360;

/// A bar per group of `t` (categories, then "all"): the mean, with the median as a tick.
pub fn bar_plot(m: &Metric, t: &Tables, subtitle: &str) -> Rgb {
    let (left, right, top, bottom) = (70usize, 20usize, 50usize, 50usize);
    let mut img = Rgb::new(PLOT_W, PLOT_H, [255, 255, 255]);
    let groups: Vec<&(String, usize, BTreeMap<String, Stat>)> = t.iter().skip(1).chain(t.first()).collect();
    let vals: Vec<Stat> = groups.iter().map(|g| g.2[m.id]).collect();
    let hi = if m.unit_range {
        1.0
    } else {
        let top_v =
            vals.iter().flat_map(|s| [s.mean, s.median]).chain(m.paper).filter(|v| v.is_finite()).fold(0.0, f64::max);
        nice_ceil(top_v * 1.05)
    };
    let (pw, ph) = ((PLOT_W - left - right) as f64, (PLOT_H - top - bottom) as f64);
    let py = |v: f64| (top as f64 + (1.0 - (v / hi).clamp(0.0, 1.0)) * ph).round() as i64;
    for k in 0..=4 {
        let v = hi * k as f64 / 4.0;
        let y = py(v);
        line(&mut img, (left as i64, y), ((PLOT_W - right) as i64, y), GRID, false);
        let label = fmt_axis(v);
        img.text(left.saturating_sub(6 + text_width(&label, 1)), (y - 3).max(0) as usize, &label, INK, 1);
    }
    let n = groups.len().max(1);
    let slot = pw / n as f64;
    let bw = (slot * 0.6).max(2.0);
    for (i, (g, st)) in groups.iter().zip(&vals).enumerate() {
        let cx = left as f64 + slot * (i as f64 + 0.5);
        let x0 = (cx - bw / 2.0).round() as usize;
        let colour = if g.0 == "all" { BAR_ALL } else { BAR };
        if st.mean.is_finite() {
            let y = py(st.mean) as usize;
            img.fill_rect(x0, y, bw.round() as usize, (PLOT_H - bottom).saturating_sub(y), colour);
            let label = fmt_axis(st.mean);
            img.text((cx as usize).saturating_sub(text_width(&label, 1) / 2), y.saturating_sub(10), &label, INK, 1);
        }
        if st.median.is_finite() {
            let y = py(st.median);
            for d in 0..2 {
                line(&mut img, (x0 as i64 - 3, y + d), ((x0 as f64 + bw) as i64 + 3, y + d), INK, false);
            }
        }
        let name = format!("{} ({})", g.0, g.1);
        img.text((cx as usize).saturating_sub(text_width(&name, 1) / 2), PLOT_H - bottom + 8, &name, INK, 1);
    }
    if let Some(p) = m.paper {
        let y = py(p);
        line(&mut img, (left as i64, y), ((PLOT_W - right) as i64, y), PAPER, true);
        let label = format!("paper: four-legs (full) {}", fmt_axis(p));
        img.text(PLOT_W - right - text_width(&label, 1), (y - 12).max(0) as usize, &label, PAPER, 1);
    }
    line(&mut img, (left as i64, top as i64), (left as i64, (PLOT_H - bottom) as i64), INK, false);
    line(
        &mut img,
        (left as i64, (PLOT_H - bottom) as i64),
        ((PLOT_W - right) as i64, (PLOT_H - bottom) as i64),
        INK,
        false,
    );
    let better = if m.higher_is_better { "higher is better" } else { "lower is better" };
    img.text(left, 10, &format!("{} by category ({better})", m.title), INK, 2);
    img.text(left, 30, subtitle, INK, 1);
    img.text(left, PLOT_H - 18, "bar: mean. tick: median. (samples)", INK, 1);
    img
}

/// One row of the gallery.
#[derive(Debug, Clone)]
pub struct GalleryRow {
    /// "best", "median" or "worst".
    pub role: &'static str,
    pub result: SampleResult,
    /// The input sketch (255 on lines), or the mask when the sample has none; row-major.
    pub sketch: Vec<u8>,
    pub mask: Vec<u8>,
    pub width: usize,
    pub height: usize,
    pub pred: Mesh,
    pub gt: Mesh,
}

/// Per-vertex distance of `from` to the surface of `to`.
pub fn vertex_distances(from: &Mesh, to: &Mesh) -> Vec<f64> {
    let cp = rdsr_formats::measure::closest::ClosestPoints::new(to);
    from.positions.iter().map(|&p| cp.query(p).map(|c| c.distance).unwrap_or(f64::NAN)).collect()
}

/// The colour scale of the gallery: the 90th percentile of the distances shown, rounded up by [`nice_ceil_fine`].
fn gallery_scale(d: &[&[f64]]) -> f64 {
    let mut all: Vec<f64> = d.iter().flat_map(|x| x.iter().copied()).filter(|v| v.is_finite()).collect();
    if all.is_empty() {
        return 0.1;
    }
    all.sort_by(f64::total_cmp);
    nice_ceil_fine(all[((all.len() - 1) as f64 * 0.9) as usize].max(1e-4))
}

/// The sketch panel: lines black on white, the silhouette tinted.
pub fn sketch_panel(sketch: &[u8], mask: &[u8], w: usize, h: usize) -> Rgb {
    let mut img = Rgb::new(w, h, [255, 255, 255]);
    for k in 0..w * h {
        let c = if sketch[k] > 127 {
            [0, 0, 0]
        } else if mask[k] > 127 {
            [215, 228, 245]
        } else {
            [255, 255, 255]
        };
        img.set(k % w, k / w, c);
    }
    img
}

pub const GALLERY_SCALE: usize = 2;

/// `gallery.png`: per row sketch | prediction | ground truth, the meshes
/// shaded from the front and coloured by each vertex's distance to the
/// other surface, one colour bar for all.
pub fn gallery(rows: &[GalleryRow], method: &str) -> Rgb {
    let s = GALLERY_SCALE;
    let panel = 128 * s;
    let (margin, gap, head, label_h, bar_w) = (12usize, 10usize, 40usize, 16usize, 16usize);
    let cols = 3;
    let width = margin + cols * (panel + gap) + bar_w + 70;
    let height = head + rows.len().max(1) * (label_h + panel + gap) + margin;
    let mut img = Rgb::new(width, height, [255, 255, 255]);
    let dist: Vec<(Vec<f64>, Vec<f64>)> =
        rows.iter().map(|r| (vertex_distances(&r.pred, &r.gt), vertex_distances(&r.gt, &r.pred))).collect();
    let refs: Vec<&[f64]> = dist.iter().flat_map(|(a, b)| [a.as_slice(), b.as_slice()]).collect();
    let scale = gallery_scale(&refs);
    img.text(margin, 8, &format!("{method}: best / median / worst by normal distance"), INK, 2);
    let titles = ["sketch and mask", "prediction (distance to gt)", "ground truth (distance to prediction)"];
    for (c, t) in titles.iter().enumerate() {
        img.text(margin + c * (panel + gap), head - 12, t, INK, 1);
    }
    let front = crate::front::camera();
    let colours = |d: &[f64]| -> Vec<[f64; 3]> { d.iter().map(|&v| colour_map(v / scale)).collect() };
    for (i, r) in rows.iter().enumerate() {
        let y = head + i * (label_h + panel + gap);
        let label = format!(
            "{}: {}  normal {:.2} deg  depth {:.4}  six-view iou {:.3}",
            r.role, r.result.key, r.result.normal_distance_deg, r.result.depth_error, r.result.iou_mean
        );
        img.text(margin, y + 3, &label, INK, 1);
        let y = y + label_h;
        img.blit(&sketch_panel(&r.sketch, &r.mask, r.width, r.height), margin, y, s);
        let (dp, dg) = &dist[i];
        img.blit(&shade(&r.pred, &front, Some(&colours(dp))), margin + panel + gap, y, s);
        img.blit(&shade(&r.gt, &front, Some(&colours(dg))), margin + 2 * (panel + gap), y, s);
    }
    // Colour bar.
    let bx = margin + cols * (panel + gap);
    let (by0, by1) = (head + label_h, height - margin - gap);
    for y in by0..by1 {
        let t = 1.0 - (y - by0) as f64 / (by1 - by0 - 1).max(1) as f64;
        let c = colour_map(t).map(|v| (v * 255.0).round() as u8);
        img.fill_rect(bx, y, bar_w, 1, c);
    }
    for k in 0..=4 {
        let v = scale * k as f64 / 4.0;
        let y = by1 - 1 - ((by1 - by0 - 1) as f64 * k as f64 / 4.0).round() as usize;
        img.fill_rect(bx + bar_w, y, 4, 1, INK);
        img.text(bx + bar_w + 6, y.saturating_sub(GLYPH_H / 2), &fmt_axis(v), INK, 1);
    }
    img.text(bx, by0 - 12, "distance", INK, 1);
    img
}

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
            write_atomic(&out.join(format!("plot_{}.png", m.id)), &bar_plot(&m, &t, &subtitle).png())?;
        }
    }
    if !outcome.gallery.is_empty() {
        write_atomic(&out.join("gallery.png"), &gallery(&outcome.gallery, args.method.name()).png())?;
    }
    Ok(())
}
