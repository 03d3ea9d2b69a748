//! Shaded pictures of meshes for the previews and the evaluation's gallery
//! (on `rdsr_formats::picture`'s canvas): orbit cameras around the frame, Lambert
//! shading of the z-buffer ([`crate::views::fragments`]) and the colour map
//! of per-vertex errors.

use crate::views::fragments;
use glam::DVec3;
use image::RgbImage;
use rdsr_formats::picture::{picture, Draw};
use rdsr_formats::{Camera, Mesh};
use rdsr_npr::render::zbuffer::Fragments;

/// Background of the shaded pictures.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Colour of a mesh without per-vertex colours.
pub const CLAY: [f64; 3] = [0.78, 0.76, 0.72];

/// A camera at distance 3 from the frame's origin, looking at it from
/// azimuth `az` (degrees, from +z towards +x) and elevation `el` (degrees,
/// towards +y), up +y, 50 degrees, `size` pixels square.
pub fn orbit_camera(az: f64, el: f64, size: u32) -> Camera {
    let (a, e) = (az.to_radians(), el.to_radians());
    let p = DVec3::new(a.sin() * e.cos(), e.sin(), a.cos() * e.cos()) * crate::front::DISTANCE;
    Camera {
        position: p.to_array(),
        target: [0.0; 3],
        up: [0.0, 1.0, 0.0],
        fov_y_deg: crate::front::FOV_Y_DEG,
        width: size,
        height: size,
    }
}

/// Lambert shading of `mesh` seen by `cam`: the interpolated vertex normal
/// against a light from the viewer's upper left (two-sided, so an
/// inside-out face is lit as well), ambient 0.25; per-vertex `colours`
/// (linear 0..1) interpolated, or [`CLAY`]; background [`BACKGROUND`].
pub fn shade(mesh: &Mesh, cam: &Camera, colours: Option<&[[f64; 3]]>) -> RgbImage {
    let frags = fragments(mesh, cam);
    let normals = mesh.vertex_normals();
    let f = cam.frame();
    // Light in the world: from the eye, a little up and to the left.
    let light = (-f.forward + 0.5 * f.up - 0.4 * f.right).normalize();
    let mut img = picture(frags.width, frags.height, BACKGROUND);
    for pix in 0..frags.width * frags.height {
        let face = frags.face[pix];
        if face == Fragments::<f64>::NONE {
            continue;
        }
        let idx = mesh.faces[face as usize];
        let b = &frags.bary[pix * 3..pix * 3 + 3];
        let mut n = DVec3::ZERO;
        let mut col = [0.0; 3];
        for k in 0..3 {
            let v = idx[k] as usize;
            n += b[k] * normals[v];
            let c = colours.map(|c| c[v]).unwrap_or(CLAY);
            for d in 0..3 {
                col[d] += b[k] * c[d];
            }
        }
        let n = n.normalize_or_zero();
        let lit = 0.25 + 0.75 * n.dot(light).abs();
        let px = col.map(|c| (255.0 * (c * lit).clamp(0.0, 1.0)).round() as u8);
        img.set(pix % frags.width, pix / frags.width, px);
    }
    img
}

/// A perceptually ordered colour map (viridis-like, 5 stops) at `t` in [0, 1].
pub fn colour_map(t: f64) -> [f64; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [0.267, 0.005, 0.329],
        [0.230, 0.322, 0.546],
        [0.128, 0.567, 0.551],
        [0.369, 0.789, 0.383],
        [0.993, 0.906, 0.144],
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 1.0 };
    let s = t * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let w = s - i as f64;
    [0, 1, 2].map(|d| STOPS[i][d] * (1.0 - w) + STOPS[i + 1][d] * w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::views::tests::sphere;

    #[test]
    fn shading_and_colours() {
        let img = shade(&sphere(0.5), &orbit_camera(30.0, 20.0, 64), None);
        assert_eq!((img.width(), img.height(), img.as_raw().len()), (64, 64, 64 * 64 * 3));
        assert_eq!(img.get(0, 0), BACKGROUND);
        assert_ne!(img.get(32, 32), BACKGROUND);
        assert_eq!(colour_map(0.0), [0.267, 0.005, 0.329]);
        assert_eq!(colour_map(2.0), colour_map(1.0));
    }
}
