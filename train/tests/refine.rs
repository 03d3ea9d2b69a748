//! Test-time refinement (`rdsr_train::refine`): a mesh that is too small
//! and the wrong shape, refined against the front silhouette of a known
//! ellipsoid, comes out with the ellipsoid's hard front silhouette (the
//! z-buffer of the geometry, not the differentiable image): IoU >= 0.95
//! and its pixel count within 3%. Bad meshes and inputs are errors.

use glam::DVec3;
use rdsr_formats::frame::six_cameras;
use rdsr_formats::measure::metrics::mask_iou;
use rdsr_train::refine::{RefineConfig, Refiner};
use rdsr_train::render::Renderer;
use rdsr_train::template::Template;

const SIZE: usize = 128;

/// The hard front silhouette (128x128, the dataset's front camera) of a mesh.
fn front_mask(positions: &[DVec3], faces: &[[u32; 3]]) -> Vec<bool> {
    let cams = six_cameras(3.0, 50.0, SIZE as u32, SIZE as u32);
    let device = rdsr_train::backend::Backend::Flex.device();
    let r = Renderer::new(positions.len(), faces.to_vec(), &cams[..1], &cams[0], Default::default(), &device).unwrap();
    let xyz: Vec<f32> = positions.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    r.hard_silhouettes(&xyz, 1).unwrap()
}

fn sphere(radius: DVec3, shift: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let t = Template::icosphere(3, 1.0);
    (t.positions.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * radius + shift).collect(), t.faces)
}

#[test]
fn refinement_moves_a_mesh_onto_the_drawings_silhouette() {
    let (target, tf) = sphere(DVec3::new(0.7, 0.45, 0.45), DVec3::new(0.1, -0.05, 0.0));
    let truth = front_mask(&target, &tf);
    let mask: Vec<u8> = truth.iter().map(|&b| if b { 255 } else { 0 }).collect();
    let (start, faces) = sphere(DVec3::splat(0.4), DVec3::ZERO);
    let before = mask_iou(&front_mask(&start, &faces), &truth);
    let refiner =
        Refiner::new(RefineConfig { steps: 80, learning_rate: 5e-3, ..RefineConfig::default() }, None).unwrap();
    assert!(!refiner.uses_sketch());
    let r = refiner.refine(&start, &faces, &vec![0; SIZE * SIZE], &mask, SIZE).unwrap();
    let after = front_mask(&r.positions, &faces);
    let iou = mask_iou(&after, &truth);
    let count = |m: &[bool]| m.iter().filter(|&&b| b).count() as f64;
    let ratio = count(&after) / count(&truth);
    eprintln!(
        "front IoU {before:.3} -> {iou:.3}, pixels {ratio:.3} of the target's, loss {:.4} -> {:.4}",
        r.losses[0],
        r.losses[r.losses.len() - 1]
    );
    assert!(before < 0.8, "the start must be far off ({before:.3})");
    assert!(iou >= 0.95, "front IoU after refinement {iou:.3}");
    assert!((ratio - 1.0).abs() <= 0.03, "pixel ratio {ratio:.3}");
    assert_eq!(r.losses.len(), 81);
    assert!(r.losses[80] < r.losses[0]);
    assert_eq!(r.normals.len(), start.len());
    assert!(r.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-3));
    // Deterministic: the same input gives the same vertices.
    let again = refiner.refine(&start, &faces, &vec![0; SIZE * SIZE], &mask, SIZE).unwrap();
    assert_eq!(again.positions, r.positions);
}

#[test]
fn bad_meshes_and_inputs_are_errors() {
    let (p, f) = sphere(DVec3::splat(0.4), DVec3::ZERO);
    let refiner = Refiner::new(RefineConfig { steps: 2, ..RefineConfig::default() }, None).unwrap();
    let blank = vec![0u8; SIZE * SIZE];
    let mut bad = f.clone();
    bad[3][1] = p.len() as u32;
    let e = refiner.refine(&p, &bad, &blank, &blank, SIZE).err().unwrap().to_string();
    assert!(e.contains("face 3 refers to vertex"), "{e}");
    let e = refiner.refine(&p, &f, &blank[1..], &blank, SIZE).err().unwrap().to_string();
    assert!(e.contains("128x128"), "{e}");
    let e = refiner.refine(&[], &[], &blank, &blank, SIZE).err().unwrap().to_string();
    assert!(e.contains("empty"), "{e}");
    let e = refiner.refine(&p, &f, &vec![0; 100 * 100], &vec![0; 100 * 100], 100).err().unwrap().to_string();
    assert!(e.contains("not a multiple"), "{e}");
    let e =
        Refiner::new(RefineConfig { learning_rate: 0.0, ..RefineConfig::default() }, None).err().unwrap().to_string();
    assert!(e.contains("learning rate"), "{e}");
    let e = Refiner::new(RefineConfig::default(), Some(std::path::Path::new("/nonexistent/sr"))).err().unwrap();
    assert!(format!("{e:#}").contains("/nonexistent/sr"), "{e:#}");
}
