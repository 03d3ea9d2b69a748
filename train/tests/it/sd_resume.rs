//! `rdsr-train sd --resume` after a stop gives the same weights, bit for
//! bit, as an uninterrupted run; the run folder (run.json's provenance,
//! metrics, loss.png) and loading it for inference. Alone in its
//! process (tests/support/alone.rs): Burn's device RNG and rayon's pool are process-wide.

use crate::common;

use common::*;

use burn::tensor::Device;
use rdsr_train::engine::run::RunOptions;
use rdsr_train::tasks::sd::{load_run, train, SdConfig, SdOptions};
use std::path::{Path, PathBuf};

fn options(cfg: &SdConfig, shards: &Path, sr: &Path, out: &Path) -> SdOptions {
    SdOptions { config: cfg.clone(), sr_run: Some(sr.into()), run: RunOptions::new(shards, out) }
}

#[test]
fn sd_resume_after_a_stop_gives_the_same_weights() {
    if crate::alone::rerun_alone(module_path!(), "sd_resume_after_a_stop_gives_the_same_weights") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shards = synthetic_shards(dir.path(), &[("cat-a", "train", 5), ("cat-b", "val", 2)], 128, true);
    let sr = tiny_sr_run(&shards, &dir.path().join("sr"), 32);
    let mut cfg = SdConfig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sd-small.toml")).unwrap();
    cfg.model.template_level = 2;
    cfg.train.batch_size = 2;
    cfg.train.steps = 7;
    cfg.train.checkpoint_every = 2;
    cfg.train.keep_checkpoints = 10;
    cfg.train.val_max_samples = 0;
    cfg.data.shuffle_buffer = 4;
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    // 5 samples / 2 = 3 steps an epoch: 7 steps span 3 epochs.
    let sa = train(&options(&cfg, &shards, &sr, &a)).unwrap();
    assert!(sa.finished && sa.steps == 7 && sa.epochs == 3, "{sa:?}");
    let mut o = options(&cfg, &shards, &sr, &b);
    o.run.stop_after = Some(4);
    assert_eq!(train(&o).unwrap().steps, 4);
    o.run.resume = true;
    o.run.stop_after = None;
    let sb = train(&o).unwrap();
    assert!(sb.finished && sb.steps == 7);

    let device = Device::flex();
    let (ra, rb) = (load_run(&a, &device).unwrap(), load_run(&b, &device).unwrap());
    let (wa, wb) = (weights(&ra.model), weights(&rb.model));
    assert!(!wa.is_empty());
    assert!(wa.iter().zip(&wb).all(|(x, y)| x.to_bits() == y.to_bits()), "weights differ after resume");
    assert_eq!(std::fs::read(a.join("steps.csv")).unwrap(), std::fs::read(b.join("steps.csv")).unwrap());
    let strip = |p: PathBuf| -> Vec<String> {
        // All but the last three columns (samples/s, seconds, skipped).
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                c[..c.len() - 3].join(",")
            })
            .collect()
    };
    assert_eq!(strip(a.join("metrics.csv")), strip(b.join("metrics.csv")));

    // The run folder.
    for f in ["config.toml", "run.json", "metrics.csv", "metrics.json", "steps.csv", "loss.png", "summary.json"] {
        assert!(a.join(f).exists(), "{f}");
    }
    let info = &ra.info;
    assert_eq!(info["task"], "sd");
    assert_eq!(info["provenance"]["variant"], "full");
    let extent = info["provenance"]["median_mask_extent_px"].as_f64().unwrap();
    assert_eq!(ra.median_extent, Some(extent));
    // The synthetic discs' diameters at 128 px: 2 r with r = 128 (0.2 + 0.05 k), k = 0..4; median k = 2.
    assert!((extent - 77.0).abs() <= 1.0, "median extent {extent}");
    assert!(info["provenance"]["sr"]["model_sha256"].as_str().unwrap().len() == 64);
    assert!(info["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("ResNet-50")));
    let csv = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in ["train_conf_l2", "train_sketch_l1", "val_silhouette_iou", "val_depth_error", "val_sketch_l1_inner"] {
        assert!(header.split(',').any(|c| c == col), "{col} in {header}");
    }
    // A finished run refuses another start without --resume, and an SR run is not an SD run.
    let e = train(&options(&cfg, &shards, &sr, &a)).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    let e = load_run(&sr, &device).err().unwrap().to_string();
    assert!(e.contains("not an `rdsr-train sd` run"), "{e}");
}
