//! The pinhole camera of DESIGN.md section 3, shared by the views stage,
//! the renderers and the trainer: OpenGL camera space (x right, y up,
//! looking down -z), square pixels, pixel (0,0) at the top-left, one ray
//! through each pixel centre.
//!
//! [`Pinhole`] is the one projection between camera space and pixel
//! coordinates; [`PixelGrid`] names the two ways of numbering pixel
//! positions that its users write their formulas in.

use glam::{DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// A camera as users write it in JSON:
/// `{"position":[x,y,z],"target":[x,y,z],"up":[x,y,z],"fov_y_deg":f,"width":w,"height":h}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub position: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
    pub fov_y_deg: f64,
    pub width: u32,
    pub height: u32,
}

/// Why a camera cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("camera position equals its target")]
    PositionIsTarget,
    #[error("camera up vector is zero or parallel to the viewing direction")]
    BadUp,
    #[error("fov_y_deg {0} is not in (0, 180)")]
    BadFov(f64),
    #[error("image size {0}x{1} must be at least 1x1")]
    BadSize(u32, u32),
    #[error("non-finite camera value")]
    NonFinite,
}

/// Where pixel coordinates `(u, v)` (u to the right, v down, row 0 at the
/// top) put the pixels of an image `w` wide and `h` high.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelGrid {
    /// Integers are pixel centres: pixel (row `i`, column `j`) is centred
    /// at `(j, i)` and covers `[j - 0.5, j + 0.5] x [i - 0.5, i + 0.5]`; the
    /// image spans `[-0.5, w - 0.5] x [-0.5, h - 0.5]`. The rasterisers and
    /// the line drawings work in it ([`Pinhole::project`]).
    Centres,
    /// Integers are pixel corners: pixel (`i`, `j`) spans `[j, j + 1) x
    /// [i, i + 1)`, its centre at `(j + 0.5, i + 0.5)`; the image spans
    /// `[0, w] x [0, h]`. DESIGN.md's ray formula is written in it.
    Corners,
}

/// The pinhole projection of a [`Camera`] between camera space and pixel
/// coordinates, with its intrinsics in the pixel-centre convention
/// ([`PixelGrid::Centres`]): with `t = tan(fov_y / 2)` and `a = w / h`,
/// `fx = (w/2) / (t a)`, `fy = (h/2) / t`, `cx = w/2 - 0.5`, `cy = h/2 - 0.5`,
/// and a camera-space point `(x, y, z)` in front of the camera (`z < 0`) is at
/// `u = cx + fx x / (-z)`, `v = cy - fy y / (-z)`.
///
/// The ray through a pixel position ([`Pinhole::ray`]) is its inverse,
/// written as DESIGN.md writes it: `((2 u'/w - 1) t a, (1 - 2 v'/h) t, -1)`
/// with `(u', v')` the position in the pixel-corner convention. The ray
/// casting of the render stage, the rasterised silhouettes and the line
/// drawings all go through this type, so they share one projection (and
/// their floating-point operations, so the shard bytes do not depend on
/// which of them a value came from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    width: f64,
    height: f64,
    tan_x: f64,
    tan_y: f64,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

impl Pinhole {
    pub fn new(cam: &Camera) -> Self {
        let t = (cam.fov_y_deg.to_radians() * 0.5).tan();
        let a = cam.width as f64 / cam.height as f64;
        let (w, h) = (cam.width as f64, cam.height as f64);
        let (tan_x, tan_y) = (t * a, t);
        Self {
            width: w,
            height: h,
            tan_x,
            tan_y,
            fx: w * 0.5 / tan_x,
            fy: h * 0.5 / tan_y,
            cx: w * 0.5 - 0.5,
            cy: h * 0.5 - 0.5,
        }
    }

    /// Pixels per unit of `x / (-z)`: `(w/2) / (tan(fov_y/2) w/h)`.
    #[inline]
    pub fn fx(&self) -> f64 {
        self.fx
    }

    /// Pixels per unit of `y / (-z)`: `(h/2) / tan(fov_y/2)`.
    #[inline]
    pub fn fy(&self) -> f64 {
        self.fy
    }

    /// Column of the principal point (the image centre) with pixel centres at integers: `w/2 - 0.5`.
    #[inline]
    pub fn cx(&self) -> f64 {
        self.cx
    }

    /// Row of the principal point with pixel centres at integers: `h/2 - 0.5`.
    #[inline]
    pub fn cy(&self) -> f64 {
        self.cy
    }

    /// `x / (-z)` at the image's right edge: `tan(fov_y/2) w/h`.
    #[inline]
    pub fn tan_x(&self) -> f64 {
        self.tan_x
    }

    /// `y / (-z)` at the image's top edge: `tan(fov_y/2)`.
    #[inline]
    pub fn tan_y(&self) -> f64 {
        self.tan_y
    }

    /// Pixel position `(u, v)` ([`PixelGrid::Centres`]: pixel (row `i`,
    /// column `j`) is centred at `(j, i)`) of the camera-space point `p`:
    /// `u = cx + fx x / (-z)`, `v = cy - fy y / (-z)`. Meaningful for points
    /// in front of the camera (`z < 0`).
    #[inline]
    pub fn project(&self, p: DVec3) -> DVec2 {
        let d = -p.z;
        DVec2::new(self.cx + self.fx * p.x / d, self.cy - self.fy * p.y / d)
    }

    /// Camera-space direction `(x, y, -1)` (not normalised) of the ray
    /// through pixel position `(u, v)` in the convention `grid`; the
    /// inverse of [`Pinhole::project`]. With `(u', v')` the position in the
    /// corner convention (`(u + 0.5, v + 0.5)` for [`PixelGrid::Centres`]):
    /// `x = (2 u'/w - 1) tan_x`, `y = (1 - 2 v'/h) tan_y`, DESIGN.md's
    /// formula. The ray through the centre of pixel (`i`, `j`) is
    /// `ray(j, i, Centres)`, bit for bit `ray(j + 0.5, i + 0.5, Corners)`.
    #[inline]
    pub fn ray(&self, u: f64, v: f64, grid: PixelGrid) -> DVec3 {
        let (u, v) = match grid {
            PixelGrid::Centres => (u + 0.5, v + 0.5),
            PixelGrid::Corners => (u, v),
        };
        let x = (2.0 * u / self.width - 1.0) * self.tan_x;
        let y = (1.0 - 2.0 * v / self.height) * self.tan_y;
        DVec3::new(x, y, -1.0)
    }
}

/// Orthonormal camera frame in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub eye: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    /// Viewing direction (camera -z).
    pub forward: DVec3,
}

impl Camera {
    /// Checks that the camera defines a valid frame and image.
    pub fn validate(&self) -> Result<(), CameraError> {
        let all = self.position.iter().chain(&self.target).chain(&self.up).chain([&self.fov_y_deg]);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(CameraError::NonFinite);
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return Err(CameraError::BadFov(self.fov_y_deg));
        }
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::BadSize(self.width, self.height));
        }
        let f = DVec3::from(self.target) - DVec3::from(self.position);
        if f.length() < 1e-12 {
            return Err(CameraError::PositionIsTarget);
        }
        let u = DVec3::from(self.up);
        if u.length() < 1e-12 || f.normalize().cross(u.normalize()).length() < 1e-9 {
            return Err(CameraError::BadUp);
        }
        Ok(())
    }

    /// The orthonormal frame (up re-orthogonalised against the view direction).
    pub fn frame(&self) -> Frame {
        let eye = DVec3::from(self.position);
        let forward = (DVec3::from(self.target) - eye).normalize();
        let right = forward.cross(DVec3::from(self.up)).normalize();
        let up = right.cross(forward);
        Frame { eye, right, up, forward }
    }

    /// World-to-camera (view) matrix, right-handed, camera looks down -z.
    pub fn world_to_camera(&self) -> DMat4 {
        let f = self.frame();
        glam::dcamera::rh::view::look_to_mat4(f.eye, f.forward, f.up)
    }

    /// OpenGL perspective projection (NDC z in [-1, 1]) for the given clip planes.
    pub fn projection(&self, near: f64, far: f64) -> DMat4 {
        glam::dcamera::rh::proj::opengl::perspective(
            self.fov_y_deg.to_radians(),
            self.width as f64 / self.height as f64,
            near,
            far,
        )
    }

    /// The camera's projection between camera space and pixels.
    pub fn pinhole(&self) -> Pinhole {
        Pinhole::new(self)
    }

    /// Camera-space direction (not normalised) of the ray through the centre
    /// of pixel (row `i`, column `j`): `(x (t a), y t, -1)` with
    /// `x = 2(j+0.5)/w - 1`, `y = 1 - 2(i+0.5)/h`, `t = tan(fov_y/2)`, `a = w/h`
    /// ([`Pinhole::ray`] at `(j, i)`, [`PixelGrid::Centres`]; fractional
    /// `i`, `j` are positions between centres).
    pub fn ray_camera(&self, i: f64, j: f64) -> DVec3 {
        self.pinhole().ray(j, i, PixelGrid::Centres)
    }

    /// World-space unit direction of the ray through pixel (row `i`, column `j`).
    pub fn ray_world(&self, i: f64, j: f64) -> DVec3 {
        let f = self.frame();
        let d = self.ray_camera(i, j);
        (f.right * d.x + f.up * d.y - f.forward * d.z).normalize()
    }
}

/// The world-space rays of a camera's pixels with the frame and the field
/// of view worked out once (what [`Camera::ray_world`] does per call).
pub struct PixelRays {
    frame: Frame,
    pinhole: Pinhole,
}

impl PixelRays {
    pub fn new(cam: &Camera) -> Self {
        Self { frame: cam.frame(), pinhole: Pinhole::new(cam) }
    }

    /// Unit world direction through the centre of pixel (row `i`, column `j`).
    #[inline]
    pub fn world(&self, i: usize, j: usize) -> DVec3 {
        let d = self.pinhole.ray(j as f64, i as f64, PixelGrid::Centres);
        (self.frame.right * d.x + self.frame.up * d.y + self.frame.forward).normalize()
    }
}

/// Row-major rows of a matrix (for JSON: `m[row][col]`, column vectors).
pub fn mat4_rows(m: &DMat4) -> [[f64; 4]; 4] {
    let t = m.transpose();
    [t.x_axis.to_array(), t.y_axis.to_array(), t.z_axis.to_array(), t.w_axis.to_array()]
}

/// A camera with its derived matrices, as recorded in views and sample metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraRecord {
    #[serde(flatten)]
    pub camera: Camera,
    pub near: f64,
    pub far: f64,
    /// Row-major 4x4, `p_camera = M p_world` (column vectors).
    pub world_to_camera: [[f64; 4]; 4],
    /// Row-major 4x4 OpenGL projection (NDC z in [-1, 1]).
    pub projection: [[f64; 4]; 4],
}

impl CameraRecord {
    pub fn new(camera: Camera, near: f64, far: f64) -> Self {
        Self {
            world_to_camera: mat4_rows(&camera.world_to_camera()),
            projection: mat4_rows(&camera.projection(near, far)),
            camera,
            near,
            far,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            position: [0.0, 0.0, 3.0],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.0],
            fov_y_deg: 50.0,
            width: 128,
            height: 128,
        }
    }

    #[test]
    fn view_matrix_maps_eye_to_origin_and_target_to_minus_z() {
        let c = cam();
        let m = c.world_to_camera();
        assert!(m.transform_point3(DVec3::new(0.0, 0.0, 3.0)).length() < 1e-12);
        assert!((m.transform_point3(DVec3::ZERO) - DVec3::new(0.0, 0.0, -3.0)).length() < 1e-12);
        assert!((m.transform_point3(DVec3::X) - DVec3::new(1.0, 0.0, -3.0)).length() < 1e-12);
    }

    #[test]
    fn centre_ray_hits_target_and_corner_ray_matches_projection() {
        let c = cam();
        // Pixel centre (63.5, 63.5) in continuous coordinates is the image centre.
        let d = c.ray_world(63.5, 63.5);
        assert!((d - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12);
        // A point along pixel (0,0)'s ray projects to NDC (-1+1/128, 1-1/128).
        let p = c.frame().eye + 2.0 * c.ray_world(0.0, 0.0);
        let clip = c.projection(0.1, 10.0) * c.world_to_camera() * p.extend(1.0);
        let ndc = clip.truncate() / clip.w;
        assert!((ndc.x - (-1.0 + 1.0 / 128.0)).abs() < 1e-12);
        assert!((ndc.y - (1.0 - 1.0 / 128.0)).abs() < 1e-12);
    }

    #[test]
    fn pixel_rays_match_ray_world() {
        let c = Camera {
            position: [1.0, 2.0, 2.0],
            target: [0.1, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: 40.0,
            width: 64,
            height: 32,
        };
        let r = PixelRays::new(&c);
        for (i, j) in [(0, 0), (31, 63), (10, 20)] {
            assert!((r.world(i, j) - c.ray_world(i as f64, j as f64)).length() < 1e-14);
        }
    }

    fn cameras() -> Vec<Camera> {
        let odd = |fov_y_deg, width, height| Camera {
            position: [1.0, 2.0, 2.0],
            target: [0.1, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_y_deg,
            width,
            height,
        };
        vec![cam(), odd(40.0, 64, 32), odd(75.0, 7, 5), odd(20.0, 3, 11)]
    }

    /// Pixel positions of every sort: centres, corners, the image edges, in between.
    fn positions(c: &Camera) -> Vec<(f64, f64)> {
        let (w, h) = (c.width as f64, c.height as f64);
        let mut out = vec![(0.0, 0.0), (w - 1.0, h - 1.0), (w, h), (-0.5, -0.5), (0.25, h * 0.5), (w * 0.3, 0.7)];
        for k in 0..7 {
            out.push((((k * 37) % c.width as usize) as f64, ((k * 11) % c.height as usize) as f64));
        }
        out
    }

    #[test]
    fn pinhole_intrinsics_are_the_documented_ones() {
        for c in cameras() {
            let p = c.pinhole();
            let t = (c.fov_y_deg.to_radians() / 2.0).tan();
            let (w, h) = (c.width as f64, c.height as f64);
            let a = w / h;
            assert!((p.fx() - (w / 2.0) / (t * a)).abs() < 1e-12 * p.fx());
            assert!((p.fy() - (h / 2.0) / t).abs() < 1e-12 * p.fy());
            assert_eq!((p.cx(), p.cy()), (w / 2.0 - 0.5, h / 2.0 - 0.5));
            assert!((p.tan_x() - t * a).abs() < 1e-15 && (p.tan_y() - t).abs() < 1e-15);
            // Square pixels: fx == fy up to rounding.
            assert!((p.fx() - p.fy()).abs() < 1e-12 * p.fy());
        }
    }

    #[test]
    fn project_inverts_ray_in_both_conventions() {
        for c in cameras() {
            let p = c.pinhole();
            for (u, v) in positions(&c) {
                let centres = p.ray(u, v, PixelGrid::Centres);
                // The same pixel position named in the corner convention.
                assert_eq!(centres, p.ray(u + 0.5, v + 0.5, PixelGrid::Corners));
                assert_eq!(centres.z, -1.0);
                for depth in [0.1, 1.0, 3.0, 10.0] {
                    let q = p.project(centres * depth);
                    assert!((q.x - u).abs() < 1e-9 && (q.y - v).abs() < 1e-9, "{c:?} ({u}, {v}) -> {q}");
                    // The pixel-centre intrinsics' own inverse, (u - cx) / fx.
                    let x = (u - p.cx()) / p.fx();
                    let y = -(v - p.cy()) / p.fy();
                    assert!((centres.x - x).abs() < 1e-12 && (centres.y - y).abs() < 1e-12);
                }
            }
            // The corner convention's image corners are the field of view's.
            let d = p.ray(0.0, 0.0, PixelGrid::Corners);
            assert!((d.x + p.tan_x()).abs() < 1e-15 && (d.y - p.tan_y()).abs() < 1e-15);
            let d = p.ray(c.width as f64, c.height as f64, PixelGrid::Corners);
            assert!((d.x - p.tan_x()).abs() < 1e-15 && (d.y + p.tan_y()).abs() < 1e-15);
        }
    }

    /// The formulas as they were written before [`Pinhole`] (ray casting,
    /// rasteriser projection, `ray_camera`): the same bits, so the shards
    /// do not change.
    #[test]
    fn pinhole_keeps_the_bits_of_the_former_formulas() {
        for c in cameras() {
            let (w, h) = (c.width as f64, c.height as f64);
            let t = (c.fov_y_deg.to_radians() * 0.5).tan();
            let a = w / h;
            let p = c.pinhole();
            let rays = PixelRays::new(&c);
            let f = c.frame();
            for i in 0..c.height as usize {
                for j in 0..c.width as usize {
                    // PixelRays::world (the render stage's rays).
                    let x = (2.0 * (j as f64 + 0.5) / w - 1.0) * (t * a);
                    let y = (1.0 - 2.0 * (i as f64 + 0.5) / h) * t;
                    let old = (f.right * x + f.up * y + f.forward).normalize();
                    assert_eq!(rays.world(i, j).to_array().map(f64::to_bits), old.to_array().map(f64::to_bits));
                    // Camera::ray_camera: `x * t * a` then, the same bits when w == h.
                    let x = 2.0 * (j as f64 + 0.5) / w - 1.0;
                    let old = DVec3::new(x * t * a, y, -1.0);
                    let new = c.ray_camera(i as f64, j as f64);
                    if c.width == c.height {
                        assert_eq!(new.to_array().map(f64::to_bits), old.to_array().map(f64::to_bits));
                    } else {
                        assert!((new - old).length() <= 2.0 * f64::EPSILON * old.length());
                    }
                }
            }
            // The rasteriser's projector.
            let (fx, fy, cx, cy) = (w * 0.5 / (t * a), h * 0.5 / t, w * 0.5 - 0.5, h * 0.5 - 0.5);
            for k in 0..200 {
                let s = k as f64;
                let rel = DVec3::new((s * 0.37).sin(), (s * 0.73).cos(), 0.5 + (s * 0.11).sin() * 0.4) - f.eye;
                let zf = rel.dot(f.forward);
                let old = (cx + fx * rel.dot(f.right) / zf, cy - fy * rel.dot(f.up) / zf);
                let q = p.project(DVec3::new(rel.dot(f.right), rel.dot(f.up), -zf));
                assert_eq!((q.x.to_bits(), q.y.to_bits()), (old.0.to_bits(), old.1.to_bits()));
            }
        }
    }

    #[test]
    fn invalid_cameras() {
        let mut c = cam();
        c.up = [0.0, 0.0, 1.0];
        assert_eq!(c.validate(), Err(CameraError::BadUp));
        let mut c = cam();
        c.fov_y_deg = 0.0;
        assert!(matches!(c.validate(), Err(CameraError::BadFov(_))));
        let mut c = cam();
        c.target = c.position;
        assert_eq!(c.validate(), Err(CameraError::PositionIsTarget));
        assert!(cam().validate().is_ok());
    }

    #[test]
    fn json_round_trip() {
        let r = CameraRecord::new(cam(), 0.1, 10.0);
        let s = serde_json::to_string(&r).unwrap();
        let back: CameraRecord = serde_json::from_str(&s).unwrap();
        assert_eq!(back, r);
        let c: Camera = serde_json::from_str(&s).unwrap();
        assert_eq!(c, cam());
    }
}
