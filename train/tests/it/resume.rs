//! `--resume` after a stop gives the same weights, bit for bit, as an
//! uninterrupted run; the run folder's files; `rdsr-train sr predict`.
//! Alone in its process (tests/support/alone.rs): Burn's device RNG and rayon's pool are
//! process-wide, so a training in a parallel test would change the draws.

use crate::common;

use common::*;

use rdsr_train::tasks::sr::train;
use rdsr_train::tasks::sr::SrConfig;
use std::path::{Path, PathBuf};

#[test]
fn resume_after_a_stop_gives_the_same_weights() {
    if crate::alone::rerun_alone(module_path!(), "resume_after_a_stop_gives_the_same_weights") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS, 32, true);
    let cfg = tiny_config(16, 13);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    // Uninterrupted: 13 steps (18 samples / 4 = 5 steps an epoch: the run spans 3 epochs).
    let sa = train(&options(cfg.clone(), &shards, &a)).unwrap();
    assert!(sa.finished && sa.steps == 13 && sa.epochs == 3, "{sa:?}");
    // Stopped after 7 steps (mid-epoch), then resumed twice (the second resume starts at an epoch end).
    let mut o = options(cfg.clone(), &shards, &b);
    o.run.stop_after = Some(7);
    let s1 = train(&o).unwrap();
    assert!(!s1.finished && s1.steps == 7);
    // Without --resume an existing run is refused.
    let e = train(&o).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    o.run.resume = true;
    o.run.stop_after = Some(3);
    assert_eq!(train(&o).unwrap().steps, 10);
    o.run.stop_after = None;
    let s3 = train(&o).unwrap();
    assert!(s3.finished && s3.steps == 13);

    let (ma, mb) = (load_latest(&a, &cfg), load_latest(&b, &cfg));
    let (wa, wb) = (weights(&ma), weights(&mb));
    assert!(!wa.is_empty());
    assert!(wa.iter().zip(&wb).all(|(x, y)| x.to_bits() == y.to_bits()), "weights differ after resume");
    assert_eq!(outputs(&ma, 16), outputs(&mb, 16));
    // The checkpoints' bytes: a second identical run, and the resumed one,
    // write the files of the first (parameter ids are positions, not draws).
    let c = dir.path().join("c");
    train(&options(cfg.clone(), &shards, &c)).unwrap();
    let newest = |run: &Path, f: &str| {
        std::fs::read(rdsr_train::engine::checkpoint::latest(run).unwrap().unwrap().join(f)).unwrap()
    };
    for f in ["model.bpk", "optimizer.bpk"] {
        assert!(newest(&a, f) == newest(&c, f), "{f} differs between two identical runs");
        assert!(newest(&a, f) == newest(&b, f), "{f} differs between a run and its resumed twin");
    }
    let at = |run: &Path| run.join("checkpoints/step-00000008/model.bpk");
    assert_eq!(std::fs::read(at(&a)).unwrap(), std::fs::read(at(&c)).unwrap());
    // The logged losses agree too (all but the timing columns).
    let strip = |p: PathBuf| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| l.split(',').take(14).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(strip(a.join("metrics.csv")), strip(b.join("metrics.csv")));
    assert_eq!(std::fs::read(a.join("steps.csv")).unwrap(), std::fs::read(b.join("steps.csv")).unwrap());

    // The run folder.
    for f in ["config.toml", "run.json", "metrics.csv", "metrics.json", "steps.csv", "loss.png", "summary.json"] {
        assert!(a.join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"val_loss") && header.contains(&"train_loss"));
    assert_eq!(csv.lines().count(), 4, "header + 3 epochs");
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["manifest_sha256"].as_str().unwrap().len(), 64);
    assert!(info["provenance"]["vgg"]["warning"].as_str().unwrap().contains("random frozen features"));
    assert!(info["git_revision"].is_string());
    let reread = SrConfig::read(&a.join("config.toml")).unwrap();
    assert_eq!(reread, cfg);
    let png = image::open(a.join("loss.png")).unwrap();
    assert_eq!((png.width(), png.height()), (720, 420));
    let ckpts = rdsr_train::engine::checkpoint::list(&a).unwrap();
    let names: Vec<String> = ckpts.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["step-00000004", "step-00000008", "step-00000012", "step-00000013"]);

    // predict through the binary, on a normal map of another size.
    let normal = dir.path().join("n.png");
    let rgb: Vec<u8> = (0..40 * 40 * 3).map(|i| (i % 251) as u8).collect();
    std::fs::write(&normal, rdsr_formats::png::encode_rgb8(&rgb, 40, 40)).unwrap();
    let out = dir.path().join("sketch.png");
    let sil = dir.path().join("sil.png");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_rdsr-train"))
        .args(["sr", "predict", "--run"])
        .arg(&a)
        .arg("--normal")
        .arg(&normal)
        .arg("--out")
        .arg(&out)
        .arg("--silhouette")
        .arg(&sil)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    for p in [&out, &sil] {
        let img = image::open(p).unwrap();
        assert_eq!((img.width(), img.height(), img.color()), (16, 16, image::ColorType::L8));
    }

    // A resumed run may change its length (--steps) and nothing else of its config;
    // the record says so.
    let mut longer = cfg.clone();
    longer.train.steps = 16;
    let mut o = options(longer.clone(), &shards, &b);
    o.run.resume = true;
    let s4 = train(&o).unwrap();
    assert!(s4.finished && s4.steps == 16, "{s4:?}");
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(b.join("run.json")).unwrap()).unwrap();
    let warned =
        info["warnings"].as_array().unwrap().iter().any(|w| w == "resumed at step 13 with train.steps 16 (was 13)");
    assert!(warned, "{}", info["warnings"]);
    assert_eq!(SrConfig::read(&b.join("config.toml")).unwrap(), longer);
    let mut other = longer;
    other.train.learning_rate *= 2.0;
    let e = {
        let mut o = options(other, &shards, &b);
        o.run.resume = true;
        train(&o)
    }
    .unwrap_err()
    .to_string();
    assert!(e.contains("another config"), "{e}");

    init_starts_from_the_weights_of_another_run(dir.path(), &shards, &a);
}

/// `--init`: a new run starts from another run's newest weights (with a
/// fresh optimiser and schedule) and records it; another [model] config is
/// refused. Called by the test above, in its thread: one training at a time.
fn init_starts_from_the_weights_of_another_run(dir: &std::path::Path, shards: &std::path::Path, a: &std::path::Path) {
    // Batch norm with momentum 0 keeps its running statistics, and Adam at a
    // learning rate of 1e-9 moves no parameter by more than about 1e-9: one
    // step from --init leaves the weights where they were.
    let mut cfg = tiny_config(16, 3);
    cfg.model.unet.batch_norm_momentum = 0.0;
    let (src, dst) = (dir.join("init-src"), dir.join("init-dst"));
    train(&options(cfg.clone(), shards, &src)).unwrap();
    let mut still = cfg.clone();
    still.train.steps = 1;
    still.train.learning_rate = 1e-9;
    let mut o = options(still.clone(), shards, &dst);
    o.run.init = Some(src.clone());
    let s = train(&o).unwrap();
    assert!(s.finished && s.steps == 1, "{s:?}");
    let (ws, wd) = (weights(&load_latest(&src, &cfg)), weights(&load_latest(&dst, &still)));
    assert!(!ws.is_empty() && ws.len() == wd.len());
    let moved = ws.iter().zip(&wd).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    assert!(moved < 1e-7, "--init did not load the weights: one moved by {moved}");
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(dst.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["init"]["step"], 3, "{}", info["init"]);
    assert_eq!(info["init"]["run"], src.display().to_string());
    assert_eq!(info["init"]["config_sha256"].as_str().unwrap().len(), 64);
    // A fresh run from the same seed starts elsewhere: the loaded weights are not the initial ones.
    let fresh = dir.join("init-fresh");
    train(&options(still.clone(), shards, &fresh)).unwrap();
    let wf = weights(&load_latest(&fresh, &still));
    let apart = wf.iter().zip(&wd).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    assert!(apart > 1e-3, "a fresh run has the weights of the trained one ({apart})");
    // The weights of another architecture (the resume test's run, momentum 0.1) do not fit.
    let mut o = options(still, shards, &dir.join("init-refused"));
    o.run.init = Some(a.to_path_buf());
    let e = train(&o).unwrap_err().to_string();
    assert!(e.contains("[model] config differs"), "{e}");
}
