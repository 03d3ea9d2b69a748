//! Overfitting: the small preset on 8 samples of the example data. Alone
//! in its process (tests/support/alone.rs), so that no parallel test draws from Burn's
//! process-wide device RNG and the run is the same every time.

use crate::common;

use common::*;

use rdsr_train::tasks::sr::train;
use rdsr_train::tasks::sr::SrConfig;
use std::path::Path;

/// Overfitting 8 samples of the example data (the blob `lumpy`, level 0,
/// eight views, with their NPR sketches): the small preset (32x32) must cut
/// the training loss by 80% within `STEPS` steps and reach a silhouette IoU
/// above 0.9 on those samples.
const STEPS: usize = 120;

#[test]
fn small_preset_overfits_eight_example_samples() {
    if crate::alone::rerun_alone(module_path!(), "small_preset_overfits_eight_example_samples") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rendered = common::render_example(&dir.path().join("render"), "blob", "lumpy");
    let keys: Vec<String> = [0, 5, 10, 14, 19, 23, 28, 33].iter().map(|v| format!("blob-lumpy_l0_v{v:02}")).collect();
    let shards = common::repack(&rendered, &keys, dir.path());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sr-small.toml");
    let mut cfg = SrConfig::read(&root).unwrap();
    cfg.train.steps = STEPS;
    cfg.train.checkpoint_every = 0;
    cfg.train.validate_every = 1000;
    cfg.train.val_max_samples = 0;
    let run = dir.path().join("run");
    let s = train(&options(cfg, &shards, &run)).unwrap();
    let steps: Vec<f64> = std::fs::read_to_string(run.join("steps.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let first = steps[0];
    let last = steps[steps.len() - 5..].iter().sum::<f64>() / 5.0;
    let v = s.last_val.unwrap();
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("metrics.json")).unwrap()).unwrap();
    eprintln!("{}", m["epochs"][m["epochs"].as_array().unwrap().len() - 1]);
    eprintln!(
        "overfit: loss {first:.4} -> {last:.4} ({:.1}%), IoU {:.4}, line F1 {:?} (silhouette as sketch {:?}), {:.0} s",
        100.0 * (1.0 - last / first),
        v["silhouette_iou"],
        v.get("line_f1"),
        v.get("line_f1_silhouette_baseline"),
        s.seconds
    );
    assert!(last <= 0.2 * first, "loss {first} -> {last}");
    assert!(v["silhouette_iou"] > 0.9, "IoU {}", v["silhouette_iou"]);
    // The sketch head draws lines, not the silhouette again.
    let (f1, floor) = (v["line_f1"], v["line_f1_silhouette_baseline"]);
    assert!(f1 > floor, "line F1 {f1} does not beat the silhouette as a sketch ({floor})");
}
