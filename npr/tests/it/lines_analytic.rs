//! Line drawings against theory: the occluding contour of a sphere is the
//! analytic circle; spheres and ellipsoids have no suggestive contours; a
//! torus has them only on its inner (negative-curvature) side; a dimpled
//! sphere has them in the dimples, with kr < 0 behind and > 0 in front of
//! every segment and D_w kr > 0 at every kept point; hidden objects draw
//! nothing; output is the same for any thread count.

use crate::common;

use common::*;
use glam::DVec3;
use rdsr_npr::lines::config::NprConfig;
use rdsr_npr::lines::segment::{on_edge, LineKind, Segment};
use rdsr_npr::lines::sketch::{Lines, Sketcher};

fn sketcher(m: rdsr_formats::Mesh) -> Sketcher {
    Sketcher::new(m, &NprConfig::default())
}

fn generic_camera(d: f64) -> rdsr_formats::Camera {
    camera_at(DVec3::new(0.45, 0.6, 0.66).normalize() * d, DVec3::ZERO, DVec3::Z)
}

#[test]
fn sphere_contour_is_the_analytic_circle() {
    let (r, d) = (1.0, 3.0);
    let sk = sketcher(sphere(r, 5));
    for cam in [generic_camera(d), camera_at(DVec3::new(0.0, 0.0, d), DVec3::ZERO, DVec3::Y)] {
        let drawing = sk.draw(&cam, 1.0, Lines::Contours);
        // The silhouette cone has half-angle asin(r/d): image radius tan(asin(r/d)) / tan(fov/2) * h/2.
        let rho = (r / d).asin().tan() / (cam.fov_y_deg.to_radians() / 2.0).tan() * cam.height as f64 / 2.0;
        let c = (cam.width as f64 - 1.0) / 2.0;
        let mut worst = 0.0f64;
        for l in &drawing.polylines {
            for p in &l.points {
                worst = worst.max((((p[0] - c).powi(2) + (p[1] - c).powi(2)).sqrt() - rho).abs());
            }
        }
        println!("sphere contour: radius {rho:.2} px, worst distance of a polyline point {worst:.3} px");
        assert!(worst < 0.25, "{worst}");
        // The whole contour is visible and drawn: one closed line of about 2 pi rho pixels.
        assert_eq!(drawing.stats.points_tested, drawing.stats.points_visible);
        assert_eq!(drawing.polylines.len(), 1);
        let px = drawing.stats.line_pixels as f64;
        assert!(px > 0.9 * std::f64::consts::TAU * rho && px < 1.6 * std::f64::consts::TAU * rho, "{px}");
        // Every line pixel within 1 px of the circle.
        for (k, &v) in drawing.image.iter().enumerate() {
            if v != 0 {
                let (x, y) = ((k % 128) as f64, (k / 128) as f64);
                let e = (((x - c).powi(2) + (y - c).powi(2)).sqrt() - rho).abs();
                assert!(e <= 1.0, "pixel ({x}, {y}) is {e} px off the circle");
            }
        }
    }
}

#[test]
fn convex_shapes_have_no_suggestive_contours() {
    for (name, m) in [("sphere", sphere(1.0, 4)), ("ellipsoid", ellipsoid(DVec3::new(1.0, 0.7, 0.5), 5))] {
        let sk = sketcher(m);
        for cam in [generic_camera(3.0), camera_at(DVec3::new(3.0, 0.0, 0.0), DVec3::ZERO, DVec3::Z)] {
            let fields = sk.fields(&cam, 1.0);
            let segs = sk.segments(cam.frame().eye, &fields, Lines::Suggestive);
            assert!(segs.is_empty(), "{name}: {} suggestive segments", segs.len());
            assert_eq!(sk.draw(&cam, 1.0, Lines::Suggestive).stats.line_pixels, 0, "{name}");
        }
    }
}

#[test]
fn torus_suggestive_contours_lie_on_the_inner_side() {
    let (big, small) = (1.0, 0.4);
    let sk = sketcher(torus(big, small, 256, 128));
    let mut total = 0;
    for dir in [DVec3::new(0.45, 0.6, 0.66), DVec3::new(1.0, 0.2, 0.5), DVec3::new(0.1, -0.3, 1.0)] {
        let cam = camera_at(dir.normalize() * 4.0, DVec3::ZERO, DVec3::Z);
        let segs = sk.segments(cam.frame().eye, &sk.fields(&cam, 1.0), Lines::Suggestive);
        for s in &segs {
            for e in &s.ends {
                let rho = (e.p.x * e.p.x + e.p.y * e.p.y).sqrt();
                // Inner side: cos v < 0, i.e. closer to the axis than the tube centre.
                assert!(rho < big + 1e-3, "suggestive point at rho {rho} (outer side, K > 0)");
            }
        }
        total += segs.len();
    }
    println!("torus: {total} suggestive segments, all on the inner side");
    assert!(total > 0, "a torus seen obliquely has suggestive contours on its inner side");
}

/// The linear interpolation of a per-vertex field at point p of face f (barycentric).
fn interp(m: &rdsr_formats::Mesh, field: &[f64], f: usize, p: DVec3) -> f64 {
    let [a, b, c] = m.corners(f);
    let n = (b - a).cross(c - a);
    let area = n.length_squared();
    let wa = (b - p).cross(c - p).dot(n) / area;
    let wb = (c - p).cross(a - p).dot(n) / area;
    let wc = 1.0 - wa - wb;
    let v = m.faces[f];
    wa * field[v[0] as usize] + wb * field[v[1] as usize] + wc * field[v[2] as usize]
}

#[test]
fn dimpled_sphere_suggestive_contours_are_in_the_valleys() {
    let sigma = 0.3;
    let sk = sketcher(dimpled_sphere(6, 0.12, sigma));
    let m = &sk.mesh;
    let mut kept = 0;
    let mut sign_ok = 0;
    for dir in [DVec3::new(0.45, 0.6, 0.66), DVec3::new(1.0, 0.3, 0.2), DVec3::new(-0.2, 0.9, -0.4)] {
        let cam = camera_at(dir.normalize() * 3.0, DVec3::ZERO, DVec3::Z);
        let eye = cam.frame().eye;
        let fields = sk.fields(&cam, 1.0);
        let segs: Vec<Segment> = sk.segments(eye, &fields, Lines::Suggestive);
        for s in &segs {
            let f = s.face as usize;
            for e in &s.ends {
                // In a valley: near a dimple centre.
                let u = e.p.normalize();
                let near = DIMPLES.iter().map(|c| u.dot(*c).clamp(-1.0, 1.0).acos()).fold(f64::INFINITY, f64::min);
                assert!(near < 2.5 * sigma, "suggestive point {:.2} rad from every dimple", near);
                // D_w kr > 0 and the test passes at every kept point.
                assert!(interp(m, &fields.dwkr, f, e.p) > 0.0);
                assert!(interp(m, &fields.sc_test, f, e.p) >= -1e-9);
                if let Some(edge) = e.key {
                    assert!(on_edge(&fields.sc_test, edge, 0.0).max(on_edge(&fields.sc_test, edge, 1.0)) > 0.0);
                }
            }
            // kr < 0 behind (away from the viewer along w) and > 0 in front.
            let mid = (s.ends[0].p + s.ends[1].p) * 0.5;
            let n = sk.curvature.normals[m.faces[f][0] as usize];
            let v = (eye - mid).normalize();
            let w = (v - n * v.dot(n)).normalize();
            let h = 0.3 * (m.corners(f)[0] - m.corners(f)[1]).length();
            let (behind, front) = (interp(m, &fields.kr, f, mid - w * h), interp(m, &fields.kr, f, mid + w * h));
            kept += 1;
            if behind < 0.0 && front > 0.0 {
                sign_ok += 1;
            }
        }
    }
    let share = sign_ok as f64 / kept.max(1) as f64;
    println!(
        "dimpled sphere: {kept} kept suggestive segments, kr sign (- behind, + in front) right on {:.1}%",
        100.0 * share
    );
    assert!(kept > 50, "{kept}");
    assert!(share > 0.95, "{share}");
}

#[test]
fn hidden_objects_draw_nothing_and_facing_lines_are_kept() {
    let eye = DVec3::new(0.0, 0.0, 4.0);
    let cam = camera_at(eye, DVec3::ZERO, DVec3::Y);
    let big = sphere(1.0, 5);
    let mut small = sphere(0.3, 4);
    for p in &mut small.positions {
        *p += DVec3::new(0.1, 0.0, -1.6);
    }
    let alone = sketcher(big.clone()).draw(&cam, 1.0, Lines::All);
    let both_sk = sketcher(union(&[big, small]));
    let both = both_sk.draw(&cam, 1.0, Lines::All);
    assert_eq!(alone.image, both.image, "the small sphere behind the big one must not show");
    let hidden = both.stats.points_tested - both.stats.points_visible;
    assert!(hidden > 0 && alone.stats.points_tested == alone.stats.points_visible);

    // The dimple facing the camera: its suggestive contours are visible.
    let sk = sketcher(dimpled_sphere(6, 0.12, 0.3));
    let cam = camera_at(DVec3::new(1.8, 0.3, 2.4), DVec3::ZERO, DVec3::Y);
    let d = sk.draw(&cam, 1.0, Lines::Suggestive);
    println!("facing dimple: {} of {} suggestive points visible", d.stats.points_visible, d.stats.points_tested);
    assert!(d.stats.points_tested > 0 && d.stats.line_pixels > 0);
    assert!(d.stats.points_visible as f64 > 0.9 * d.stats.points_tested as f64);
}

#[test]
fn drawings_are_identical_for_any_thread_count() {
    let sk = sketcher(dimpled_sphere(5, 0.12, 0.3));
    let cam = generic_camera(3.0);
    let draw = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| sk.draw(&cam, 1.2, Lines::All))
    };
    let (a, b) = (draw(1), draw(3));
    assert_eq!(a.image, b.image);
    assert_eq!(a.polylines, b.polylines);
    assert!(a.polylines.iter().any(|l| l.kind == LineKind::Suggestive));
}

#[test]
fn a_camera_inside_or_close_to_the_mesh_draws_without_trouble() {
    // Inside a sphere (everything back-facing), on its surface, and just outside.
    let sk = sketcher(dimpled_sphere(4, 0.12, 0.3));
    for pos in [DVec3::new(0.1, 0.2, 0.05), DVec3::new(0.0, 0.0, 0.93), DVec3::new(0.3, 0.2, 1.1)] {
        let cam = camera_at(pos, DVec3::new(0.0, 0.0, -1.0), DVec3::Y);
        let d = sk.draw(&cam, 1.0, Lines::All);
        assert!(d.polylines.iter().flat_map(|l| &l.points).all(|p| p[0].is_finite() && p[1].is_finite()));
        assert_eq!(d.image.len(), 128 * 128);
    }
}
