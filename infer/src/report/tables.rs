//! The evaluation's numbers: the metrics of the tables and plots, their
//! mean and median per group, and the CSV files (`samples.csv`, `failed.csv`).

use crate::eval::{Failed, SampleResult, VIEW_NAMES};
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
    /// Heading.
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

pub(crate) fn fmt_value(v: f64, digits: Option<usize>) -> String {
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
