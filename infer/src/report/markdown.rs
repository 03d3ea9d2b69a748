//! `report.md`: the overall and per-category means and medians, the
//! four-legs figures beside the paper's Table 3, and the failures.

use super::tables::{fmt_value, metrics, Tables, PAPER_CATEGORY, PAPER_DEPTH_ERROR, PAPER_NORMAL_DEG};
use crate::eval::{EvalArgs, EvalOutcome};
use std::fmt::Write as _;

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
    match outcome.refine_steps {
        0 => writeln!(s, "* Test-time refinement: none.").unwrap(),
        _ => writeln!(s, "* Test-time refinement: {}.", outcome.refinement).unwrap(),
    }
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
        if args.save_meshes {
            ", `meshes/<key>.obj` (and `<key>.gt.obj`, the ground truth in the same frame)"
        } else {
            ""
        }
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
