//! `rdsr-eval` on shards the test renders itself: one example object
//! (blob-lumpy, 108 samples) through the real prep, views, sketch and
//! render stages. Both baselines write every output with finite metrics;
//! the ground truth placed by `FrontFrame` and rendered here agrees with the
//! shard's silhouettes and depth; the inflation beats the sphere where it
//! should; the outputs do not depend on the thread count; bad samples and
//! shards are reported while the rest finish.

use crate::common;

use crate::http_server;

use rdsr_formats::frame::FrontFrame;
use rdsr_formats::shard::{read_shard, ShardWriter, MEMBERS};
use rdsr_infer::cli::eval_run;
use rdsr_infer::eval::{evaluate, EvalArgs};
use rdsr_infer::reconstruct::Method;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// OUT of the rendered object (prep, views, sketches, shards + manifest), made once.
fn rendered() -> &'static Path {
    static OUT: OnceLock<PathBuf> = OnceLock::new();
    OUT.get_or_init(|| {
        let t = std::time::Instant::now();
        // In cargo's per-target scratch folder, made anew by each run.
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("eval-blob-lumpy");
        common::render_example(&out, "blob", "lumpy");
        println!("rendered blob-lumpy (108 samples) in {:.1} s", t.elapsed().as_secs_f64());
        out
    })
}

/// The split the single object was dealt to.
fn split() -> String {
    let m: rdsr_formats::meta::Manifest =
        serde_json::from_slice(&std::fs::read(rendered().join("shards/manifest.json")).unwrap()).unwrap();
    m.shards[0].split.clone()
}

fn args(method: Method, out: &Path) -> EvalArgs {
    EvalArgs::new(&rendered().join("shards"), &split(), method, out)
}

/// `samples.csv` as maps from column to value.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines.map(|l| head.iter().map(|h| h.to_string()).zip(l.split(',').map(String::from)).collect()).collect()
}

fn num(row: &BTreeMap<String, String>, col: &str) -> f64 {
    row[col].parse().unwrap_or_else(|_| panic!("{col} = {}", row[col]))
}

const METRICS: [&str; 16] = [
    "depth_error",
    "mask_iou",
    "normal_distance_deg",
    "chamfer_l2",
    "fscore_0.01",
    "fscore_0.02",
    "iou_front",
    "iou_back",
    "iou_left",
    "iou_right",
    "iou_top",
    "iou_bottom",
    "iou_mean",
    "gt_check_iou",
    "depth_pixels",
    "pred_vertices",
];

#[test]
fn inflate_and_sphere_write_every_output_and_inflate_wins_where_it_should() {
    let dir = tempfile::tempdir().unwrap();
    let mut rows = BTreeMap::new();
    for method in [Method::Inflate, Method::Sphere] {
        let out = dir.path().join(method.name());
        let mut a = args(method, &out);
        a.every = 2;
        a.save_meshes = method == Method::Inflate;
        let t = std::time::Instant::now();
        assert_eq!(eval_run(&a).unwrap(), 0);
        println!("{}: 54 samples in {:.1} s", method.name(), t.elapsed().as_secs_f64());
        let mut files = vec!["samples.csv", "failed.csv", "report.md", "eval.json", "gallery.png"];
        let plots: Vec<String> = rdsr_infer::report::metrics().iter().map(|m| format!("plot_{}.png", m.id)).collect();
        files.extend(plots.iter().map(|s| s.as_str()));
        for f in files {
            assert!(
                std::fs::metadata(out.join(f)).map(|m| m.len() > 0).unwrap_or(false),
                "{}: {f} missing",
                method.name()
            );
        }
        let csv = read_csv(&out.join("samples.csv"));
        assert_eq!(csv.len(), 54, "every second of 108 samples");
        for r in &csv {
            for m in METRICS {
                assert!(num(r, m).is_finite(), "{} {m}", r["key"]);
            }
            // The ground truth in the frame, rendered here, is the shard's six silhouettes.
            assert!(num(r, "gt_check_iou") >= 0.99, "{}: gt_check_iou {}", r["key"], r["gt_check_iou"]);
            assert_eq!(r["category"], "blob");
        }
        assert_eq!(std::fs::read_to_string(out.join("failed.csv")).unwrap(), "key,error\n");
        let report = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(report.contains("**54 samples**") && report.contains(&format!("`{}`", method.name())), "{report}");
        assert!(report.contains("| blob | 54 |") && report.contains("No four-legs"), "{report}");
        let g = image::open(out.join("gallery.png")).unwrap();
        assert!(g.width() > 3 * 256 && g.height() > 3 * 256);
        rows.insert(method.name(), csv);
    }
    // --save-meshes: one closed OBJ per sample and its ground truth in the
    // same frame; the pair measured again from the files gives the row's figures.
    let meshes: Vec<_> = std::fs::read_dir(dir.path().join("inflate/meshes")).unwrap().collect();
    assert_eq!(meshes.len(), 2 * 54);
    let m = rdsr_formats::io::read_mesh(&dir.path().join("inflate/meshes/blob-lumpy_l0_v00.obj")).unwrap();
    assert!(m.faces.len() > 100);
    let gt = rdsr_formats::io::read_mesh(&dir.path().join("inflate/meshes/blob-lumpy_l0_v00.gt.obj")).unwrap();
    let row = rows["inflate"].iter().find(|r| r["key"] == "blob-lumpy_l0_v00").unwrap();
    let cfg = rdsr_formats::measure::metrics::CompareConfig {
        samples: args(Method::Inflate, dir.path()).points,
        ..Default::default()
    };
    let again = rdsr_formats::measure::metrics::compare_meshes(&m, &gt, &cfg);
    assert!(
        (again.chamfer_l2 / num(row, "chamfer_l2") - 1.0).abs() < 1e-3,
        "{} against {}",
        again.chamfer_l2,
        row["chamfer_l2"]
    );
    assert!(
        (again.normal_distance_deg - num(row, "normal_distance_deg")).abs() < 0.05,
        "{}",
        again.normal_distance_deg
    );

    let (inf, sph) = (&rows["inflate"], &rows["sphere"]);
    let n = inf.len();
    let count = |col: &str, lower_is_better: bool| {
        inf.iter()
            .zip(sph)
            .filter(|(a, b)| {
                assert_eq!(a["key"], b["key"]);
                let (x, y) = (num(a, col), num(b, col));
                if lower_is_better {
                    x < y
                } else {
                    x > y
                }
            })
            .count()
    };
    let (front, mean_iou, normal, depth) = (
        count("iou_front", false),
        count("iou_mean", false),
        count("normal_distance_deg", true),
        count("depth_error", true),
    );
    println!(
        "inflate better than sphere on: front IoU {front}/{n}, six-view IoU {mean_iou}/{n}, normal distance {normal}/{n}, depth error {depth}/{n}"
    );
    // The inflation's front silhouette is the mask: it wins the front view
    // (and the six-view mean and the normal distance) on every sample.
    assert_eq!(front, n);
    assert_eq!(mean_iou, n);
    assert_eq!(normal, n);
    for r in inf {
        assert!(num(r, "iou_front") > 0.97, "{}: {}", r["key"], r["iou_front"]);
    }
    // The depth error is not a win: it counts only the pixels inside both
    // front masks, and the sphere's disc covers only the object's middle
    // (mask IoU about 0.4), where a lumpy blob seen along its thinnest axis
    // is flatter than either prediction; the inflation, which covers the
    // whole silhouette, is compared on the steep rim as well. Measured:
    // inflate lower on 18 of these 54 samples (36 of 108 in the full split).
    assert!(
        depth < n / 2,
        "inflate now beats the sphere's depth error on {depth}/{n}: update this test and docs/eval.md"
    );
}

/// The front depth map the metric uses (npr's z-buffer of the ground truth
/// placed by FrontFrame) is the shard's ray-cast `depth.png`.
#[test]
fn ground_truth_depth_matches_the_shard() {
    let out = rendered();
    let shard = out.join("shards").join(split()).join("blob-lumpy.tar");
    let samples = read_shard(&shard).unwrap();
    let mut worst = (0.0f64, 1.0f64);
    for raw in samples.iter().step_by(13) {
        let s = raw.decode(&shard).unwrap();
        let level = rdsr_formats::io::read_mesh(&out.join(&s.meta.level_mesh)).unwrap();
        let frame = FrontFrame::of_view(&s.meta.view);
        let gt = frame.mesh(&level);
        let d = rdsr_infer::views::depth_map(&gt, &frame.cameras()[0]);
        let (z0, z1) = (s.meta.depth["z_min"].as_f64().unwrap(), s.meta.depth["z_max"].as_f64().unwrap());
        let shard_mask: Vec<bool> = s.depth.iter().map(|&v| v != 0).collect();
        let iou = rdsr_formats::measure::metrics::mask_iou(&d.mask, &shard_mask);
        let mut diff = 0.0f64;
        for k in 0..d.mask.len() {
            if d.mask[k] && shard_mask[k] {
                let z = z0 + (s.depth[k] - 1) as f64 / 65534.0 * (z1 - z0);
                diff = diff.max((z - d.depth[k]).abs());
            }
        }
        worst = (worst.0.max(diff), worst.1.min(iou));
        assert!(iou >= 0.995, "{}: mask IoU {iou}", s.key);
        // The 16-bit step is 2.4 / 65534 = 3.7e-5.
        assert!(diff < 1e-4, "{}: depth differs by {diff}", s.key);
    }
    println!(
        "ground-truth z-buffer vs depth.png: worst depth difference {:.2e}, worst mask IoU {:.4}",
        worst.0, worst.1
    );
}

#[test]
fn outputs_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("t{threads}"));
        let mut a = args(Method::Inflate, &out);
        a.limit = Some(8);
        a.points = 2000;
        a.threads = Some(threads);
        assert_eq!(eval_run(&a).unwrap(), 0);
        outs.push(out);
    }
    let mut names: Vec<_> = std::fs::read_dir(&outs[0]).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert!(names.len() >= 13, "{names:?}");
    for n in names {
        assert_eq!(std::fs::read(outs[0].join(&n)).unwrap(), std::fs::read(outs[1].join(&n)).unwrap(), "{n:?} differs");
    }
}

/// `--shards http://HOST/OUT/shards/`: the shards and the level meshes
/// (from `OUT/prep`, beside them) over loopback give the same samples.csv
/// as the folder.
#[test]
fn shards_and_level_meshes_from_a_url() {
    let dir = tempfile::tempdir().unwrap();
    let server = http_server::FileServer::start(rendered().into());
    let url = PathBuf::from(format!("{}/shards/", server.base));
    let mut outs = Vec::new();
    for (name, shards) in [("dir", rendered().join("shards")), ("url", url.clone())] {
        let out = dir.path().join(name);
        let mut a = EvalArgs::new(&shards, &split(), Method::Inflate, &out);
        a.limit = Some(6);
        a.points = 2000;
        a.threads = Some(1);
        assert_eq!(eval_run(&a).unwrap(), 0, "{name}");
        outs.push(out);
    }
    let csv = |o: &Path| std::fs::read(o.join("samples.csv")).unwrap();
    assert_eq!(csv(&outs[0]), csv(&outs[1]));
    assert!(server.hits("shards/manifest.json") >= 1 && server.total_hits() >= 3);
    // The level meshes came over HTTP too.
    let meta = read_shard(&rendered().join("shards").join(first_shard())).unwrap()[0].clone();
    let level: rdsr_formats::meta::SampleMeta = serde_json::from_slice(meta.get("json").unwrap()).unwrap();
    assert_eq!(server.hits(&level.level_mesh), 1, "{}", level.level_mesh);
}

/// The first shard's path in the manifest.
fn first_shard() -> String {
    let m: rdsr_formats::meta::Manifest =
        serde_json::from_slice(&std::fs::read(rendered().join("shards/manifest.json")).unwrap()).unwrap();
    m.shards[0].path.clone()
}

/// A copy of the rendered shards with damage: sample 0's mask emptied (the
/// inflation has nothing to inflate), sample 1's level mesh renamed to one
/// that does not exist, a second shard cut short; 6 samples in the good one.
#[test]
fn bad_samples_are_reported_and_the_rest_finish() {
    let src = rendered();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // The level meshes, where the evaluation looks for them (OUT/prep).
    let copy_tree = |from: &Path, to: &Path| {
        for e in walk(from) {
            let rel = e.strip_prefix(from).unwrap();
            std::fs::create_dir_all(to.join(rel).parent().unwrap()).unwrap();
            std::fs::copy(&e, to.join(rel)).unwrap();
        }
    };
    copy_tree(&src.join("prep"), &out.join("prep"));
    let split = split();
    let samples = read_shard(&src.join("shards").join(&split).join("blob-lumpy.tar")).unwrap();
    let mut w = ShardWriter::new();
    let mut keys = Vec::new();
    for (k, s) in samples.iter().take(6).enumerate() {
        let mut members: Vec<(&str, Vec<u8>)> =
            s.members.iter().map(|(e, b)| (MEMBERS.iter().find(|m| *m == e).copied().unwrap(), b.clone())).collect();
        for (e, b) in &mut members {
            if k == 0 && *e == "mask.png" {
                *b = rdsr_formats::png::encode_l8(&[0u8; 128 * 128], 128, 128);
            }
            if k == 1 && *e == "json" {
                let mut v: serde_json::Value = serde_json::from_slice(b).unwrap();
                v["level_mesh"] = "prep/blob-lumpy/level9.ply".into();
                *b = serde_json::to_vec(&v).unwrap();
            }
        }
        w.add_sample(&s.key, &members);
        keys.push(s.key.clone());
    }
    let good = w.finish();
    let shards = out.join("shards");
    std::fs::create_dir_all(shards.join(&split)).unwrap();
    std::fs::write(shards.join(&split).join("blob-lumpy.tar"), &good).unwrap();
    let cut = good[..good.len() / 2].to_vec();
    std::fs::write(shards.join(&split).join("blob-cut.tar"), &cut).unwrap();
    let shard = |path: &str, object: &str, bytes: &[u8]| rdsr_formats::meta::ManifestShard {
        path: path.into(),
        object: object.into(),
        split: split.clone(),
        category: "blob".into(),
        samples: 6,
        bytes: bytes.len() as u64,
        sha256: rdsr_formats::hash::sha256_hex(bytes),
        has_sketches: true,
    };
    let m = rdsr_formats::meta::Manifest {
        schema_version: rdsr_formats::meta::SCHEMA_VERSION,
        generator: rdsr_formats::meta::Generator::new("test"),
        config_sha256: "0".into(),
        config: serde_json::json!({}),
        samples: [(split.clone(), 12)].into_iter().collect(),
        shards: vec![
            shard(&format!("{split}/blob-lumpy.tar"), "blob-lumpy", &good),
            shard(&format!("{split}/blob-cut.tar"), "blob-cut", &cut),
        ],
    };
    rdsr_formats::atomic::write_json_atomic(&shards.join("manifest.json"), &m).unwrap();

    let eval_out = out.join("eval");
    let mut a = EvalArgs::new(&shards, &split, Method::Inflate, &eval_out);
    a.points = 2000;
    let outcome = evaluate(&a).unwrap();
    let failed: BTreeMap<&str, &str> = outcome.failed.iter().map(|f| (f.key.as_str(), f.error.as_str())).collect();
    println!("{failed:#?}");
    assert_eq!(outcome.results.len(), 4);
    assert_eq!(outcome.failed.len(), 3);
    assert!(failed[keys[0].as_str()].contains("no region"), "{}", failed[keys[0].as_str()]);
    assert!(failed[keys[1].as_str()].contains("level9.ply is missing"), "{}", failed[keys[1].as_str()]);
    let cut_key = shards.join(&split).join("blob-cut.tar").display().to_string();
    assert!(failed[cut_key.as_str()].contains("is truncated"), "{}", failed[cut_key.as_str()]);
    // The command writes the good ones, lists the bad ones and exits 1.
    assert_eq!(eval_run(&a).unwrap(), 1);
    assert_eq!(read_csv(&eval_out.join("samples.csv")).len(), 4);
    let f = std::fs::read_to_string(eval_out.join("failed.csv")).unwrap();
    assert_eq!(f.lines().count(), 4, "{f}");
    assert!(f.contains(&keys[0]) && f.contains(&keys[1]) && f.contains("blob-cut.tar"), "{f}");
    let report = std::fs::read_to_string(eval_out.join("report.md")).unwrap();
    assert!(report.contains("## Failed") && report.contains("3 failed"), "{report}");
    // No usable sample at all is an error, not an empty report.
    let mut a = EvalArgs::new(&shards, "nosuchsplit", Method::Inflate, &eval_out);
    a.quiet = true;
    assert!(evaluate(&a).unwrap_err().to_string().contains("no shard of split 'nosuchsplit'"));
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// `rdsr-eval --refine N` through the binary: the inflation refined (the
/// silhouette and the regularisers, no SR-Net) is evaluated, the report
/// says how, and its front mask IoU stays that of a mesh fitted to the mask.
#[test]
fn refined_inflation_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("refined");
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_rdsr-eval"))
        .arg("--shards")
        .arg(rendered().join("shards"))
        .args([
            "--split",
            &split(),
            "--method",
            "inflate",
            "--refine",
            "10",
            "--limit",
            "4",
            "--points",
            "500",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Test-time refinement: 10 Adam steps"), "{report}");
    let rows = read_csv(&out.join("samples.csv"));
    assert_eq!(rows.len(), 4);
    for row in &rows {
        assert!(num(row, "mask_iou") > 0.9, "{row:?}");
    }
}
