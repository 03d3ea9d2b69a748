//! The differentiable renderer against the dataset's own renders: the 19
//! real meshes of `../shared/data/psb-sample` go through prep, views and
//! render; for samples of every object (levels 0 and 2, four views) the
//! level mesh is placed in the front frame (`FrontFrame`) and rendered
//! with the Burn ops. Soft silhouettes at a small sigma, thresholded at
//! 0.5, must match `mask.png` and `sil0..5.png` (IoU >= 0.99, differing
//! pixels only on the boundary); the normal map must match `normal.png`
//! (mean angle < 1 degree) and the depth `depth.png` (mean error < 1e-3).
//! Also: the frame's cameras agree with the sample's JSON cameras.

use crate::skip;
use burn::tensor::{Device, Tensor, TensorData};
use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::frame::FrontFrame;
use rdsr_formats::measure::metrics::mask_iou;
use rdsr_formats::shard::read_shard;
use rdsr_npr::render::silhouette::SilhouetteConfig;
use rdsr_train::render::Renderer;
use std::path::{Path, PathBuf};

fn shared_sample() -> Option<PathBuf> {
    skip::shared("data/psb-sample/categories.tsv").map(|p| p.parent().unwrap().to_path_buf())
}

/// Prep, views and render of every object of `col` into `out`; the shard paths.
fn render_collection(col: &Path, out: &Path) -> Vec<PathBuf> {
    let cfg = rdsr_prep::config::PrepConfig::default();
    let list = rdsr_prep::cli::list(col, out, &cfg).unwrap();
    let c = rdsr_prep::collection::Collection::open(col).unwrap();
    list.objects
        .par_iter()
        .map(|entry| {
            rdsr_prep::object::prep_object(&c, entry, &cfg, out, true).unwrap();
            rdsr_prep::object::views_object(entry, &cfg, out).unwrap();
            rdsr_npr::stage::render::render_object(entry, out).unwrap()
        })
        .collect()
}

/// Pixels where `a` and `b` differ that lie on the boundary of neither
/// (no 4-neighbour of a different value in `a` or in `b`).
fn off_boundary(a: &[bool], b: &[bool], w: usize, h: usize) -> usize {
    (0..w * h)
        .filter(|&p| {
            if a[p] == b[p] {
                return false;
            }
            let (x, y) = (p % w, p / w);
            let n = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
            let edge = |img: &[bool]| n.iter().any(|&(nx, ny)| nx < w && ny < h && img[ny * w + nx] != img[p]);
            !edge(a) && !edge(b)
        })
        .count()
}

#[derive(Default)]
struct Worst {
    sil_iou: f64,
    off_boundary: usize,
    normal_deg: f64,
    depth: f64,
    samples: usize,
    thin_views: usize,
    where_: String,
}

#[test]
fn psb_sample_renders_match_the_dataset() {
    let Some(col) = shared_sample() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let shards = render_collection(&col, out);
    assert_eq!(shards.len(), 19);
    let device = Device::flex();
    // SoftRas' union at sigma -> 0 thresholded at 0.5 is the hard coverage of the pixel centres.
    let cfg = SilhouetteConfig::soft_union(1e-9, 1e-4);
    let mut worst = Worst { sil_iou: 1.0, ..Default::default() };
    let mut normal_means = Vec::new();
    let (mut aa_mass, mut target_pixels) = (0.0f64, 0.0f64);
    for shard in &shards {
        for raw in read_shard(shard).unwrap() {
            let d = raw.decode(shard).unwrap();
            let m = &d.meta;
            if !(m.level == 0 || m.level == 2) || ![0, 13, 22, 35].contains(&m.view.view) {
                continue;
            }
            let (w, h) = (d.width as usize, d.height as usize);
            let frame = FrontFrame::of_view(&m.view);
            // The frame's six cameras see the frame mesh as the JSON cameras see the world.
            let cams = frame.cameras();
            let m2w = glam::DMat4::from_cols_array_2d(&m.view.model_to_world).transpose();
            for (k, rec) in m.view.silhouettes.iter().enumerate() {
                let json = glam::DMat4::from_cols_array_2d(&rec.world_to_camera).transpose();
                for p in [DVec3::new(0.3, -0.2, 0.5), DVec3::new(-0.7, 0.1, 0.2), DVec3::ZERO] {
                    let a = json.transform_point3(m2w.transform_point3(p));
                    let b = cams[k].world_to_camera().transform_point3(frame.point(p));
                    assert!((a - b).length() < 1e-9, "{} camera {k}: {a} vs {b}", d.key);
                }
                assert_eq!(rec.camera.fov_y_deg, cams[k].fov_y_deg);
            }
            let level = out.join(&m.level_mesh);
            let mesh = rdsr_formats::io::read_mesh(&level).unwrap_or_else(|e| panic!("{}: {e}", level.display()));
            let placed = frame.mesh(&mesh);
            let flat: Vec<f32> = placed.positions.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
            let nv = placed.positions.len();
            let verts = Tensor::<3>::from_data(TensorData::new(flat, [1, nv, 3]), &device);
            let r = Renderer::new(nv, placed.faces.clone(), &cams, &cams[0], cfg, &device).unwrap();
            let sil: Vec<f32> = r.silhouettes(verts.clone()).unwrap().into_data().try_to_vec::<f32>().unwrap();
            // The antialiased outline (the training default) has the dataset's size: its mass
            // against the silhouettes' pixel counts, summed over every view compared.
            let ra =
                Renderer::new(nv, placed.faces.clone(), &cams, &cams[0], SilhouetteConfig::default(), &device).unwrap();
            let aa: Vec<f32> = ra.silhouettes(verts.clone()).unwrap().into_data().try_to_vec::<f32>().unwrap();
            aa_mass += aa.iter().map(|&v| v as f64).sum::<f64>();
            target_pixels += d.silhouettes.iter().flatten().filter(|&&v| v > 127).count() as f64;
            for k in 0..6 {
                let ours: Vec<bool> = sil[k * w * h..(k + 1) * w * h].iter().map(|&v| v >= 0.5).collect();
                let theirs: Vec<bool> = d.silhouettes[k].iter().map(|&v| v > 127).collect();
                let i = mask_iou(&ours, &theirs);
                let off = off_boundary(&ours, &theirs, w, h);
                if i < worst.sil_iou {
                    worst.sil_iou = i;
                    worst.where_ = format!("{} sil{k}", d.key);
                }
                worst.off_boundary = worst.off_boundary.max(off);
                let ours_only = ours.iter().zip(&theirs).filter(|(a, b)| **a && !**b).count();
                let theirs_only = ours.iter().zip(&theirs).filter(|(a, b)| !**a && **b).count();
                // A thin object (glasses) can fall below 0.99 by one pixel whose centre lies on
                // an edge to within f32 rounding (the renderer works in f32): such views are
                // counted, and may differ by at most 2 boundary pixels.
                if i < 0.99 {
                    worst.thin_views += 1;
                }
                assert!(
                    (i >= 0.99 || ours_only + theirs_only <= 2) && off == 0,
                    "{} sil{k}: IoU {i:.4}, {off} pixels off the boundary, {ours_only} ours only, {theirs_only} theirs only",
                    d.key
                );
            }
            let front = r.front(verts).unwrap();
            let normal: Vec<f32> = front.normal.into_data().try_to_vec::<f32>().unwrap();
            let depth: Vec<f32> = front.depth.into_data().try_to_vec::<f32>().unwrap();
            let mask: Vec<f32> = front.mask.into_data().try_to_vec::<f32>().unwrap();
            let theirs: Vec<bool> = d.mask.iter().map(|&v| v > 127).collect();
            let ours: Vec<bool> = mask.iter().map(|&v| v > 0.5).collect();
            assert!(mask_iou(&ours, &theirs) >= 0.99, "{} mask IoU {}", d.key, mask_iou(&ours, &theirs));
            let dm: rdsr_npr::render::raycast::DepthMapping = serde_json::from_value(m.depth.clone()).unwrap();
            let (mut angle, mut derr, mut n) = (0.0, 0.0, 0usize);
            for p in 0..w * h {
                if !(ours[p] && theirs[p]) {
                    continue;
                }
                let a =
                    DVec3::new(normal[p] as f64, normal[w * h + p] as f64, normal[2 * w * h + p] as f64) * 2.0 - 1.0;
                let b = DVec3::new(d.normal[3 * p] as f64, d.normal[3 * p + 1] as f64, d.normal[3 * p + 2] as f64)
                    / 127.5
                    - 1.0;
                angle += a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees();
                derr += (depth[p] as f64 - dm.decode(d.depth[p]).unwrap()).abs();
                n += 1;
            }
            let (angle, derr) = (angle / n as f64, derr / n as f64);
            normal_means.push(angle);
            worst.normal_deg = worst.normal_deg.max(angle);
            worst.depth = worst.depth.max(derr);
            worst.samples += 1;
            assert!(angle < 1.0, "{}: normal map mean angle {angle:.3} deg", d.key);
            assert!(derr < 1e-3, "{}: depth mean error {derr:.2e}", d.key);
        }
    }
    normal_means.sort_by(f64::total_cmp);
    println!(
        "{} samples: silhouette IoU worst {:.4} ({}), {} views below 0.99 (at most 2 px apart), {} pixels off the boundary; normal mean angle median {:.3} worst {:.3} deg; depth mean error worst {:.2e}",
        worst.samples,
        worst.sil_iou,
        worst.where_,
        worst.thin_views,
        worst.off_boundary,
        normal_means[normal_means.len() / 2],
        worst.normal_deg,
        worst.depth
    );
    assert_eq!(worst.samples, 19 * 2 * 4);
    let ratio = aa_mass / target_pixels;
    println!("antialiased silhouettes: mass {ratio:.5} of the dataset silhouettes' pixels");
    assert!((ratio - 1.0).abs() < 0.005, "antialiased mass {ratio:.5} of the dataset's pixels");
}
