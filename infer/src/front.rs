//! The front camera of a predicted mesh (DESIGN.md section 6, "Frame of a
//! predicted mesh"): x right, y up, z towards the viewer, the look-at point
//! at the origin, the eye at (0, 0, 3) looking down -z, 50 degree vertical
//! field of view, 128x128 pixels. Pixel (row i, column j) has its centre at
//! u = j, v = i, and a point (x, y, z) projects to
//! `u = cx + f x / (3 - z)`, `v = cy - f y / (3 - z)`.

use glam::{DVec2, DVec3};

/// Image side in pixels.
pub const SIZE: usize = 128;
/// Distance from the eye to the look-at point.
pub const DISTANCE: f64 = 3.0;
/// Vertical (and horizontal) field of view in degrees.
pub const FOV_Y_DEG: f64 = 50.0;

/// Focal length in pixels, `64 / tan(25 deg)`.
pub fn focal() -> f64 {
    (SIZE as f64 / 2.0) / (FOV_Y_DEG.to_radians() / 2.0).tan()
}

/// Principal point (both coordinates), the centre of the image in pixel-centre units.
pub const CENTRE: f64 = (SIZE as f64 - 1.0) / 2.0;

/// The eye position.
pub const EYE: DVec3 = DVec3::new(0.0, 0.0, DISTANCE);

/// Normalised image coordinates `q = ((u - cx) / f, (cy - v) / f)` of pixel
/// position (u, v): the ray through it is `EYE + t (q.x, q.y, -1)`, and `t`
/// is the point's depth `3 - z` in front of the eye.
pub fn to_normalised(u: f64, v: f64) -> DVec2 {
    let f = focal();
    DVec2::new((u - CENTRE) / f, (CENTRE - v) / f)
}

/// The point at depth `t` (`3 - z`) on the ray through normalised image point `q`.
pub fn on_ray(q: DVec2, t: f64) -> DVec3 {
    EYE + t * DVec3::new(q.x, q.y, -1.0)
}

/// Pixel position (u, v) of a point in front of the eye (`z < 3`).
pub fn project(p: DVec3) -> DVec2 {
    let f = focal();
    let t = DISTANCE - p.z;
    DVec2::new(CENTRE + f * p.x / t, CENTRE - f * p.y / t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_and_projection_agree() {
        let q = to_normalised(10.0, 100.0);
        for t in [1.0, 3.0, 4.5] {
            let p = on_ray(q, t);
            let uv = project(p);
            assert!((uv - DVec2::new(10.0, 100.0)).length() < 1e-12);
            assert!((DISTANCE - p.z - t).abs() < 1e-12);
        }
        // The image edge is at tan(25 deg) of the field of view.
        let e = to_normalised(-0.5, CENTRE);
        assert!((e.x + (25f64).to_radians().tan()).abs() < 1e-12);
    }
}
