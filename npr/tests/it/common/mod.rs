//! Analytic test shapes with known differential geometry, and camera helpers.
#![allow(dead_code)]

use glam::DVec3;
use rdsr_formats::{Camera, Mesh};
use std::f64::consts::TAU;

/// A grid of `nu x nv` quads over a parametric surface, two triangles each,
/// wrapping in u (and in v when `wrap_v`), oriented so that the normal is
/// `dp/du x dp/dv`.
pub fn param_grid(nu: usize, nv: usize, wrap_v: bool, f: impl Fn(f64, f64) -> DVec3) -> Mesh {
    let rows = if wrap_v { nv } else { nv + 1 };
    let mut pos = Vec::new();
    for j in 0..rows {
        for i in 0..nu {
            pos.push(f(i as f64 / nu as f64, j as f64 / nv as f64));
        }
    }
    let id = |i: usize, j: usize| ((j % rows) * nu + (i % nu)) as u32;
    let mut faces = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Alternate the diagonal so the mesh has no preferred direction.
            if (i + j) % 2 == 0 {
                faces.push([a, b, c]);
                faces.push([a, c, d]);
            } else {
                faces.push([a, b, d]);
                faces.push([b, c, d]);
            }
        }
    }
    Mesh::new(pos, faces)
}

/// Torus about z with tube centre radius `big` and tube radius `small`;
/// u around z, v around the tube (v = 0 outermost).
pub fn torus(big: f64, small: f64, nu: usize, nv: usize) -> Mesh {
    param_grid(nu, nv, true, |u, v| {
        let (u, v) = (u * TAU, v * TAU);
        DVec3::new((big + small * v.cos()) * u.cos(), (big + small * v.cos()) * u.sin(), small * v.sin())
    })
}

/// The torus's (k1, k2, dir1, dir2) at a point (convex positive): k1 = 1/small
/// along the tube's circle, k2 = cos v / (big + small cos v) along the parallel.
pub fn torus_truth(big: f64, small: f64, p: DVec3) -> (f64, f64, DVec3, DVec3) {
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let cosv = ((rho - big) / small).clamp(-1.0, 1.0);
    let sinv = p.z / small;
    let (cu, su) = (p.x / rho, p.y / rho);
    let dir_v = DVec3::new(-sinv * cu, -sinv * su, cosv).normalize();
    let dir_u = DVec3::new(-su, cu, 0.0);
    (1.0 / small, cosv / (big + small * cosv), dir_v, dir_u)
}

/// Open cylinder about z, radius r, height h (z in [-h/2, h/2]), normals outward.
pub fn cylinder(r: f64, h: f64, nu: usize, nv: usize) -> Mesh {
    param_grid(nu, nv, false, |u, v| {
        let a = u * TAU;
        DVec3::new(r * a.cos(), r * a.sin(), (v - 0.5) * h)
    })
}

/// An icosphere of `level` scaled to the ellipsoid with semi-axes `abc`.
pub fn ellipsoid(abc: DVec3, level: u32) -> Mesh {
    let mut m = rdsr_data::icosphere::icosphere(level);
    for p in &mut m.positions {
        *p *= abc;
    }
    m
}

/// Principal curvatures (k1 >= k2, convex positive) of the ellipsoid
/// x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 at the surface point p, from the
/// implicit-surface formulas for mean and Gaussian curvature.
pub fn ellipsoid_truth(abc: DVec3, p: DVec3) -> (f64, f64) {
    let h = DVec3::new(2.0 / (abc.x * abc.x), 2.0 / (abc.y * abc.y), 2.0 / (abc.z * abc.z));
    let g = p * h;
    let g2 = g.length_squared();
    let gl = g2.sqrt();
    let mean = (g2 * (h.x + h.y + h.z) - (g * g * h).element_sum()) / (2.0 * gl * gl * gl);
    let adj = DVec3::new(h.y * h.z, h.x * h.z, h.x * h.y);
    let gauss = (g * g * adj).element_sum() / (g2 * g2);
    let d = (mean * mean - gauss).max(0.0).sqrt();
    (mean + d, mean - d)
}

/// A sphere of `level` and radius `r`.
pub fn sphere(r: f64, level: u32) -> Mesh {
    let mut m = rdsr_data::icosphere::icosphere(level);
    for p in &mut m.positions {
        *p = p.normalize() * r;
    }
    m
}

/// The unit sphere with Gaussian dimples (valleys) of depth `depth` and
/// angular width `sigma` at the six axis points; convex everywhere else.
pub fn dimpled_sphere(level: u32, depth: f64, sigma: f64) -> Mesh {
    let mut m = rdsr_data::icosphere::icosphere(level);
    for p in &mut m.positions {
        let u = p.normalize();
        *p = u * (1.0 - depth * dimple_field(u, sigma));
    }
    m
}

/// The six dimple centres.
pub const DIMPLES: [DVec3; 6] = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];

/// Sum of the Gaussian dimple profiles at the unit direction u.
pub fn dimple_field(u: DVec3, sigma: f64) -> f64 {
    DIMPLES.iter().map(|c| (-(u.dot(*c).clamp(-1.0, 1.0).acos() / sigma).powi(2)).exp()).sum()
}

/// Concatenation of meshes into one.
pub fn union(parts: &[Mesh]) -> Mesh {
    let mut pos = Vec::new();
    let mut faces = Vec::new();
    for m in parts {
        let o = pos.len() as u32;
        pos.extend_from_slice(&m.positions);
        faces.extend(m.faces.iter().map(|f| [f[0] + o, f[1] + o, f[2] + o]));
    }
    Mesh::new(pos, faces)
}

/// A 128x128, 50 degree camera at `position` looking at `target`.
pub fn camera_at(position: DVec3, target: DVec3, up: DVec3) -> Camera {
    Camera {
        position: position.to_array(),
        target: target.to_array(),
        up: up.to_array(),
        fov_y_deg: 50.0,
        width: 128,
        height: 128,
    }
}
