//! The shipped four-legs model (`models/fourleg-cpu`, trained by `make
//! fourleg`) as a new user runs it on a fresh clone: `rdsr-infer --model
//! models/fourleg-cpu` (which implies `--method sdnet`, with refinement on
//! by default) turns four-legs sketches of the example data into closed
//! meshes whose hard front silhouette (the z-buffer of the written mesh)
//! has IoU >= 0.90 against the drawing's mask. Without refinement the
//! same model is still run, and its figure printed.

use crate::common;

use common::*;
use std::path::Path;
use std::process::Command;

const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/fourleg-cpu");

/// The hard front silhouette IoU of `mesh` against a 128x128 mask.
fn front_iou(mesh: &rdsr_formats::Mesh, mask: &image::GrayImage) -> f64 {
    let truth: Vec<bool> = mask.as_raw().iter().map(|&v| v > 127).collect();
    rdsr_formats::measure::metrics::mask_iou(&rdsr_infer::views::front_depth(mesh).mask, &truth)
}

#[test]
fn shipped_model_turns_example_four_legs_sketches_into_meshes() {
    assert!(Path::new(MODEL).join("run.json").is_file(), "{MODEL}: the shipped model is missing");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The example data's four-legs (the dachshund fixture, and the horse and the dog rendered here).
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shipped-fourleg");
    let mut drawings = vec![(
        "dachshund".to_string(),
        load_l8("fourleg-dachshund_l0_v00.sketch.png"),
        load_l8("fourleg-dachshund_l0_v00.mask.png"),
    )];
    for object in ["horse", "dog"] {
        let shard = render_example(&out.join(object), "fourleg", object);
        let samples = rdsr_formats::shard::read_shard(&shard).unwrap();
        let s = samples[13].decode(&shard).unwrap();
        let img = |v: Vec<u8>| image::GrayImage::from_raw(s.width, s.height, v).unwrap();
        drawings.push((object.to_string(), img(s.sketch.clone().unwrap()), img(s.mask.clone())));
    }
    for (name, sketch, mask) in &drawings {
        // Dark lines on white at 2x, as a person's drawing would be.
        let big = image::GrayImage::from_fn(sketch.width() * 2, sketch.height() * 2, |x, y| {
            image::Luma([255 - sketch.get_pixel(x / 2, y / 2)[0]])
        });
        big.save(d.join(format!("{name}.png"))).unwrap();
        let for_refine = |steps: Option<&str>| {
            let res = d.join(format!("out-{}", steps.unwrap_or("default")));
            let mut c = Command::new(env!("CARGO_BIN_EXE_rdsr-infer"));
            c.arg(d.join(format!("{name}.png"))).args(["--save-input", "--model", MODEL]).arg("--out").arg(&res);
            if let Some(n) = steps {
                c.args(["--refine", n]);
            }
            let r = c.output().unwrap();
            assert!(r.status.success(), "{name}: {}", String::from_utf8_lossy(&r.stderr));
            let mesh = rdsr_formats::io::read_mesh(&res.join(format!("{name}.obj"))).unwrap();
            assert_closed_genus0(&mesh, rdsr_formats::topology::topology(&mesh).components);
            let prepared = image::open(res.join(format!("{name}.mask.png"))).unwrap().to_luma8();
            front_iou(&mesh, &prepared)
        };
        let (refined, raw) = (for_refine(None), for_refine(Some("0")));
        println!(
            "{name}: hard front silhouette IoU {refined:.3} (default refinement), {raw:.3} (--refine 0); mask {} px",
            mask.as_raw().iter().filter(|&&v| v > 127).count()
        );
        assert!(refined >= 0.90, "{name}: front IoU {refined:.3} with the shipped model");
    }
}

/// The inflation refined through the shipped SR-Net (`--method inflate
/// --refine N --sr models/fourleg-cpu/sr`) draws its meshes with that
/// SR-Net for the preview, before and after refinement.
#[test]
fn refined_inflation_is_drawn_by_the_refinement_sr_net() {
    use rdsr_infer::reconstruct::Method;
    let sr = Path::new(MODEL).join("sr");
    let args = rdsr_infer::refine::RefineArgs { refine: Some(2), refine_config: None, sr: Some(sr) };
    let rec = rdsr_infer::refine::load(Method::Inflate, None, &args, Default::default(), Default::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("dog.png");
    load_l8("fourleg-dachshund_l0_v00.sketch.png").save(&src).unwrap();
    let prepared = rdsr_infer::sketch_input::prepare_file(&src, None, &Default::default()).unwrap();
    let p = rec.reconstruct(&prepared).unwrap();
    for mesh in [&p.mesh, p.unrefined.as_ref().unwrap()] {
        let s = rec.sketch_of(mesh).unwrap();
        assert_eq!((s.values.len(), s.resolution), (32 * 32, 32));
        assert!(s.values.iter().any(|&v| v > 0.5), "SR-Net drew no line");
    }
}
