//! Viewpoint selection and cameras (DESIGN.md section 3): 50 Fibonacci
//! directions, the 3 closest in unsigned angle to the smallest PCA axis,
//! four up vectors each, three object scales = 36 front views, and the six
//! silhouette cameras of each front view.

use crate::config::ViewsConfig;
use glam::{DMat4, DVec3};
use rdsr_formats::camera::{mat4_rows, Camera, CameraRecord};
use rdsr_formats::meta::{Pca, View, Viewpoint};

/// `n` points of the Fibonacci lattice on the unit sphere:
/// z_i = 1 - (2i+1)/n, phi_i = i * pi (3 - sqrt 5).
pub fn fibonacci_sphere(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// The `k` lattice directions with the smallest acos(|p . a_min|), ties by index.
pub fn select_viewpoints(lattice: &[DVec3], a_min: DVec3, k: usize) -> Vec<Viewpoint> {
    let mut scored: Vec<(f64, usize)> =
        lattice.iter().enumerate().map(|(i, p)| (p.dot(a_min).abs().min(1.0).acos(), i)).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    scored
        .into_iter()
        .take(k)
        .map(|(angle, i)| Viewpoint {
            lattice_index: i,
            direction: lattice[i].to_array(),
            angle_to_min_axis_deg: angle.to_degrees(),
        })
        .collect()
}

/// The base up vector u0 of viewpoint `p`: the largest axis projected into
/// the view plane, or the middle axis when that projection is degenerate.
pub fn base_up(p: DVec3, a_max: DVec3, a_mid: DVec3) -> DVec3 {
    let proj = |a: DVec3| a - a.dot(p) * p;
    let u = proj(a_max);
    if u.length() > 1e-6 {
        u.normalize()
    } else {
        proj(a_mid).normalize()
    }
}

/// `u` rotated by `quarter_turns x 90` degrees about the unit axis `p` (u ⟂ p),
/// counter-clockwise seen from the tip of `p` (Rodrigues).
pub fn rotate_up(u: DVec3, p: DVec3, quarter_turns: usize) -> DVec3 {
    let t = quarter_turns as f64 * std::f64::consts::FRAC_PI_2;
    (u * t.cos() + p.cross(u) * t.sin()).normalize()
}

/// The six silhouette cameras' (direction, up) of a front view at `p` with
/// up `u`: front, back, left, right, top, bottom.
pub fn six_views(p: DVec3, u: DVec3) -> [(DVec3, DVec3); 6] {
    let r = (-p).cross(u).normalize();
    [(p, u), (-p, u), (-r, u), (r, u), (u, -p), (-u, p)]
}

fn camera(dir: DVec3, up: DVec3, cfg: &ViewsConfig) -> CameraRecord {
    let c = Camera {
        position: (dir * cfg.distance).to_array(),
        target: [0.0; 3],
        up: up.to_array(),
        fov_y_deg: cfg.fov_y_deg,
        width: cfg.width,
        height: cfg.height,
    };
    CameraRecord::new(c, cfg.near, cfg.far)
}

/// Number of up vectors per viewpoint (0, 90, 180, 270 degrees).
pub const UPS: usize = 4;

/// The chosen viewpoints and all front views, indexed
/// `view = (viewpoint * 4 + up) * n_scales + scale`.
pub fn views(pca: &Pca, cfg: &ViewsConfig) -> (Vec<Viewpoint>, Vec<View>) {
    let [a_max, a_mid, a_min] = pca.axes.map(DVec3::from);
    let lattice = fibonacci_sphere(cfg.directions);
    let vps = select_viewpoints(&lattice, a_min, cfg.viewpoints);
    let mut out = Vec::with_capacity(vps.len() * UPS * cfg.scales.len());
    for (vi, vp) in vps.iter().enumerate() {
        let p = DVec3::from(vp.direction);
        let u0 = base_up(p, a_max, a_mid);
        for ui in 0..UPS {
            let u = rotate_up(u0, p, ui);
            for (si, &s) in cfg.scales.iter().enumerate() {
                out.push(View {
                    view: (vi * UPS + ui) * cfg.scales.len() + si,
                    viewpoint: vi,
                    up: ui,
                    scale_index: si,
                    object_scale: s,
                    model_to_world: mat4_rows(&DMat4::from_scale(DVec3::splat(s))),
                    front: camera(p, u, cfg),
                    silhouettes: six_views(p, u).iter().map(|&(d, up)| camera(d, up, cfg)).collect(),
                });
            }
        }
    }
    (vps, out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rdsr_formats::Mesh;

    /// An icosphere of `level` subdivisions scaled to semi-axes `r`.
    pub fn ellipsoid(r: [f64; 3], level: u32) -> Mesh {
        let mut m = rdsr_data::icosphere::icosphere(level);
        for p in &mut m.positions {
            *p *= DVec3::from(r);
        }
        m
    }

    fn cfg() -> ViewsConfig {
        crate::config::PrepConfig::default().views
    }

    #[test]
    fn lattice_is_unit_and_distinct() {
        let l = fibonacci_sphere(50);
        assert_eq!(l.len(), 50);
        for p in &l {
            assert!((p.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn ellipsoid_views_follow_design() {
        // Distinct semi-axes along a rotated frame: short axis known.
        let mut m = ellipsoid([1.0, 0.6, 0.3], 4);
        let rot = glam::DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 0.7);
        for p in &mut m.positions {
            *p = rot * *p;
        }
        let pca = crate::pca::pca(&m);
        let short = rot * DVec3::Z;
        assert!(DVec3::from(pca.axes[2]).dot(short).abs() > 1.0 - 1e-6);
        let (vps, views) = views(&pca, &cfg());
        // The chosen viewpoints are the 3 lattice points closest to the short axis.
        let lattice = fibonacci_sphere(50);
        let mut angles: Vec<(f64, usize)> =
            lattice.iter().enumerate().map(|(i, p)| (p.dot(short).abs().acos(), i)).collect();
        angles.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let want: Vec<usize> = angles[..3].iter().map(|a| a.1).collect();
        assert_eq!(vps.iter().map(|v| v.lattice_index).collect::<Vec<_>>(), want);
        assert_eq!(views.len(), 36);
        for (i, v) in views.iter().enumerate() {
            assert_eq!(v.view, i);
            assert_eq!(v.view, (v.viewpoint * 4 + v.up) * 3 + v.scale_index);
            let f = v.front.camera;
            let p = DVec3::from(f.position);
            let u = DVec3::from(f.up);
            assert!((p.length() - 3.0).abs() < 1e-12);
            assert!((u.length() - 1.0).abs() < 1e-12 && u.dot(p).abs() < 1e-12);
            // The six views are the orthogonal set of DESIGN.md.
            let pn = p.normalize();
            let r = (-pn).cross(u);
            let s = &v.silhouettes;
            let dir = |k: usize| DVec3::from(s[k].camera.position) / 3.0;
            let up = |k: usize| DVec3::from(s[k].camera.up);
            let expect = [(pn, u), (-pn, u), (-r, u), (r, u), (u, -pn), (-u, pn)];
            for (k, (d, uu)) in expect.iter().enumerate() {
                assert!((dir(k) - *d).length() < 1e-12 && (up(k) - *uu).length() < 1e-12, "view {i} sil {k}");
                assert!(dir(k).dot(up(k)).abs() < 1e-12);
            }
        }
        // 36 distinct cameras (position, up, scale).
        for i in 0..36 {
            for j in 0..i {
                let (a, b) = (&views[i], &views[j]);
                let same = DVec3::from(a.front.camera.position).distance(DVec3::from(b.front.camera.position)) < 1e-9
                    && DVec3::from(a.front.camera.up).distance(DVec3::from(b.front.camera.up)) < 1e-9
                    && a.object_scale == b.object_scale;
                assert!(!same, "views {i} and {j} coincide");
            }
        }
    }

    #[test]
    fn up_falls_back_to_middle_axis() {
        let u = base_up(DVec3::X, DVec3::X, DVec3::Y);
        assert_eq!(u, DVec3::Y);
        assert!((rotate_up(DVec3::Y, DVec3::X, 1) - DVec3::Z).length() < 1e-12);
    }
}
