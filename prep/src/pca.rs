//! Principal axes of a surface (DESIGN.md section 3): the eigenvectors of
//! the area-weighted covariance of the surface about the origin,
//!   C = (1/A) sum_f integral_f x x^T dA,
//!   integral_f x x^T dA = A_f/12 (sum_k v_k v_k^T + s s^T), s = v_0 + v_1 + v_2,
//! the exact second moment of a uniform density on each triangle.

use glam::{DMat3, DVec3};
use rdsr_formats::meta::Pca;
use rdsr_formats::Mesh;

/// The area-normalised second-moment matrix about the origin.
pub fn surface_covariance(mesh: &Mesh) -> DMat3 {
    let mut c = DMat3::ZERO;
    let mut area = 0.0;
    let outer = |a: DVec3, b: DVec3| DMat3::from_cols(a * b.x, a * b.y, a * b.z);
    for f in 0..mesh.faces.len() {
        let [a, b, d] = mesh.corners(f);
        let w = 0.5 * (b - a).cross(d - a).length();
        let s = a + b + d;
        c += (outer(a, a) + outer(b, b) + outer(d, d) + outer(s, s)) * (w / 12.0);
        area += w;
    }
    if area > 0.0 {
        c * (1.0 / area)
    } else {
        c
    }
}

/// Eigen-decomposition of the covariance, largest eigenvalue first, each
/// axis signed so its largest-magnitude component is positive (first such
/// component on ties), for a deterministic frame.
pub fn pca(mesh: &Mesh) -> Pca {
    let c = surface_covariance(mesh);
    let m = nalgebra::Matrix3::from_fn(|i, j| c.col(j)[i]);
    let eig = nalgebra::SymmetricEigen::new(m);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let mut eigenvalues = [0.0; 3];
    let mut axes = [[0.0; 3]; 3];
    for (k, &i) in order.iter().enumerate() {
        eigenvalues[k] = eig.eigenvalues[i];
        let v = eig.eigenvectors.column(i);
        let mut a = DVec3::new(v[0], v[1], v[2]).normalize();
        let big = (0..3).fold(0, |best, j| if a[j].abs() > a[best].abs() + 1e-12 { j } else { best });
        if a[big] < 0.0 {
            a = -a;
        }
        axes[k] = a.to_array();
    }
    Pca { eigenvalues, axes }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_axes() {
        // An axis-aligned box 4 x 2 x 1 rotated about z by 30 degrees.
        let mut m = crate::views::tests::ellipsoid([2.0, 1.0, 0.5], 3);
        let r = glam::DMat3::from_rotation_z(30f64.to_radians());
        for p in &mut m.positions {
            *p = r * *p;
        }
        let p = pca(&m);
        let a0 = DVec3::from(p.axes[0]);
        let expect = r * DVec3::X;
        assert!(a0.dot(expect).abs() > 1.0 - 1e-9, "{a0:?}");
        assert!(DVec3::from(p.axes[2]).dot(DVec3::Z).abs() > 1.0 - 1e-9);
        assert!(p.eigenvalues[0] > p.eigenvalues[1] && p.eigenvalues[1] > p.eigenvalues[2]);
    }

    #[test]
    fn covariance_of_a_single_triangle_matches_sampling() {
        let m = Mesh::new(
            vec![DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 2.0, 0.0), DVec3::new(0.0, 0.0, 3.0)],
            vec![[0, 1, 2]],
        );
        let c = surface_covariance(&m);
        // Midpoint-rule sampling on a fine barycentric grid.
        let n = 400;
        let [a, b, d] = m.corners(0);
        let mut s = DMat3::ZERO;
        let mut cnt = 0.0;
        for i in 0..n {
            for j in 0..n - i {
                let (u, v) = ((i as f64 + 1.0 / 3.0) / n as f64, (j as f64 + 1.0 / 3.0) / n as f64);
                let x = a + (b - a) * u + (d - a) * v;
                s += DMat3::from_cols(x * x.x, x * x.y, x * x.z);
                cnt += 1.0;
            }
        }
        let s = s * (1.0 / cnt);
        for k in 0..3 {
            assert!((c.col(k) - s.col(k)).length() < 1e-2, "{c:?} vs {s:?}");
        }
    }
}
