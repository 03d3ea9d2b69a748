//! Overfitting with the CPU preset (`configs/sd-small.toml`, variant
//! `full`): four views of one example object, with their NPR sketches. The
//! six-view IoU must rise from the template sphere's to at least 0.85 and
//! the sketch term (Eq. 9) must fall. Alone in its process (tests/support/alone.rs), so that no
//! parallel test draws from Burn's process-wide device RNG.

use crate::common;

use rdsr_train::engine::run::RunOptions;
use rdsr_train::tasks::sd::{train, SdConfig, SdOptions, SdTask};
use std::path::Path;

const STEPS: usize = 80;

#[test]
fn small_preset_overfits_four_example_samples() {
    if crate::alone::rerun_alone(module_path!(), "small_preset_overfits_four_example_samples") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rendered = common::render_example(&dir.path().join("render"), "blob", "lumpy");
    let keys: Vec<String> = [0, 9, 18, 27].iter().map(|v| format!("blob-lumpy_l0_v{v:02}")).collect();
    let shards = common::repack(&rendered, &keys, dir.path());
    // The level meshes of the normal distance, where validation looks for them (OUT = the shards' parent).
    std::os::unix::fs::symlink(dir.path().join("render/prep"), dir.path().join("prep")).unwrap();
    // SR-Net trained on the same samples, so that its sketches mean something.
    let sr = common::tiny_sr_run_steps(&shards, &dir.path().join("sr"), 32, 150);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sd-small.toml");
    let mut cfg = SdConfig::read(&root).unwrap();
    cfg.train.steps = STEPS;
    cfg.train.batch_size = 4;
    cfg.train.checkpoint_every = 0;
    cfg.train.validate_every = 20;
    cfg.train.val_max_samples = 0;

    // The template sphere's six-view IoU on these samples.
    let ad = burn::tensor::Device::flex().autodiff();
    let probe = SdTask::new(cfg.clone(), Some(sr.clone()), dir.path().into());
    let init = rdsr_train::engine::Task::init(&probe, &ad).unwrap();
    let split = rdsr_train::data::Split::open(&shards, "val").unwrap();
    let mut opts = rdsr_train::data::StreamOptions::new(&cfg.data, 32, 1, false);
    opts.shuffle = false;
    let hb = rdsr_train::data::Batches::new(rdsr_train::data::EpochStream::start(&split, &opts, 0, 0), 4, 32)
        .next()
        .unwrap()
        .unwrap();
    let ctx = &init.frozen.ctx;
    let sphere: Vec<f32> = ctx.template.positions.iter().flatten().copied().collect();
    let hard = ctx.renderer.hard_silhouettes(&sphere.repeat(4), 4).unwrap();
    let rr = 32 * 32;
    let sphere_iou: f64 = (0..24)
        .map(|i| {
            let t: Vec<bool> = hb.silhouettes[i * rr..(i + 1) * rr].iter().map(|&x| x > 0.5).collect();
            rdsr_formats::measure::metrics::mask_iou(&hard[i * rr..(i + 1) * rr], &t)
        })
        .sum::<f64>()
        / 24.0;

    let run = dir.path().join("run");
    let o = SdOptions { config: cfg, sr_run: Some(sr), run: RunOptions::new(&shards, &run) };
    let s = train(&o).unwrap();
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("metrics.json")).unwrap()).unwrap();
    let epochs = m["epochs"].as_array().unwrap();
    // Validation's sketch L1 on the true inner mask m' (a fixed mask, unlike
    // the training term's, which also follows the predicted contour).
    let vals: Vec<f64> = epochs.iter().filter_map(|e| e["val"]["sketch_l1_inner"].as_f64()).collect();
    let (first_sketch, last_sketch) = (vals[0], vals[vals.len() - 1]);
    let v = s.last_val.clone().unwrap();
    eprintln!(
        "sd overfit: six-view IoU {sphere_iou:.3} (sphere) -> {:.3}, sketch L1 on m' (validation, steps 20 -> {STEPS}) {first_sketch:.4} -> {last_sketch:.4}, \
         depth error {:.4}, normal distance {:.1} deg, {:.0} s",
        v["silhouette_iou"],
        v["depth_error"],
        v["normal_distance_deg"],
        s.seconds
    );
    assert!(v["silhouette_iou"] >= 0.85, "six-view IoU {}", v["silhouette_iou"]);
    assert!(v["silhouette_iou"] > sphere_iou + 0.1);
    assert!(last_sketch < first_sketch, "Eq. 9 did not fall: {first_sketch} -> {last_sketch}");
    assert!(run.join("loss.png").exists());
}
