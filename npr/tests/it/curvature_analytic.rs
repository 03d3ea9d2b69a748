//! Curvature estimates (Rusinkiewicz 2004) against analytic ground truth:
//! sphere, cylinder, torus (values and directions) and ellipsoid, with
//! convergence under refinement, and the derivative tensor on a sphere
//! (zero) and on a torus (against the analytic derivative of k2).

use crate::common;

use common::*;
use glam::DVec3;
use rdsr_npr::lines::curvature::{max_weighted_normals, Curvature};

fn curv(m: &rdsr_formats::Mesh) -> Curvature {
    Curvature::compute(m, &max_weighted_normals(m))
}

/// Mean and max of |x| over the selected items.
fn stats(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut n, mut s, mut mx) = (0usize, 0.0, 0.0f64);
    for x in v {
        n += 1;
        s += x.abs();
        mx = mx.max(x.abs());
    }
    (s / n.max(1) as f64, mx)
}

/// Each error is at most the previous one (5% slack), or at rounding level.
fn converges(errors: &[f64]) -> bool {
    errors.windows(2).all(|w| w[1] <= w[0] * 1.05 || w[1] < 1e-9)
}

/// With Max's normals the fit is exact for any mesh inscribed in a sphere
/// (normal differences are then exactly edges / r); the angle-weighted
/// normals are shown for comparison.
#[test]
fn sphere_curvature_is_one_over_r() {
    let r = 2.0;
    for level in 2..=5 {
        let m = sphere(r, level);
        let c = curv(&m);
        let angle = Curvature::compute(&m, &m.vertex_normals());
        let (am, ax) = stats(angle.k1.iter().chain(&angle.k2).map(|k| k * r - 1.0));
        println!("  with angle-weighted normals instead: rel err mean {am:.2e} max {ax:.2e}");
        assert_eq!(c.report.bad_vertices, 0);
        let (mean1, max1) = stats(c.k1.iter().map(|k| k * r - 1.0));
        let (mean2, max2) = stats(c.k2.iter().map(|k| k * r - 1.0));
        let (dmean, _) = stats(c.dcurv.iter().flat_map(|d| d.iter().map(|x| x * r * r)));
        println!("sphere level {level}: k1 rel err mean {mean1:.2e} max {max1:.2e}, k2 mean {mean2:.2e} max {max2:.2e}, |C| r^2 mean {dmean:.2e}");
        assert!(max1 < 1e-9 && max2 < 1e-9, "level {level}: {max1} {max2}");
        assert!(dmean < 1e-9, "sphere derivative tensor should vanish: {dmean}");
        assert!(ax < 0.05, "angle-weighted normals: {ax}");
    }
}

#[test]
fn cylinder_curvatures_and_directions() {
    let r = 0.5;
    let mut errors = Vec::new();
    for &n in &[24usize, 48, 96] {
        let m = cylinder(r, 2.0, n, n / 2);
        let c = curv(&m);
        // Interior vertices only (two rows away from the open ends).
        let inner: Vec<usize> =
            (0..m.positions.len()).filter(|&v| m.positions[v].z.abs() < 1.0 - 2.0 * 2.0 / (n / 2) as f64).collect();
        let (e1, m1) = stats(inner.iter().map(|&v| c.k1[v] * r - 1.0));
        let (e2, m2) = stats(inner.iter().map(|&v| c.k2[v] * r));
        let (ed, md) = stats(inner.iter().map(|&v| c.pdir2[v].dot(DVec3::Z).abs().clamp(0.0, 1.0).acos().to_degrees()));
        println!("cylinder n={n}: k1 rel err mean {e1:.2e} max {m1:.2e}; k2 r mean {e2:.2e} max {m2:.2e}; axis direction error mean {ed:.2} max {md:.2} deg");
        errors.push(m1.max(m2));
        if n >= 48 {
            assert!(m1 < 0.03 && m2 < 0.03 && md < 1.0, "n={n}");
        }
    }
    assert!(converges(&errors), "no convergence: {errors:?}");
}

#[test]
fn torus_curvatures_directions_and_derivative() {
    let (big, small) = (1.0, 0.4);
    let mut errors = Vec::new();
    for &n in &[32usize, 64, 128] {
        let m = torus(big, small, 2 * n, n);
        let c = curv(&m);
        assert_eq!(c.report.bad_vertices, 0);
        let truth: Vec<_> = m.positions.iter().map(|&p| torus_truth(big, small, p)).collect();
        // Errors relative to 1 / small (the largest curvature) so that zeros of k2 do not blow up.
        let (e1, m1) = stats((0..m.positions.len()).map(|v| (c.k1[v] - truth[v].0) * small));
        let (e2, m2) = stats((0..m.positions.len()).map(|v| (c.k2[v] - truth[v].1) * small));
        let (ed, md) =
            stats((0..m.positions.len()).map(|v| c.pdir1[v].dot(truth[v].2).abs().clamp(0.0, 1.0).acos().to_degrees()));
        // D k2 along the parallel is 0 by symmetry; along the tube direction
        // d/ds [cos v / (R + r cos v)] = -R sin v / (r (R + r cos v)^2), which is
        // the tensor's C(e2, e2, e1) = c component in the (pdir1, pdir2) frame.
        let (ec, mc) = stats((0..m.positions.len()).map(|v| {
            let p = m.positions[v];
            let (cu, su) = {
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                ((rho - big) / small, p.z / small)
            };
            let want = -big * su / (small * (big + small * cu).powi(2));
            // The sign of pdir1 is arbitrary: C(e1, e2, e2) flips with it.
            let s = c.pdir1[v].dot(truth[v].2).signum();
            (c.dcurv[v][2] * s - want) * small * small
        }));
        println!("torus {}x{n}: k1 err mean {e1:.2e} max {m1:.2e}; k2 err mean {e2:.2e} max {m2:.2e} (x small); dir1 err mean {ed:.2} max {md:.2} deg; dk2/ds err mean {ec:.2e} max {mc:.2e} (x small^2)", 2 * n);
        errors.push((m1.max(m2), ec));
        if n >= 64 {
            assert!(m1 < 0.03 && m2 < 0.03, "n={n}: {m1} {m2}");
            assert!(md < 2.0, "n={n}: direction error {md}");
            assert!(ec < 0.05, "n={n}: derivative error {ec}");
        }
    }
    let (values, derivs): (Vec<f64>, Vec<f64>) = errors.iter().copied().unzip();
    assert!(converges(&values) && converges(&derivs), "no convergence: {errors:?}");
}

#[test]
fn ellipsoid_curvatures_converge() {
    let abc = DVec3::new(1.0, 0.7, 0.5);
    let mut errors = Vec::new();
    for level in 3..=5 {
        let m = ellipsoid(abc, level);
        let c = curv(&m);
        let truth: Vec<(f64, f64)> = m.positions.iter().map(|&p| ellipsoid_truth(abc, p)).collect();
        let (e1, m1) = stats((0..m.positions.len()).map(|v| c.k1[v] / truth[v].0 - 1.0));
        let (e2, m2) = stats((0..m.positions.len()).map(|v| c.k2[v] / truth[v].1 - 1.0));
        println!(
            "ellipsoid level {level}: k1 rel err mean {e1:.2e} max {m1:.2e}; k2 rel err mean {e2:.2e} max {m2:.2e}"
        );
        errors.push(e1.max(e2));
        // Mean errors converge; the maximum stays at a few percent at the
        // icosphere's irregular (valence-5) vertices.
        if level >= 4 {
            assert!(e1 < 0.01 && e2 < 0.01 && m1 < 0.08 && m2 < 0.08, "level {level}");
        }
        assert!(c.k2.iter().all(|&k| k > 0.0), "an ellipsoid is convex everywhere");
    }
    assert!(converges(&errors), "no convergence: {errors:?}");
}

#[test]
fn bad_geometry_gives_counts_not_nan() {
    // A sphere with a degenerate (zero-area) face, a duplicated vertex, an
    // isolated vertex, a NaN-free but zero normal, and an open boundary.
    let mut m = sphere(1.0, 2);
    let n = m.positions.len() as u32;
    m.positions.push(m.positions[0]);
    m.positions.push(DVec3::new(5.0, 5.0, 5.0));
    m.faces.push([0, n, 1]);
    m.faces.remove(3);
    let mut normals = m.vertex_normals();
    normals[5] = DVec3::ZERO;
    normals[6] = DVec3::splat(f64::NAN);
    let c = Curvature::compute(&m, &normals);
    assert!(c.k1.iter().chain(&c.k2).all(|k| k.is_finite()));
    assert!(c.dcurv.iter().flatten().all(|k| k.is_finite()));
    assert!(c.pdir1.iter().chain(&c.pdir2).all(|d| d.is_finite()));
    assert!(c.report.degenerate_faces >= 1, "{:?}", c.report);
    assert!(c.report.bad_vertices >= 3, "{:?}", c.report);
}
