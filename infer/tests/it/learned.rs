//! The learned path: a small SD run trained here (CPU preset, a frozen
//! SR-Net trained here too) on one example object, then `rdsr-infer
//! --method sdnet` on one of its sketches writes a closed mesh whose front
//! silhouette matches the sketch's mask better than the template sphere's
//! (the network's deformed template with `--refine 0`, the refined
//! inflation by default);
//! `rdsr-eval --method sdnet` evaluates the split with it. Alone in its
//! process (tests/support/alone.rs) (Burn's device RNG is process-wide).

use crate::common;

use common::*;
use rdsr_formats::meta::Manifest;
use rdsr_train::engine::run::RunOptions;
use std::path::Path;
use std::process::Command;

#[test]
fn sdnet_checkpoint_reconstructs_a_sketch() {
    if crate::alone::rerun_alone(module_path!(), "sdnet_checkpoint_reconstructs_a_sketch") {
        return;
    }
    let t = std::time::Instant::now();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("learned-blob-pitted");
    render_example(&out, "blob", "pitted");
    // The object's shard as both the train and the val split.
    let mpath = out.join("shards/manifest.json");
    let mut m: Manifest = serde_json::from_slice(&std::fs::read(&mpath).unwrap()).unwrap();
    let src = m.shards[0].clone();
    let bytes = std::fs::read(out.join("shards").join(&src.path)).unwrap();
    m.shards.clear();
    for split in ["train", "val"] {
        let mut s = src.clone();
        s.split = split.into();
        s.path = format!("{split}/blob-pitted.tar");
        std::fs::create_dir_all(out.join("shards").join(split)).unwrap();
        std::fs::write(out.join("shards").join(&s.path), &bytes).unwrap();
        m.shards.push(s);
    }
    std::fs::write(&mpath, serde_json::to_vec(&m).unwrap()).unwrap();
    let shards = out.join("shards");
    let run_opts = |dir: &str| RunOptions::new(&shards, &out.join(dir));
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut sr = rdsr_train::tasks::sr::SrConfig::read(&configs.join("sr-small.toml")).unwrap();
    sr.train.steps = 30;
    sr.train.checkpoint_every = 0;
    sr.train.validate_every = 0;
    sr.train.val_max_samples = 8;
    sr.loss.perceptual_weight = 0.0;
    rdsr_train::tasks::sr::train(&rdsr_train::tasks::sr::TrainOptions { config: sr, run: run_opts("sr") }).unwrap();
    let mut sd = rdsr_train::tasks::sd::SdConfig::read(&configs.join("sd-small.toml")).unwrap();
    sd.train.steps = 40;
    sd.train.checkpoint_every = 0;
    // Validation once, after the last step.
    sd.train.validate_every = 0;
    sd.train.val_max_samples = 8;
    let s = rdsr_train::tasks::sd::train(&rdsr_train::tasks::sd::SdOptions {
        config: sd,
        sr_run: Some(out.join("sr")),
        run: run_opts("sd"),
    })
    .unwrap();
    println!("trained SR-Net and SD-Net in {:.0} s: {}", t.elapsed().as_secs_f64(), s.line());

    // One of its sketches, as dark lines on white at 2x, with its mask.
    let samples = rdsr_formats::shard::read_shard(&shards.join("train/blob-pitted.tar")).unwrap();
    let d = samples[13].decode(Path::new("x")).unwrap();
    let (w, h) = (d.width, d.height);
    let sketch = image::GrayImage::from_fn(2 * w, 2 * h, |x, y| {
        image::Luma([255 - d.sketch.as_ref().unwrap()[((y / 2) * w + x / 2) as usize]])
    });
    let mask = image::GrayImage::from_fn(2 * w, 2 * h, |x, y| image::Luma([d.mask[((y / 2) * w + x / 2) as usize]]));
    let dir = tempfile::tempdir().unwrap();
    sketch.save(dir.path().join("pitted.png")).unwrap();
    mask.save(dir.path().join("pitted-mask.png")).unwrap();
    // The default (refinement from the inflation, the network's mesh as its guide) and --refine 0 (the network's mesh).
    let infer = |name: &str, extra: &[&str]| {
        let res = dir.path().join(name);
        let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
            .arg(dir.path().join("pitted.png"))
            .arg("--mask")
            .arg(dir.path().join("pitted-mask.png"))
            .args(["--method", "sdnet", "--save-input", "--preview", "--model"])
            .arg(out.join("sd"))
            .args(extra)
            .arg("--out")
            .arg(&res)
            .output()
            .unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&r.stdout), String::from_utf8_lossy(&r.stderr));
        println!("{stdout}{stderr}");
        assert!(r.status.success(), "{stderr}");
        assert!(res.join("pitted.preview.png").exists());
        let mesh = rdsr_formats::io::read_mesh(&res.join("pitted.obj")).unwrap();
        assert_closed_genus0(&mesh, rdsr_formats::topology::topology(&mesh).components);
        let prepared = image::open(res.join("pitted.mask.png")).unwrap().to_luma8();
        (mesh, prepared)
    };
    let (network, _) = infer("raw", &["--refine", "0"]);
    assert_eq!(network.positions.len(), 2562, "--refine 0 writes the network's deformed template");
    let (mesh, prepared) = infer("out", &[]);
    // The front silhouettes against the prepared mask, and the sphere's.
    let truth: Vec<bool> = prepared.as_raw().iter().map(|&v| v > 127).collect();
    let iou_of = |m: &rdsr_formats::Mesh| {
        let dm = rdsr_infer::views::front_depth(m);
        rdsr_formats::measure::metrics::mask_iou(&dm.mask, &truth)
    };
    let (sphere, _) = rdsr_infer::eval::sphere_mesh();
    let (ours, raw, theirs) = (iou_of(&mesh), iou_of(&network), iou_of(&sphere));
    println!("front silhouette IoU against the sketch's mask: sdnet {ours:.3} (refined), {raw:.3} (--refine 0), sphere {theirs:.3}");
    assert!(raw > theirs, "sdnet --refine 0 {raw} vs sphere {theirs}");
    assert!(ours >= 0.9 && ours >= raw, "sdnet refined {ours} vs --refine 0 {raw}");

    // rdsr-eval with the model on a few samples.
    let ev = dir.path().join("eval");
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-eval"))
        .arg("--shards")
        .arg(&shards)
        .args(["--split", "val", "--method", "sdnet", "--limit", "6", "--points", "2000", "--quiet", "--model"])
        .arg(out.join("sd"))
        .arg("--out")
        .arg(&ev)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let csv = std::fs::read_to_string(ev.join("samples.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    let report = std::fs::read_to_string(ev.join("report.md")).unwrap();
    assert!(report.contains("sdnet") || report.contains("SD-Net"), "{report}");
}
