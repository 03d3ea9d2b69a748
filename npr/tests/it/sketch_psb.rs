//! Line drawings of the real meshes of `../shared/data/psb-sample` (one per
//! Princeton category), prepared as the pipeline prepares them (cleaned,
//! normalised, the two bilateral levels): no NaN and no failure on any
//! level, and the contour-only drawing lies on the boundary of the
//! ray-cast silhouette (plus its inner occlusion boundaries) and covers
//! the outer boundary.

use crate::skip;
use rdsr_npr::lines::config::NprConfig;
use rdsr_npr::lines::sketch::{Lines, Sketcher};
use rdsr_npr::render::bvh::MeshBvh;
use rdsr_npr::render::raycast::hit_buffer;
use rdsr_prep::config::PrepConfig;
use std::path::PathBuf;

/// The psb-sample meshes from `$RDSR_SHARED` or the project's `../shared`;
/// `None` (the test is skipped, as the Python oracles are) when absent.
fn sample_meshes() -> Option<Vec<PathBuf>> {
    let dir = skip::shared("data/psb-sample")?;
    let entries = std::fs::read_dir(&dir).unwrap();
    let mut v: Vec<PathBuf> =
        entries.map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "off")).collect();
    v.sort();
    assert_eq!(v.len(), 19);
    Some(v)
}

/// Distances (pixels) from every pixel of `from` to the nearest pixel of `to` (brute force).
fn distances(from: &[(i32, i32)], to: &[(i32, i32)]) -> Vec<f64> {
    from.iter()
        .map(|a| {
            to.iter().map(|b| (((a.0 - b.0).pow(2) + (a.1 - b.1).pow(2)) as f64).sqrt()).fold(f64::INFINITY, f64::min)
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

#[test]
fn psb_sample_contours_follow_the_silhouette_and_nothing_is_nan() {
    let prep = PrepConfig::default();
    let npr = NprConfig::default();
    let mut rows = Vec::new();
    let Some(meshes) = sample_meshes() else { return };
    for path in meshes {
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let raw = rdsr_formats::io::read_mesh(&path).unwrap();
        let (clean, _) = rdsr_formats::clean::clean(&raw, &name).unwrap();
        let (level0, _) = rdsr_prep::normalise::normalise(&clean);
        let (_, views) = rdsr_prep::views::views(&rdsr_prep::pca::pca(&level0), &prep.views);
        let levels = [
            level0.rounded_to_f32(),
            rdsr_prep::bilateral::bilateral_filter(&level0, &prep.level1).rounded_to_f32(),
            rdsr_prep::bilateral::bilateral_filter(&level0, &prep.level2).rounded_to_f32(),
        ];
        let (mut chamfers, mut covers, mut inner_share) = (Vec::new(), Vec::new(), Vec::new());
        for (level, mesh) in levels.into_iter().enumerate() {
            let sk = Sketcher::new(mesh.clone(), &npr);
            let c = &sk.curvature;
            assert!(c.k1.iter().chain(&c.k2).chain(c.dcurv.iter().flatten()).all(|x| x.is_finite()), "{name} l{level}");
            assert!(sk.feature_size.is_finite() && sk.feature_size > 0.0);
            let bvh = MeshBvh::new(&mesh);
            for v in [0usize, 14, 25] {
                let view = &views[v];
                let cam = &view.front.camera;
                let all = sk.draw(cam, view.object_scale, Lines::All);
                assert!(all.polylines.iter().flat_map(|l| &l.points).all(|p| p[0].is_finite() && p[1].is_finite()));
                if level != 0 {
                    continue;
                }
                let d = sk.draw(cam, view.object_scale, Lines::Contours);
                let w = cam.width as i32;
                let hits = hit_buffer(&bvh, cam, view.object_scale);
                let at = |x: i32, y: i32| -> Option<f32> {
                    (x >= 0 && y >= 0 && x < w && y < w).then(|| hits[(y * w + x) as usize].map(|h| h.t)).flatten()
                };
                let (mut outer, mut boundary, mut drawn) = (Vec::new(), Vec::new(), Vec::new());
                for y in 0..w {
                    for x in 0..w {
                        if d.image[(y * w + x) as usize] != 0 {
                            drawn.push((x, y));
                        }
                        let Some(t) = at(x, y) else { continue };
                        let nb = [(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)];
                        if nb.iter().any(|&(a, b)| at(a, b).is_none()) {
                            outer.push((x, y));
                            boundary.push((x, y));
                        } else if nb.iter().any(|&(a, b)| at(a, b).is_some_and(|s| s - t > 0.1)) {
                            // The near side of a jump in depth: an inner occlusion boundary.
                            boundary.push((x, y));
                        }
                    }
                }
                let d_to_b = distances(&drawn, &boundary);
                let o_to_d = distances(&outer, &drawn);
                chamfers.push(0.5 * (mean(&d_to_b) + mean(&o_to_d)));
                covers.push(o_to_d.iter().filter(|&&x| x <= 2.0).count() as f64 / o_to_d.len() as f64);
                inner_share.push(d_to_b.iter().filter(|&&x| x <= 1.5).count() as f64 / d_to_b.len().max(1) as f64);
            }
        }
        let worst_chamfer = chamfers.iter().copied().fold(0.0, f64::max);
        let worst_cover = covers.iter().copied().fold(1.0, f64::min);
        let worst_on = inner_share.iter().copied().fold(1.0, f64::min);
        println!(
            "{name:>4}: symmetric chamfer worst {worst_chamfer:.3} px, outer boundary covered within 2 px worst {:.1}%, drawn pixels within 1.5 px of a boundary worst {:.1}%",
            100.0 * worst_cover,
            100.0 * worst_on
        );
        rows.push((name, worst_chamfer, worst_cover));
    }
    let bad: Vec<_> = rows.iter().filter(|r| r.1 >= 1.0 || r.2 < 0.95).collect();
    assert!(bad.is_empty(), "{bad:?}");
}
