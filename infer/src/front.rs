//! The front camera of a predicted mesh (DESIGN.md section 6, "Frame of a
//! predicted mesh"): x right, y up, z towards the viewer, the look-at point
//! at the origin, the eye at (0, 0, 3) looking down -z, 50 degree vertical
//! field of view, 128x128 pixels. It is camera 0 of
//! [`rdsr_formats::frame::six_cameras`], and its projection is that
//! camera's [`Pinhole`]: pixel (row i, column j) has its centre at
//! u = j, v = i, and a point (x, y, z) projects to
//! `u = cx + f x / (3 - z)`, `v = cy - f y / (3 - z)`.

use glam::{DVec2, DVec3};
use rdsr_formats::camera::Pinhole;
use rdsr_formats::frame::frame_cameras;
use rdsr_formats::Camera;

/// Image side in pixels.
pub const SIZE: usize = 128;
/// Distance from the eye to the look-at point, and the vertical (and
/// horizontal) field of view in degrees: the frame's, which
/// `rdsr_formats::frame` owns.
pub use rdsr_formats::frame::{CAMERA_DISTANCE as DISTANCE, FOV_Y_DEG};

/// The six fixed cameras of the frame (front, back, left, right, top,
/// bottom; the order of the shards' `sil0..sil5`).
pub fn cameras() -> [Camera; 6] {
    frame_cameras(SIZE as u32)
}

/// The front camera (camera 0 of [`cameras`]).
pub fn camera() -> Camera {
    cameras()[0]
}

fn pinhole() -> Pinhole {
    camera().pinhole()
}

/// Focal length in pixels, `64 / tan(25 deg)`.
pub fn focal() -> f64 {
    pinhole().fy()
}

/// Principal point (both coordinates), the centre of the image in pixel-centre units.
pub const CENTRE: f64 = (SIZE as f64 - 1.0) / 2.0;

/// The eye position.
pub const EYE: DVec3 = DVec3::new(0.0, 0.0, DISTANCE);

/// Normalised image coordinates `q = ((u - cx) / f, (cy - v) / f)` of pixel
/// position (u, v): the ray through it is `EYE + t (q.x, q.y, -1)`, and `t`
/// is the point's depth `3 - z` in front of the eye.
pub fn to_normalised(u: f64, v: f64) -> DVec2 {
    let k = pinhole();
    DVec2::new((u - k.cx()) / k.fx(), (k.cy() - v) / k.fy())
}

/// The point at depth `t` (`3 - z`) on the ray through normalised image point `q`.
pub fn on_ray(q: DVec2, t: f64) -> DVec3 {
    EYE + t * DVec3::new(q.x, q.y, -1.0)
}

/// Pixel position (u, v) of a point in front of the eye (`z < 3`): the
/// front camera's projection of its camera-space position `p - EYE`.
pub fn project(p: DVec3) -> DVec2 {
    pinhole().project(p - EYE)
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

    /// The same bits as the formulas this module had before it used the
    /// frame's camera (focal `64 / tan(25 deg)`, centre 63.5).
    #[test]
    fn same_as_the_written_out_formulas() {
        let f = (SIZE as f64 / 2.0) / (FOV_Y_DEG.to_radians() / 2.0).tan();
        assert_eq!(focal(), f);
        let k = pinhole();
        assert_eq!((k.fx(), k.cx(), k.cy()), (f, CENTRE, CENTRE));
        for p in [DVec3::new(0.3, -0.2, 0.5), DVec3::new(-0.9, 0.7, -1.1), DVec3::new(0.0, 0.0, 0.0)] {
            let t = DISTANCE - p.z;
            let old = DVec2::new(CENTRE + f * p.x / t, CENTRE - f * p.y / t);
            assert_eq!(project(p), old);
        }
        for (u, v) in [(0.0, 0.0), (17.25, 99.5), (127.0, 3.0)] {
            assert_eq!(to_normalised(u, v), DVec2::new((u - CENTRE) / f, (CENTRE - v) / f));
        }
    }

    /// The front camera is the frame's camera 0 at (0, 0, 3), up +y.
    #[test]
    fn is_the_frames_front_camera() {
        let c = camera();
        assert_eq!((c.position, c.target, c.up), ([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0]));
        assert_eq!((c.fov_y_deg, c.width, c.height), (FOV_Y_DEG, SIZE as u32, SIZE as u32));
        // Its world-to-camera transform is the shift by -EYE.
        let p = DVec3::new(0.25, -0.5, 0.75);
        assert!((c.world_to_camera().transform_point3(p) - (p - EYE)).length() < 1e-15);
    }
}
