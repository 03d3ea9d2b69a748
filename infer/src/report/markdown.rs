//! `report.md`: the overall and per-category means and medians, the
//! four-legs figures beside the paper's Table 3, and the failures.

use super::tables::{fmt_value, metrics, Tables, PAPER_CATEGORY, PAPER_DEPTH_ERROR, PAPER_NORMAL_DEG};
use crate::eval::{EvalArgs, EvalOutcome};
use std::fmt::Write as _;

/// `report.md`, section by section.
pub fn report_md(args: &EvalArgs, outcome: &EvalOutcome, t: &Tables) -> String {
    let mut s = String::new();
    header(&mut s, args, outcome, t);
    overall(&mut s, t);
    for (which, pick) in [("mean", true), ("median", false)] {
        per_category(&mut s, t, which, pick);
    }
    paper(&mut s, args, t);
    definitions(&mut s);
    files(&mut s, args);
    failed(&mut s, outcome);
    s
}

/// A markdown table: the header, the alignment row (`right[k]`: the column
/// is right-aligned) and the rows; an empty cell is one space.
fn table<S: AsRef<str>>(s: &mut String, head: &[&str], right: &[bool], rows: &[Vec<S>]) {
    let line = |s: &mut String, cells: &mut dyn Iterator<Item = &str>| {
        s.push('|');
        for c in cells {
            match c.is_empty() {
                true => s.push_str(" |"),
                false => write!(s, " {c} |").unwrap(),
            }
        }
        s.push('\n');
    };
    line(s, &mut head.iter().copied());
    s.push('|');
    for &r in right {
        s.push_str(if r { "---:|" } else { "---|" });
    }
    s.push('\n');
    for row in rows {
        line(s, &mut row.iter().map(|c| c.as_ref()));
    }
}

/// The title and what was evaluated, how, and the checks.
fn header(s: &mut String, args: &EvalArgs, outcome: &EvalOutcome, t: &Tables) {
    let res = &outcome.results;
    let mut objects: Vec<&str> = res.iter().map(|r| r.object.as_str()).collect();
    objects.sort();
    objects.dedup();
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
    writeln!(s, "* Selection: {}.", selection(args)).unwrap();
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
}

/// The samples `--categories`, `--levels`, `--every` and `--limit` chose, in words.
fn selection(args: &EvalArgs) -> String {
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
    if sel.is_empty() {
        "every sample of the split".to_string()
    } else {
        sel.join("; ")
    }
}

/// Every metric's mean and median over all samples.
fn overall(s: &mut String, t: &Tables) {
    writeln!(s, "## Overall\n").unwrap();
    let rows: Vec<Vec<String>> = match t.first() {
        Some((_, _, all)) => metrics()
            .iter()
            .map(|m| {
                let st = all[m.id];
                let better = if m.higher_is_better { "higher" } else { "lower" };
                vec![m.title.to_string(), fmt_value(st.mean, m.digits), fmt_value(st.median, m.digits), better.into()]
            })
            .collect(),
        None => Vec::new(),
    };
    table(s, &["metric", "mean", "median", "better"], &[false, true, true, false], &rows);
    s.push('\n');
}

/// One row per category (then all) of every metric's mean (`pick`) or median.
fn per_category(s: &mut String, t: &Tables, which: &str, pick: bool) {
    let ms = metrics();
    writeln!(s, "## Per category ({which})\n").unwrap();
    let head: Vec<&str> = ["category", "samples"].into_iter().chain(ms.iter().map(|m| m.title)).collect();
    let right: Vec<bool> = head.iter().enumerate().map(|(k, _)| k > 0).collect();
    let rows: Vec<Vec<String>> = t
        .iter()
        .skip(1)
        .chain(t.first())
        .map(|(name, n, stats)| {
            let values = ms.iter().map(|m| {
                let st = stats[m.id];
                fmt_value(if pick { st.mean } else { st.median }, m.digits)
            });
            [name.to_string(), n.to_string()].into_iter().chain(values).collect()
        })
        .collect();
    table(s, &head, &right, &rows);
    s.push('\n');
}

/// The four-legs figures beside the paper's Table 3.
fn paper(s: &mut String, args: &EvalArgs, t: &Tables) {
    writeln!(s, "## Four-legs against the paper (Table 3, full architecture)\n").unwrap();
    match t.iter().find(|g| g.0 == PAPER_CATEGORY) {
        Some((_, n, stats)) => {
            let (d, a) = (stats["depth_error"], stats["normal_distance_deg"]);
            let m = args.method.name();
            let rows = [
                vec![
                    "paper, full architecture (four-legs test set)".to_string(),
                    "240".into(),
                    PAPER_DEPTH_ERROR.to_string(),
                    PAPER_NORMAL_DEG.to_string(),
                ],
                vec![format!("ours, `{m}`, mean"), n.to_string(), format!("{:.4}", d.mean), format!("{:.2}", a.mean)],
                vec![
                    format!("ours, `{m}`, median"),
                    n.to_string(),
                    format!("{:.4}", d.median),
                    format!("{:.2}", a.median),
                ],
            ];
            let head = ["", "samples", "depth map error", "normal distance (deg)"];
            table(s, &head, &[false, true, true, true], &rows);
            s.push('\n');
            writeln!(
                s,
                "Our depth is the camera-space distance along the view axis in the dataset's units (the object \
                 normalised to the unit sphere, times its view scale 0.8, 1.0 or 1.2); the paper does not say how \
                 it scaled its depth maps, so the depth figures may be in different units."
            )
            .unwrap();
        }
        None => writeln!(s, "No four-legs (`{PAPER_CATEGORY}`) samples in this selection.").unwrap(),
    }
    s.push('\n');
}

/// What each metric is.
fn definitions(s: &mut String) {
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
}

/// The files beside `report.md`.
fn files(s: &mut String, args: &EvalArgs) {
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
}

/// The samples that failed, with their errors.
fn failed(s: &mut String, outcome: &EvalOutcome) {
    if !outcome.failed.is_empty() {
        writeln!(s, "\n## Failed\n").unwrap();
        let rows: Vec<Vec<String>> =
            outcome.failed.iter().map(|f| vec![f.key.clone(), f.error.replace('|', "/").replace('\n', " ")]).collect();
        table(s, &["sample", "error"], &[false, false], &rows);
    }
}
