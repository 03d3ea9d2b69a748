//! A run's history and the files made from it: `metrics.csv` (a header row,
//! one row per epoch: `train_<term>` for each loss term, `val_<metric>` for
//! each validation metric), `metrics.json`, `steps.csv` (the training loss
//! of every step) and `loss.png`. The columns are the task's names.

use super::{Metrics, Terms};
use rdsr_formats::atomic::{write_atomic, write_json_atomic};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Running sums of the training loss terms over an epoch: per term the sum
/// of value x samples and the samples it was computed on.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpochSums {
    pub samples: usize,
    pub terms: Vec<(f64, usize)>,
}

impl EpochSums {
    pub fn add(&mut self, t: &Terms, batch: usize) {
        self.samples += batch;
        if self.terms.len() < t.0.len() {
            self.terms.resize(t.0.len(), (0.0, 0));
        }
        for (s, &(v, n)) in self.terms.iter_mut().zip(&t.0) {
            if n > 0 {
                s.0 += v * n as f64;
                s.1 += n;
            }
        }
    }

    /// The epoch's mean of each term (terms never computed are left out).
    pub fn means(&self, names: &[String]) -> Metrics {
        names
            .iter()
            .zip(&self.terms)
            .filter(|(_, s)| s.1 > 0)
            .map(|(name, s)| (name.clone(), s.0 / s.1 as f64))
            .collect()
    }
}

/// One finished epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRow {
    /// 1-based.
    pub epoch: usize,
    /// Steps done at the end of the epoch.
    pub step: usize,
    /// Mean loss terms of the epoch.
    pub train: Metrics,
    pub val: Option<Metrics>,
    /// Training samples per second of the epoch (wall clock, without validation).
    pub samples_per_s: f64,
    /// Wall-clock seconds of the epoch with its validation.
    pub seconds: f64,
    /// Samples skipped as corrupt in the epoch (`--skip-corrupt`).
    pub skipped: usize,
}

/// The training loss of one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRow {
    pub step: usize,
    pub epoch: usize,
    pub loss: f64,
}

/// Everything a run has logged so far (also stored in each checkpoint).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// The task's loss term names (the columns `train_<term>`).
    pub terms: Vec<String>,
    /// The task's validation metric names (the columns `val_<metric>`).
    pub metrics: Vec<String>,
    pub epochs: Vec<EpochRow>,
    pub steps: Vec<StepRow>,
}

fn opt(v: Option<&f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

impl History {
    pub fn new(terms: &[&str], metrics: &[&str]) -> Self {
        Self {
            terms: terms.iter().map(|s| s.to_string()).collect(),
            metrics: metrics.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        }
    }

    /// The header row of `metrics.csv`.
    pub fn csv_header(&self) -> String {
        let mut cols = vec!["epoch".to_string(), "step".to_string()];
        cols.extend(self.terms.iter().map(|t| format!("train_{t}")));
        cols.extend(self.metrics.iter().map(|m| format!("val_{m}")));
        cols.extend(["samples_per_s", "seconds", "skipped"].map(String::from));
        cols.join(",")
    }

    pub fn csv(&self) -> String {
        let mut s = self.csv_header();
        s.push('\n');
        for r in &self.epochs {
            let mut cells = vec![r.epoch.to_string(), r.step.to_string()];
            cells.extend(self.terms.iter().map(|t| opt(r.train.get(t))));
            cells.extend(self.metrics.iter().map(|m| opt(r.val.as_ref().and_then(|v| v.get(m)))));
            cells.extend([format!("{:.2}", r.samples_per_s), format!("{:.1}", r.seconds), r.skipped.to_string()]);
            let _ = writeln!(s, "{}", cells.join(","));
        }
        s
    }

    pub fn steps_csv(&self) -> String {
        let mut s = String::from("step,epoch,loss\n");
        for r in &self.steps {
            let _ = writeln!(s, "{},{},{:.6}", r.step, r.epoch, r.loss);
        }
        s
    }

    /// Writes `metrics.csv`, `metrics.json`, `steps.csv` and `loss.png` into `run`.
    pub fn write(&self, run: &Path, title: &str) -> std::io::Result<()> {
        write_atomic(&run.join("metrics.csv"), self.csv().as_bytes())?;
        write_atomic(&run.join("steps.csv"), self.steps_csv().as_bytes())?;
        write_json_atomic(&run.join("metrics.json"), self)?;
        let steps: Vec<(f64, f64)> = self.steps.iter().map(|r| (r.step as f64, r.loss)).collect();
        let train: Vec<(f64, f64)> =
            self.epochs.iter().filter_map(|r| r.train.get("loss").map(|&l| (r.step as f64, l))).collect();
        let val: Vec<(f64, f64)> =
            self.epochs.iter().filter_map(|r| r.val.as_ref()?.get("loss").map(|&l| (r.step as f64, l))).collect();
        let png = crate::plot::loss_png(title, &steps, &train, &val).map_err(std::io::Error::other)?;
        write_atomic(&run.join("loss.png"), &png)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_header_and_empty_cells_for_missing_values() {
        let names = ["loss", "sketch_l1", "silhouette_l1"];
        let mut sums = EpochSums::default();
        sums.add(&Terms(vec![(2.0, 4), (0.0, 0), (0.5, 4)]), 4);
        sums.add(&Terms(vec![(4.0, 2), (1.0, 2), (0.5, 2)]), 2);
        let mut h = History::new(&names, &["loss", "silhouette_iou"]);
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        let means = sums.means(&names);
        assert!((means["loss"] - (8.0 + 8.0) / 6.0).abs() < 1e-12);
        assert_eq!(means["sketch_l1"], 1.0, "averaged over the samples that have it");
        h.epochs.push(EpochRow {
            epoch: 1,
            step: 3,
            train: means,
            val: None,
            samples_per_s: 10.0,
            seconds: 1.0,
            skipped: 0,
        });
        h.steps.push(StepRow { step: 1, epoch: 1, loss: 2.0 });
        let csv = h.csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "epoch,step,train_loss,train_sketch_l1,train_silhouette_l1,val_loss,val_silhouette_iou,samples_per_s,seconds,skipped"
        );
        assert_eq!(lines[1].split(',').count(), lines[0].split(',').count());
        assert!(lines[1].starts_with("1,3,2.666667,1.000000,0.500000,,,10.00"), "{}", lines[1]);
    }
}
