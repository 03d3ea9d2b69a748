//! Helpers of the infer tests: synthetic silhouettes, the example data's
//! fixtures, mesh checks (topology, orientation, self-intersection).
#![allow(dead_code)]

use glam::{DVec2, DVec3};
use image::{GrayImage, Luma};
use rdsr_formats::Mesh;
use rdsr_infer::front;
use std::path::PathBuf;

pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// The example-data samples committed as fixtures (sketch and mask PNGs
/// from `make render`'s test shards, level 0, one view per object).
pub const FIXTURES: [&str; 5] =
    ["blob-lumpy_l0_v12", "fourleg-dachshund_l0_v00", "fruit-pumpkin_l0_v13", "star-gear_l0_v14", "vase-bottle_l0_v00"];

pub fn load_l8(name: &str) -> GrayImage {
    image::open(data(name)).unwrap().into_luma8()
}

/// 128x128 mask of the pixels whose centre satisfies `inside(u, v)`.
pub fn mask_from(inside: impl Fn(f64, f64) -> bool) -> GrayImage {
    GrayImage::from_fn(128, 128, |x, y| Luma([if inside(x as f64, y as f64) { 255 } else { 0 }]))
}

/// The exact front silhouette of the sphere of radius `r` about the look-at point.
pub fn sphere_mask(r: f64) -> GrayImage {
    let q2 = r * r / (9.0 - r * r);
    mask_from(|u, v| front::to_normalised(u, v).length_squared() <= q2)
}

pub fn ellipse_mask() -> GrayImage {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    mask_from(|u, v| {
        let (x, y) = (u - 63.5, v - 60.0);
        let (a, b) = (c * x + s * y, -s * x + c * y);
        (a / 44.0).powi(2) + (b / 22.0).powi(2) <= 1.0
    })
}

pub fn l_mask() -> GrayImage {
    mask_from(|u, v| {
        ((30.0..=60.0).contains(&u) && (20.0..=100.0).contains(&v))
            || ((30.0..=100.0).contains(&u) && (75.0..=100.0).contains(&v))
    })
}

/// A disc with a wedge cut out of its right side.
pub fn notch_mask() -> GrayImage {
    mask_from(|u, v| {
        let d = DVec2::new(u - 64.0, v - 64.0);
        d.length() <= 40.0 && !(d.x > 0.0 && d.y.abs() < 0.45 * d.x)
    })
}

pub fn two_discs_mask() -> GrayImage {
    mask_from(|u, v| DVec2::new(u - 35.0, v - 64.0).length() <= 20.0 || DVec2::new(u - 95.0, v - 50.0).length() <= 14.0)
}

pub fn annulus_mask() -> GrayImage {
    mask_from(|u, v| {
        let r = DVec2::new(u - 64.0, v - 64.0).length();
        r <= 40.0 && r > 15.0
    })
}

pub fn as_bools(m: &GrayImage) -> Vec<bool> {
    m.pixels().map(|p| p[0] > 127).collect()
}

pub fn iou(a: &GrayImage, b: &GrayImage) -> f64 {
    rdsr_formats::measure::metrics::mask_iou(&as_bools(a), &as_bools(b))
}

/// Closed, edge-manifold, consistently oriented, `components` components of
/// genus 0 (V - E + F = 2 each), positive volume (outward).
pub fn assert_closed_genus0(mesh: &Mesh, components: usize) {
    let t = rdsr_formats::topology::topology(mesh);
    assert!(t.closed, "boundary edges: {}", t.boundary_edges);
    assert!(t.edge_manifold, "non-manifold edges: {}", t.non_manifold_edges);
    assert_eq!(t.inconsistently_oriented_edges, 0);
    assert_eq!(t.components, components);
    assert_eq!(t.euler_characteristic, 2 * components as i64);
    assert_eq!(t.genus, Some(0));
    assert!(mesh.signed_volume() > 0.0, "inward-oriented: volume {}", mesh.signed_volume());
    // Every face is non-degenerate.
    let min_area = mesh.face_areas().into_iter().fold(f64::INFINITY, f64::min);
    assert!(min_area > 0.0, "degenerate face");
}

/// Möller-Trumbore segment p-q against triangle (a, b, c), touching included.
fn segment_hits(p: DVec3, q: DVec3, a: DVec3, b: DVec3, c: DVec3) -> bool {
    let d = q - p;
    let (e1, e2) = (b - a, c - a);
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det.abs() < 1e-18 {
        return false;
    }
    let s = p - a;
    let u = s.dot(h) / det;
    let qv = s.cross(e1);
    let v = d.dot(qv) / det;
    let t = e2.dot(qv) / det;
    (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && (0.0..=1.0).contains(&t)
}

/// Pairs of faces that share no vertex and intersect (an edge of one
/// through the other), found by a sweep over x-sorted bounding boxes.
pub fn self_intersections(mesh: &Mesh) -> usize {
    let boxes: Vec<(DVec3, DVec3)> = (0..mesh.faces.len())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            (a.min(b).min(c), a.max(b).max(c))
        })
        .collect();
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&i, &j| boxes[i].0.x.total_cmp(&boxes[j].0.x));
    let mut hits = 0;
    for (k, &f) in order.iter().enumerate() {
        for &g in &order[k + 1..] {
            if boxes[g].0.x > boxes[f].1.x {
                break;
            }
            let (lo, hi) = (boxes[f].0.max(boxes[g].0), boxes[f].1.min(boxes[g].1));
            if lo.y > hi.y || lo.z > hi.z {
                continue;
            }
            let (ff, gg) = (mesh.faces[f], mesh.faces[g]);
            if ff.iter().any(|v| gg.contains(v)) {
                continue;
            }
            let (a, b) = (mesh.corners(f), mesh.corners(g));
            let cross = (0..3).any(|e| segment_hits(a[e], a[(e + 1) % 3], b[0], b[1], b[2]))
                || (0..3).any(|e| segment_hits(b[e], b[(e + 1) % 3], a[0], a[1], a[2]));
            if cross {
                hits += 1;
            }
        }
    }
    hits
}

#[path = "../../../../tests/support/render_example.rs"]
mod render_example;
#[allow(unused_imports)] // not every test file renders
pub use render_example::render_example;
