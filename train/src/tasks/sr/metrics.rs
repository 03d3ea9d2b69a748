//! Validation metrics of SR-Net, accumulated over a split on the host:
//! the loss terms (Eq. 1-4), the silhouette IoU (prediction > 0.5 against
//! the mask, mean over samples), and sketch-line precision, recall and F1
//! within 1 px: a predicted line pixel (> 0.5) is correct when a
//! ground-truth line pixel lies in its 3x3 neighbourhood, a ground-truth
//! line pixel is found when a predicted one does (sums over the split).
//! The same F1 of the true silhouette taken as the sketch is reported
//! next to it: at low resolution most object pixels lie within 1 px of a
//! line, so that floor is high, and a trained network must beat it.

use crate::losses::sr::LossValues;
use serde::{Deserialize, Serialize};

/// Running sums over the batches of a split.
#[derive(Debug, Clone, Default)]
pub struct Accumulator {
    samples: usize,
    loss_sum: f64,
    sil_sum: f64,
    sketch_sum: f64,
    sketch_samples: usize,
    perc_sum: f64,
    iou_sum: f64,
    pred_lines: u64,
    pred_correct: u64,
    true_lines: u64,
    true_found: u64,
    /// The same counts with the true silhouette as the predicted sketch.
    sil_correct: u64,
    sil_lines: u64,
    sil_found: u64,
}

/// The metrics of one split.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SplitMetrics {
    pub samples: usize,
    pub loss: f64,
    pub silhouette_l1: f64,
    /// `None` when no sample has a sketch.
    pub sketch_l1: Option<f64>,
    pub perceptual: Option<f64>,
    pub iou: f64,
    pub line_precision: Option<f64>,
    pub line_recall: Option<f64>,
    pub line_f1: Option<f64>,
    /// Line F1 of the true silhouette taken as the sketch (the floor to beat).
    #[serde(default)]
    pub line_f1_silhouette: Option<f64>,
}

/// Intersection over union of two binary masks (1 when both are empty): `rdsr-eval`'s.
pub use rdsr_formats::measure::metrics::mask_iou as iou;

/// Pixels of `a` (`r x r`) that have a set pixel of `b` within 1 px
/// (chessboard distance), and the number of set pixels of `a`.
pub fn within_1px(a: &[bool], b: &[bool], r: usize) -> (u64, u64) {
    let (mut hit, mut n) = (0u64, 0u64);
    for i in 0..r {
        for j in 0..r {
            if !a[i * r + j] {
                continue;
            }
            n += 1;
            let near = (i.saturating_sub(1)..(i + 2).min(r))
                .any(|y| (j.saturating_sub(1)..(j + 2).min(r)).any(|x| b[y * r + x]));
            hit += near as u64;
        }
    }
    (hit, n)
}

impl Accumulator {
    /// Adds a batch: its loss values (means over the batch), the predictions
    /// `[B, 2, r, r]` and the targets (`sketch` rows only where `has_sketch`).
    pub fn add(&mut self, v: &LossValues, out: &[f32], sketch: &[f32], has_sketch: &[bool], mask: &[f32], r: usize) {
        let b = has_sketch.len();
        let rr = r * r;
        let with = has_sketch.iter().filter(|&&h| h).count();
        self.samples += b;
        self.loss_sum += v.total * b as f64;
        self.sil_sum += v.silhouette * b as f64;
        if let Some(s) = v.sketch {
            self.sketch_sum += s * with as f64;
        }
        if let Some(p) = v.perceptual {
            self.perc_sum += p * with as f64;
        }
        self.sketch_samples += with;
        for k in 0..b {
            let base = k * 2 * rr;
            let ps: Vec<bool> = out[base..base + rr].iter().map(|&x| x > 0.5).collect();
            let pm: Vec<bool> = out[base + rr..base + 2 * rr].iter().map(|&x| x > 0.5).collect();
            let tm: Vec<bool> = mask[k * rr..(k + 1) * rr].iter().map(|&x| x > 0.5).collect();
            self.iou_sum += iou(&pm, &tm);
            if has_sketch[k] {
                let ts: Vec<bool> = sketch[k * rr..(k + 1) * rr].iter().map(|&x| x > 0.5).collect();
                let (c, n) = within_1px(&ps, &ts, r);
                self.pred_correct += c;
                self.pred_lines += n;
                let (f, m) = within_1px(&ts, &ps, r);
                self.true_found += f;
                self.true_lines += m;
                let (c, n) = within_1px(&tm, &ts, r);
                self.sil_correct += c;
                self.sil_lines += n;
                self.sil_found += within_1px(&ts, &tm, r).0;
            }
        }
    }

    pub fn finish(&self) -> SplitMetrics {
        let n = self.samples.max(1) as f64;
        let ns = self.sketch_samples as f64;
        let has = self.sketch_samples > 0;
        let (precision, recall, f1) = prf(has, self.pred_correct, self.pred_lines, self.true_found, self.true_lines);
        let (_, _, f1_sil) = prf(has, self.sil_correct, self.sil_lines, self.sil_found, self.true_lines);
        SplitMetrics {
            samples: self.samples,
            loss: self.loss_sum / n,
            silhouette_l1: self.sil_sum / n,
            sketch_l1: has.then(|| self.sketch_sum / ns),
            perceptual: has.then(|| self.perc_sum / ns),
            iou: self.iou_sum / n,
            line_precision: precision,
            line_recall: recall,
            line_f1: f1,
            line_f1_silhouette: f1_sil,
        }
    }
}

/// SR-Net's validation metric names, in `metrics.csv` order.
pub const SR_METRICS: [&str; 9] = [
    "loss",
    "sketch_l1",
    "silhouette_l1",
    "perceptual",
    "silhouette_iou",
    "line_precision",
    "line_recall",
    "line_f1",
    "line_f1_silhouette_baseline",
];

impl SplitMetrics {
    /// The metrics by name ([`SR_METRICS`]; absent where undefined).
    pub fn named(&self) -> crate::engine::Metrics {
        let vals = [
            Some(self.loss),
            self.sketch_l1,
            Some(self.silhouette_l1),
            self.perceptual,
            Some(self.iou),
            self.line_precision,
            self.line_recall,
            self.line_f1,
            self.line_f1_silhouette,
        ];
        SR_METRICS.iter().zip(vals).filter_map(|(n, v)| v.map(|v| (n.to_string(), v))).collect()
    }
}

/// Precision, recall and F1 from the tolerant counts (`None` without sketches).
fn prf(has: bool, correct: u64, predicted: u64, found: u64, truth: u64) -> (Option<f64>, Option<f64>, Option<f64>) {
    if !has {
        return (None, None, None);
    }
    let p = if predicted == 0 { 0.0 } else { correct as f64 / predicted as f64 };
    let r = if truth == 0 { 1.0 } else { found as f64 / truth as f64 };
    let f1 = if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 };
    (Some(p), Some(r), Some(f1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_and_tolerant_lines() {
        assert_eq!(iou(&[true, true, false, false], &[true, false, true, false]), 1.0 / 3.0);
        assert_eq!(iou(&[false; 4], &[false; 4]), 1.0);
        // A vertical line at column 1 and a prediction shifted to column 2 (within 1 px) and one at 4 (not).
        let r = 5;
        let line = |c: usize| (0..r * r).map(|p| p % r == c).collect::<Vec<bool>>();
        assert_eq!(within_1px(&line(2), &line(1), r), (5, 5));
        assert_eq!(within_1px(&line(4), &line(1), r), (0, 5));
    }

    #[test]
    fn accumulates_precision_recall_f1() {
        let r = 4;
        let rr = r * r;
        // One sample: predicted sketch has two line pixels, one near the single true one.
        let mut out = vec![0f32; 2 * rr];
        out[0] = 0.9; // (0,0)
        out[15] = 0.9; // (3,3)
        for o in &mut out[rr..] {
            *o = 0.9;
        }
        let mut sketch = vec![0f32; rr];
        sketch[1] = 1.0; // (0,1), next to (0,0)
        let mask = vec![1f32; rr];
        let mut acc = Accumulator::default();
        let v = LossValues { total: 1.0, sketch: Some(0.2), silhouette: 0.1, perceptual: Some(0.3) };
        acc.add(&v, &out, &sketch, &[true], &mask, r);
        let m = acc.finish();
        assert_eq!(m.line_precision, Some(0.5));
        assert_eq!(m.line_recall, Some(1.0));
        assert!((m.line_f1.unwrap() - 2.0 / 3.0).abs() < 1e-12);
        // The whole 4x4 silhouette as the sketch: 6 of its 16 pixels are within 1 px of (0,1).
        let p = 6.0 / 16.0;
        assert!((m.line_f1_silhouette.unwrap() - 2.0 * p / (p + 1.0)).abs() < 1e-12);
        assert_eq!(m.iou, 1.0);
        assert_eq!((m.loss, m.sketch_l1, m.samples), (1.0, Some(0.2), 1));
    }
}
