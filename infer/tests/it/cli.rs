//! `rdsr-infer` and `rdsr-eval` as a user runs them: meshes with normals
//! for the good sketches, a message naming each bad one, exit 1 at the
//! end; `--method sdnet` without a model folder refused with a clear message; `--preview`; time
//! per sketch.

use crate::common;

use common::*;
use image::{GrayImage, Luma};
use std::process::Command;

fn dark_on_white(name: &str) -> GrayImage {
    let s = load_l8(name);
    GrayImage::from_fn(s.width() * 2, s.height() * 2, |x, y| Luma([255 - s.get_pixel(x / 2, y / 2)[0]]))
}

#[test]
fn infer_writes_meshes_and_names_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dark_on_white("blob-lumpy_l0_v12.sketch.png").save(d.join("blob.png")).unwrap();
    dark_on_white("fruit-pumpkin_l0_v13.sketch.png").save(d.join("pumpkin.jpg")).unwrap();
    std::fs::write(d.join("notes.png"), "not an image").unwrap();
    let out = d.join("out");
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .args([d.join("blob.png"), d.join("notes.png"), d.join("pumpkin.jpg")])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&r.stdout), String::from_utf8_lossy(&r.stderr));
    println!("{stdout}{stderr}");
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr.contains(&format!("{}: not a PNG or JPEG image", d.join("notes.png").display())), "{stderr}");
    assert!(stderr.contains("2 of 3 sketches done, 1 failed"), "{stderr}");
    assert!(stdout.contains(" ms"), "{stdout}");
    for stem in ["blob", "pumpkin"] {
        let path = out.join(format!("{stem}.obj"));
        let text = std::fs::read_to_string(&path).unwrap();
        let (nv, nn) = (
            text.lines().filter(|l| l.starts_with("v ")).count(),
            text.lines().filter(|l| l.starts_with("vn ")).count(),
        );
        assert!(nv > 100 && nv == nn, "{stem}: {nv} vertices, {nn} normals");
        let mesh = rdsr_formats::io::read_mesh(&path).unwrap();
        assert_closed_genus0(&mesh, rdsr_formats::topology::topology(&mesh).components);
    }
    assert!(!out.join("notes.obj").exists());
    // PLY output, with the normals.
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(d.join("blob.png"))
        .args(["--format", "ply", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success());
    let bytes = std::fs::read(out.join("blob.ply")).unwrap();
    assert!(rdsr_formats::ply::read_ply_normals(&bytes, "blob.ply").unwrap().is_some());
}

#[test]
fn sdnet_without_a_model_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(data("blob-lumpy_l0_v12.sketch.png"))
        .arg("--out")
        .arg(dir.path())
        .args(["--method", "sdnet", "--model", "runs/sd"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2));
    assert!(err.contains("runs/sd: no such run folder"), "{err}");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "nothing written");
    // --model alone means --method sdnet: the same error, not "only used with --method sdnet".
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(data("blob-lumpy_l0_v12.sketch.png"))
        .arg("--out")
        .arg(dir.path())
        .args(["--model", "runs/sd"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("runs/sd: no such run folder"), "{err}");
    // Without --model at all.
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(data("blob-lumpy_l0_v12.sketch.png"))
        .arg("--out")
        .arg(dir.path())
        .args(["--method", "sdnet"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&r.stderr).contains("--method sdnet needs --model"));
    // rdsr-eval says the same.
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-eval"))
        .args(["--shards", "nowhere/shards", "--method", "sdnet", "--model", "runs/sd", "--out"])
        .arg(dir.path().join("eval"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2));
    assert!(err.contains("runs/sd: no such run folder"), "{err}");
}

/// `--preview` writes `<stem>.preview.png` of the documented size beside
/// the mesh: input, cleaned sketch, four shaded views and the SR-Net panel.
#[test]
fn preview_is_written_beside_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("dog.png");
    dark_on_white("fourleg-dachshund_l0_v00.sketch.png").save(&src).unwrap();
    let out = dir.path().join("out");
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(&src)
        .arg("--out")
        .arg(&out)
        .arg("--preview")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.join("dog.obj").exists());
    let img = image::open(out.join("dog.preview.png")).unwrap().into_rgb8();
    assert_eq!(
        (img.width() as usize, img.height() as usize),
        (rdsr_infer::preview::WIDTH, rdsr_infer::preview::HEIGHT)
    );
    // Every mesh panel shows the mesh: some pixels are neither white nor the frame.
    for k in 2..6 {
        let x0 = 8 + k * (rdsr_infer::preview::PANEL + 8);
        let shaded = (0..rdsr_infer::preview::PANEL as u32)
            .flat_map(|y| (0..rdsr_infer::preview::PANEL as u32).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x0 as u32 + x, 20 + y).0 != [255, 255, 255])
            .count();
        assert!(shaded > 500, "panel {k}: {shaded} shaded pixels");
    }
}

/// Twenty sketches in one `rdsr-infer --method inflate` process: one mesh
/// each, the same bytes for the same drawing. The time per sketch is only
/// printed: speed belongs in `make bench`, not in a timed test that a slow
/// or loaded machine fails.
#[test]
fn inflate_twenty_sketches_in_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for k in 0..20 {
        let f = FIXTURES[k % FIXTURES.len()];
        let p = dir.path().join(format!("s{k}.png"));
        dark_on_white(&format!("{f}.sketch.png")).save(&p).unwrap();
        files.push(p);
    }
    let t = std::time::Instant::now();
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .args(&files)
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    let per = t.elapsed().as_secs_f64() * 1e3 / files.len() as f64;
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    println!("rdsr-infer --method inflate: {per:.1} ms per 256x256 sketch (process start shared by 20)");
    let mesh = |k: usize| std::fs::read(dir.path().join(format!("out/s{k}.obj"))).unwrap();
    for k in 0..20 {
        assert_eq!(mesh(k), mesh(k % FIXTURES.len()), "s{k}.obj differs from the same drawing's mesh");
    }
    assert_ne!(mesh(0), mesh(1));
}

#[test]
fn eval_compare_prints_the_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let mask = load_l8("blob-lumpy_l0_v12.mask.png");
    let m = rdsr_infer::inflate::inflate(&mask, &Default::default()).unwrap();
    let a = dir.path().join("a.obj");
    rdsr_infer::mesh_out::write_mesh(&a, &m.mesh, &m.normals, rdsr_infer::mesh_out::MeshFormat::Obj).unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_rdsr-eval")).arg("compare").args([&a, &a]).arg("--json").output().unwrap();
    assert!(r.status.success());
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    // A mesh against itself: every sample lies on the other surface.
    let metrics = &v["metrics"];
    assert!(metrics["chamfer_l2"].as_f64().unwrap() < 1e-12);
    assert!(metrics["normal_distance_deg"].as_f64().unwrap() < 1e-3);
    assert_eq!(metrics["fscore"][0]["f"].as_f64().unwrap(), 1.0);
    assert_eq!(v["front"]["mask_iou"].as_f64().unwrap(), 1.0);
    assert!(v["front"]["mean_abs"].as_f64().unwrap() < 1e-12);
}

/// `--refine N` on the inflation (silhouette and regularisers, no SR-Net):
/// the mesh is written, the preview has a second row (the mesh before
/// refinement), and `--sr` without refinement or a missing SR-Net run is
/// refused with a clear message and nothing written.
#[test]
fn refine_flags() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("dog.png");
    dark_on_white("fourleg-dachshund_l0_v00.sketch.png").save(&src).unwrap();
    let out = dir.path().join("out");
    let run = |extra: &[&str], out: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_rdsr-infer")).arg(&src).arg("--out").arg(out).args(extra).output().unwrap()
    };
    let r = run(&["--method", "inflate", "--refine", "5", "--preview"], &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.join("dog.obj").exists());
    let img = image::open(out.join("dog.preview.png")).unwrap();
    assert_eq!(img.height() as usize, rdsr_infer::preview::height(2));
    let none = dir.path().join("none");
    let r = run(&["--method", "inflate", "--sr", "runs/sr"], &none);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("give --refine N"), "{}", String::from_utf8_lossy(&r.stderr));
    let r = run(&["--method", "inflate", "--refine", "5", "--sr", "runs/sr"], &none);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("runs/sr"), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!none.exists(), "nothing written");
}

/// Sketches run side by side: the shipped model refined through its SR-Net
/// writes the same bytes with one thread and with two.
#[test]
fn threads_do_not_change_the_meshes() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/fourleg-cpu");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let names =
        ["fourleg-dachshund_l0_v00.sketch.png", "blob-lumpy_l0_v12.sketch.png", "fruit-pumpkin_l0_v13.sketch.png"];
    let inputs: Vec<_> = names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let p = d.join(format!("s{k}.png"));
            dark_on_white(n).save(&p).unwrap();
            p
        })
        .collect();
    let run = |threads: &str| {
        let out = d.join(format!("out{threads}"));
        let r = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
            .args(&inputs)
            .args(["--model", model, "--refine", "10", "--threads", threads, "--quiet", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        (0..inputs.len()).map(|k| std::fs::read(out.join(format!("s{k}.obj"))).unwrap()).collect::<Vec<_>>()
    };
    let (one, two) = (run("1"), run("2"));
    for (k, (a, b)) in one.iter().zip(&two).enumerate() {
        assert!(a.len() > 1000 && a == b, "s{k}.obj differs between 1 and 2 threads");
    }
}
