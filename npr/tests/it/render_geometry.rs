//! Analytic checks of the renderers: a sphere's silhouette area and normal
//! map, mirror symmetry of opposite silhouette views, and the rasterised
//! silhouette against the ray-cast mask of the same camera.

use glam::DVec3;
use rdsr_data::icosphere::icosphere;
use rdsr_formats::Camera;
use rdsr_npr::render::bvh::MeshBvh;
use rdsr_npr::render::raster::{silhouette, Culling};
use rdsr_npr::render::raycast::{render_front, DepthMapping};

fn camera(position: DVec3, up: DVec3) -> Camera {
    Camera {
        position: position.to_array(),
        target: [0.0; 3],
        up: up.to_array(),
        fov_y_deg: 50.0,
        width: 128,
        height: 128,
    }
}

const DEPTH: DepthMapping = DepthMapping { z_min: 1.8, z_max: 4.2 };

fn count(img: &[u8]) -> usize {
    img.iter().filter(|&&v| v == 255).count()
}

/// Pixels of the disc a sphere of radius r at distance d covers: its
/// silhouette cone has half-angle asin(r/d), so the image radius is
/// tan(asin(r/d)) / tan(fov/2) * h/2.
fn analytic_area(r: f64, d: f64, cam: &Camera) -> f64 {
    let rho = (r / d).asin().tan() / (cam.fov_y_deg.to_radians() / 2.0).tan() * cam.height as f64 / 2.0;
    std::f64::consts::PI * rho * rho
}

#[test]
fn sphere_silhouette_area_is_analytic() {
    let m = icosphere(5);
    let bvh = MeshBvh::new(&m);
    let n = m.vertex_normals();
    for (scale, dir) in [(1.0, DVec3::Z), (0.8, DVec3::new(1.0, 2.0, -0.5).normalize()), (1.2, -DVec3::X)] {
        let up = dir.any_orthonormal_vector();
        let cam = camera(dir * 3.0, up);
        let want = analytic_area(scale, 3.0, &cam);
        let ray = count(&render_front(&bvh, &m, &n, &cam, scale, &DEPTH).mask) as f64;
        let ras = count(&silhouette(&m, &cam, scale, Culling::BackFaces)) as f64;
        for got in [ray, ras] {
            assert!((got / want - 1.0).abs() < 0.01, "scale {scale}: {got} px vs analytic {want:.1}");
        }
    }
}

#[test]
fn sphere_normal_map_and_depth_are_analytic() {
    let m = icosphere(5);
    let bvh = MeshBvh::new(&m);
    let n = m.vertex_normals();
    let cam = camera(DVec3::new(0.3, 0.4, 2.0).normalize() * 3.0, DVec3::Y);
    let img = render_front(&bvh, &m, &n, &cam, 1.0, &DEPTH);
    let f = cam.frame();
    let (mut worst, mut sum, mut cnt) = (0.0f64, 0.0, 0);
    for i in 0..128 {
        for j in 0..128 {
            let k = i * 128 + j;
            let d = cam.ray_world(i as f64, j as f64);
            // Analytic hit with the unit sphere: |e + t d| = 1.
            let b = f.eye.dot(d);
            let disc = b * b - (f.eye.length_squared() - 1.0);
            // Skip background and the 1-pixel rim, where the polygonal and
            // the analytic outline differ.
            let rim = (i == 0 || j == 0 || i == 127 || j == 127)
                || [k - 129, k - 128, k - 127, k - 1, k + 1, k + 127, k + 128, k + 129]
                    .iter()
                    .any(|&q| img.mask[q] == 0);
            if img.mask[k] == 0 || disc <= 0.0 || rim {
                continue;
            }
            let p = f.eye + (-b - disc.sqrt()) * d;
            let nc = DVec3::new(p.dot(f.right), p.dot(f.up), -p.dot(f.forward));
            let got = DVec3::new(img.normal[3 * k] as f64, img.normal[3 * k + 1] as f64, img.normal[3 * k + 2] as f64)
                / 255.0
                * 2.0
                - 1.0;
            let a = got.normalize().dot(nc).clamp(-1.0, 1.0).acos().to_degrees();
            worst = worst.max(a);
            sum += a;
            cnt += 1;
            // Depth along -z within the 16-bit step plus the tessellation's sag.
            let z = (p - f.eye).dot(f.forward);
            let dz = (DEPTH.decode(img.depth[k]).unwrap() - z).abs();
            assert!(dz < 2e-3, "depth off by {dz} at {i},{j}");
        }
    }
    assert!(cnt > 5000);
    assert!(worst < 1.0, "worst {worst:.3} deg, mean {:.3}", sum / cnt as f64);
}

/// Mirror columns of a square 128x128 image.
fn mirror(img: &[u8]) -> Vec<u8> {
    let w = 128;
    (0..img.len()).map(|k| img[(k / w) * w + (w - 1 - k % w)]).collect()
}

/// The six silhouettes of a front view at direction p with up u.
fn six(m: &rdsr_formats::Mesh, p: DVec3, u: DVec3) -> Vec<Vec<u8>> {
    let r = (-p).cross(u).normalize();
    [(p, u), (-p, u), (-r, u), (r, u), (u, -p), (-u, p)]
        .iter()
        .map(|&(d, up)| silhouette(m, &camera(d * 3.0, up), 1.0, Culling::None))
        .collect()
}

#[test]
fn opposite_views_mirror_each_other() {
    // Seen from -p with the same up, an object symmetric about the plane
    // through the origin normal to p projects to the column mirror of its
    // view from p. An ellipsoid along the view axes is symmetric about all
    // three planes: front/back, left/right and top/bottom mirror exactly.
    let mut m = icosphere(4);
    for p in &mut m.positions {
        *p *= DVec3::new(1.0, 0.6, 0.35);
    }
    let s = six(&m, DVec3::Z, DVec3::Y);
    for (a, b) in [(0, 1), (2, 3), (4, 5)] {
        let diff = s[a].iter().zip(mirror(&s[b])).filter(|(x, y)| **x != *y).count();
        assert!(count(&s[a]) > 500);
        assert!(diff <= 2, "sil{a} / sil{b}: {diff} pixels differ");
    }
    // For a mesh without that symmetry the mirror does not hold under a
    // perspective camera (near and far parts swap: IoU about 0.7-0.8 for an
    // elongated bumpy ellipsoid seen at distance 3); only an orthographic
    // camera would make it exact for any mesh, so it is not asserted.
}

#[test]
fn rasterised_silhouette_equals_ray_cast_mask() {
    let mut m = icosphere(4);
    for (k, p) in m.positions.iter_mut().enumerate() {
        *p *= 1.0 + 0.2 * ((k as f64) * 0.7).sin(); // bumpy, with concavities
    }
    let bvh = MeshBvh::new(&m);
    let n = m.vertex_normals();
    for (k, dir) in [DVec3::Z, DVec3::new(1.0, -1.0, 0.3), DVec3::new(-0.2, 0.5, -1.0)].iter().enumerate() {
        let d = dir.normalize();
        let cam = camera(d * 3.0, d.any_orthonormal_vector());
        let scale = [0.8, 1.0, 1.2][k];
        let a = render_front(&bvh, &m, &n, &cam, scale, &DEPTH).mask;
        for culling in [Culling::None, Culling::BackFaces] {
            let b = silhouette(&m, &cam, scale, culling);
            let diff = a.iter().zip(&b).filter(|(x, y)| x != y).count();
            assert!(diff <= 2, "view {k} {culling:?}: {diff} pixels differ of {}", count(&a));
        }
    }
}
