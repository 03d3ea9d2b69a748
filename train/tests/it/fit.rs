//! `rdsr-train fit`: the template icosphere fitted through the
//! differentiable renderer to the six silhouettes of a real shard sample
//! reaches a six-view IoU of the hard silhouettes (the z-buffer of the
//! written mesh) of at least 0.90 with its pixel count within 3% of the
//! target's: the Princeton four-legged animal of `../shared` when it is
//! there, else the example data's horse. Writes fit.obj, fit.csv, fit.png.

use rdsr_train::fit::{fit, FitOptions};
use std::path::{Path, PathBuf};

/// A one-object collection: Princeton fourleg 398 from the shared folder, or the example horse.
fn collection(root: &Path) -> (PathBuf, &'static str) {
    let col = root.join("collection/fourleg");
    std::fs::create_dir_all(&col).unwrap();
    let psb = crate::skip::shared_dir().join("data/psb-sample/398.off");
    if psb.is_file() {
        std::fs::copy(&psb, col.join("398.off")).unwrap();
        (root.join("collection"), "fourleg-398")
    } else {
        crate::skip::skip(&format!("{} not found: fitting the example horse instead", psb.display()));
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/example/fourleg/horse.off");
        std::fs::copy(example, col.join("horse.off")).unwrap();
        (root.join("collection"), "fourleg-horse")
    }
}

#[test]
fn fit_reaches_the_six_view_silhouettes_of_a_real_sample() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (col, object) = collection(dir.path());
    let cfg = rdsr_prep::config::PrepConfig::default();
    let list = rdsr_prep::cli::list(&col, &out, &cfg).unwrap();
    let c = rdsr_prep::collection::Collection::open(&col).unwrap();
    let entry = &list.objects[0];
    assert_eq!(entry.object, object);
    rdsr_prep::object::prep_object(&c, entry, &cfg, &out, true).unwrap();
    rdsr_prep::object::views_object(entry, &cfg, &out).unwrap();
    rdsr_npr::stage::render::render_object(entry, &out).unwrap();
    rdsr_npr::stage::manifest::write_manifest(&out, serde_json::json!({})).unwrap();
    let run = dir.path().join("fit");
    let key = format!("{object}_l1_v13");
    let mut o = FitOptions::new(out.join("shards"), key.clone(), run.clone());
    o.steps = 200;
    o.quiet = true;
    let s = fit(&o).unwrap();
    println!(
        "fit {key}: hard IoU {:.3} -> {:.3} in {} steps, {:.1}% of the target's pixels, {:.1} ms per step",
        s.first_iou,
        s.final_iou,
        s.steps,
        100.0 * s.pixel_ratio,
        s.median_step_ms
    );
    assert!(s.first_iou < 0.8, "the sphere alone should not fit ({:.3})", s.first_iou);
    assert!(s.final_iou >= 0.90, "six-view IoU {:.3}", s.final_iou);
    assert!((s.pixel_ratio - 1.0).abs() <= 0.03, "the fit has {:.1}% of the target's pixels", 100.0 * s.pixel_ratio);
    let csv = std::fs::read_to_string(run.join("fit.csv")).unwrap();
    assert!(csv.starts_with("step,loss,iou,pixel_ratio\n"));
    assert_eq!(csv.lines().count(), 1 + 201);
    let obj = rdsr_formats::io::read_mesh(&run.join("fit.obj")).unwrap();
    assert_eq!((obj.positions.len(), obj.faces.len()), (2562, 5120));
    assert!(obj.positions.iter().all(|p| p.is_finite()));
    let png = std::fs::read(run.join("fit.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // A key that is not in the shards is an error naming it.
    let bad = FitOptions::new(out.join("shards"), format!("{object}_l9_v99"), run);
    let e = fit(&bad).unwrap_err().to_string();
    assert!(e.contains("_l9_v99"), "{e}");
}
