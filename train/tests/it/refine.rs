//! Test-time refinement (`rdsr_train::refine`): a mesh that is too small
//! and the wrong shape, refined against the front silhouette of a known
//! ellipsoid, comes out with the ellipsoid's hard front silhouette (the
//! z-buffer of the geometry, not the differentiable image): IoU >= 0.95
//! and its pixel count within 3%. Bad meshes and inputs are errors.

use glam::DVec3;
use rdsr_formats::frame::six_cameras;
use rdsr_formats::measure::metrics::mask_iou;
use rdsr_train::refine::{Cancelled, RefineConfig, Refiner, Run};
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
    let config = RefineConfig { steps: 80, learning_rate: 5e-3, normal_prior_weight: 0.0, ..RefineConfig::default() };
    let refiner = Refiner::new(config, None).unwrap();
    assert!(!refiner.uses_sketch());
    let r = refiner.refine(&start, &faces, &vec![0; SIZE * SIZE], &mask, SIZE, &Run::default()).unwrap();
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
    let again = refiner.refine(&start, &faces, &vec![0; SIZE * SIZE], &mask, SIZE, &Run::default()).unwrap();
    assert_eq!(again.positions, r.positions);
}

#[test]
fn bad_meshes_and_inputs_are_errors() {
    let (p, f) = sphere(DVec3::splat(0.4), DVec3::ZERO);
    let refiner =
        Refiner::new(RefineConfig { steps: 2, normal_prior_weight: 0.0, ..RefineConfig::default() }, None).unwrap();
    let none = Run::default();
    let blank = vec![0u8; SIZE * SIZE];
    let mut bad = f.clone();
    bad[3][1] = p.len() as u32;
    let e = refiner.refine(&p, &bad, &blank, &blank, SIZE, &none).err().unwrap().to_string();
    assert!(e.contains("face 3 refers to vertex"), "{e}");
    let e = refiner.refine(&p, &f, &blank[1..], &blank, SIZE, &none).err().unwrap().to_string();
    assert!(e.contains("128x128"), "{e}");
    let e = refiner.refine(&[], &[], &blank, &blank, SIZE, &none).err().unwrap().to_string();
    assert!(e.contains("empty"), "{e}");
    let e = refiner.refine(&p, &f, &vec![0; 100 * 100], &vec![0; 100 * 100], 100, &none).err().unwrap().to_string();
    assert!(e.contains("not a multiple"), "{e}");
    let e =
        Refiner::new(RefineConfig { learning_rate: 0.0, ..RefineConfig::default() }, None).err().unwrap().to_string();
    assert!(e.contains("learning rate"), "{e}");
    let e = Refiner::new(RefineConfig::default(), Some(std::path::Path::new("/nonexistent/sr"))).err().unwrap();
    assert!(format!("{e:#}").contains("/nonexistent/sr"), "{e:#}");
}

/// The front normal map (camera space, unit) of a mesh, and its mask.
fn front_normals(positions: &[DVec3], faces: &[[u32; 3]]) -> (Vec<DVec3>, Vec<bool>) {
    let cams = six_cameras(3.0, 50.0, SIZE as u32, SIZE as u32);
    let device = rdsr_train::backend::Backend::Flex.device();
    let r = Renderer::new(positions.len(), faces.to_vec(), &cams[..1], &cams[0], Default::default(), &device).unwrap();
    let f = r.front(rdsr_train::host::positions_tensor(positions, &device)).unwrap();
    let n = f.normal.into_data().try_to_vec::<f32>().unwrap();
    let m = f.mask.into_data().try_to_vec::<f32>().unwrap();
    let px = SIZE * SIZE;
    let normals = (0..px)
        .map(|i| DVec3::new(n[i] as f64, n[px + i] as f64, n[2 * px + i] as f64) * 2.0 - DVec3::ONE)
        .map(|v| v.normalize_or_zero())
        .collect();
    (normals, m.iter().map(|&v| v > 0.5).collect())
}

/// Mean angle (degrees) between two front normal maps where both cover.
fn normal_angle(a: &(Vec<DVec3>, Vec<bool>), b: &(Vec<DVec3>, Vec<bool>)) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for i in 0..a.0.len() {
        if a.1[i] && b.1[i] {
            sum += a.0[i].dot(b.0[i]).clamp(-1.0, 1.0).acos().to_degrees();
            n += 1;
        }
    }
    sum / n as f64
}

/// The normal prior (at its default 32x32) turns a fin (the right silhouette, flat in depth) round
/// towards the prior mesh's front normals; without a prior mesh it is an
/// error; the progress callback sees every step and can cancel.
#[test]
fn the_normal_prior_rounds_a_fin_and_progress_can_cancel() {
    let (round, rf) = sphere(DVec3::new(0.6, 0.35, 0.35), DVec3::ZERO);
    let (fin, ff) = sphere(DVec3::new(0.6, 0.35, 0.05), DVec3::ZERO);
    let mask: Vec<u8> = front_mask(&round, &rf).iter().map(|&b| if b { 255 } else { 0 }).collect();
    let sketch = vec![0u8; SIZE * SIZE];
    let prior_map = front_normals(&round, &rf);
    let before = normal_angle(&front_normals(&fin, &ff), &prior_map);
    let config = RefineConfig { steps: 60, normal_prior_weight: 1.0, ..RefineConfig::default() };
    let refiner = Refiner::new(config, None).unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let progress = |step: usize, steps: usize| {
        assert_eq!(steps, 60);
        assert_eq!(step, calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
        true
    };
    let run = Run { prior: Some((&round, &rf)), progress: Some(&progress), ..Run::default() };
    let r = refiner.refine(&fin, &ff, &sketch, &mask, SIZE, &run).unwrap();
    assert_eq!(calls.into_inner(), 61);
    let after = normal_angle(&front_normals(&r.positions, &ff), &prior_map);
    let depth =
        |p: &[DVec3]| p.iter().map(|v| v.z).fold(f64::MIN, f64::max) - p.iter().map(|v| v.z).fold(f64::MAX, f64::min);
    eprintln!(
        "front normals against the prior's: {before:.1} -> {after:.1} deg; depth {:.3} -> {:.3}",
        depth(&fin),
        depth(&r.positions)
    );
    assert!(after < 0.6 * before, "the prior did not round the fin: {before:.1} -> {after:.1} deg");
    assert!(depth(&r.positions) > 1.5 * depth(&fin), "the fin did not thicken");
    // Without the prior's mesh, with the prior on: an error, not a silent skip.
    let e = refiner.refine(&fin, &ff, &sketch, &mask, SIZE, &Run::default()).err().unwrap().to_string();
    assert!(e.contains("no prior mesh"), "{e}");
    // A callback that says stop: Cancelled after its step.
    let stop = |step: usize, _: usize| step < 3;
    let run = Run { prior: Some((&round, &rf)), progress: Some(&stop), steps: Some(10), guide: None };
    let e = refiner.refine(&fin, &ff, &sketch, &mask, SIZE, &run).err().unwrap();
    assert!(e.downcast_ref::<Cancelled>().is_some(), "{e:#}");
}

/// The hard silhouettes of the five unseen views (64x64) of a mesh.
fn unseen_masks(positions: &[DVec3], faces: &[[u32; 3]]) -> Vec<bool> {
    let cams = six_cameras(3.0, 50.0, 64, 64);
    let device = rdsr_train::backend::Backend::Flex.device();
    let r = Renderer::new(positions.len(), faces.to_vec(), &cams[1..], &cams[1], Default::default(), &device).unwrap();
    let xyz: Vec<f32> = positions.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    r.hard_silhouettes(&xyz, 1).unwrap()
}

/// The guide's terms: a sphere with the right front silhouette but too
/// thin in depth takes the guide's depth (an ellipsoid elongated along the
/// view) in the other five views' hard silhouettes, while its front
/// silhouette stays; the front depth term alone thickens it too; without
/// either, or without a guide, it keeps its depth.
#[test]
fn the_unseen_views_follow_the_guide_mesh() {
    let (start, faces) = sphere(DVec3::new(0.45, 0.45, 0.25), DVec3::ZERO);
    let (guide, gf) = sphere(DVec3::new(0.45, 0.45, 0.75), DVec3::ZERO);
    let front = front_mask(&guide, &gf);
    let mask: Vec<u8> = front.iter().map(|&b| if b { 255 } else { 0 }).collect();
    let sketch = vec![0u8; SIZE * SIZE];
    let want = unseen_masks(&guide, &gf);
    let before = mask_iou(&unseen_masks(&start, &faces), &want);
    let refined = |views_weight: f64, depth_weight: f64, guide: Option<(&[DVec3], &[[u32; 3]])>| {
        let config =
            RefineConfig { steps: 80, normal_prior_weight: 0.0, views_weight, depth_weight, ..RefineConfig::default() };
        Refiner::new(config, None).unwrap().refine(
            &start,
            &faces,
            &sketch,
            &mask,
            SIZE,
            &Run { guide, ..Run::default() },
        )
    };
    let g = Some((&guide[..], &gf[..]));
    let (views, depth, neither) =
        (refined(1.0, 0.0, g).unwrap(), refined(0.0, 1.0, g).unwrap(), refined(0.0, 0.0, g).unwrap());
    let iou = |r: &rdsr_train::refine::Refined| mask_iou(&unseen_masks(&r.positions, &faces), &want);
    let front_iou = mask_iou(&front_mask(&views.positions, &faces), &front);
    eprintln!(
        "unseen views' IoU {before:.3} -> {:.3} with the views' term, {:.3} with the depth term, {:.3} with neither; front {front_iou:.3}",
        iou(&views),
        iou(&depth),
        iou(&neither)
    );
    assert!(before < 0.8, "the start must be far off ({before:.3})");
    assert!(iou(&views) >= 0.9, "unseen views' IoU with the term {:.3}", iou(&views));
    assert!(iou(&neither) < before + 0.05, "without the terms the depth should stay ({:.3})", iou(&neither));
    // The depth term sees the front relief alone: the front's farthest reach along the view.
    let relief = |r: &rdsr_train::refine::Refined| r.positions.iter().map(|p| p.z.abs()).fold(0.0, f64::max);
    eprintln!("relief along the view: {:.3} with the depth term, {:.3} with neither", relief(&depth), relief(&neither));
    assert!(relief(&depth) > relief(&neither) + 0.1, "the depth term did not deepen the front ({:.3})", relief(&depth));
    assert!(front_iou >= 0.95, "the front silhouette must stay ({front_iou:.3})");
    assert_eq!(refined(1.0, 1.0, None).unwrap().positions, neither.positions, "no guide: the terms are off");
}
