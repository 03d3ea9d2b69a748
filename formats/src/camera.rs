//! The pinhole camera of DESIGN.md section 3, shared by the views stage,
//! the renderers and the trainer: OpenGL camera space (x right, y up,
//! looking down -z), square pixels, pixel (0,0) at the top-left, one ray
//! through each pixel centre.

use glam::{DMat4, DVec3};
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

    /// Camera-space direction (not normalised) of the ray through the centre
    /// of pixel (row `i`, column `j`): `(x t a, y t, -1)` with
    /// `x = 2(j+0.5)/w - 1`, `y = 1 - 2(i+0.5)/h`, `t = tan(fov_y/2)`, `a = w/h`.
    pub fn ray_camera(&self, i: f64, j: f64) -> DVec3 {
        let t = (self.fov_y_deg.to_radians() * 0.5).tan();
        let a = self.width as f64 / self.height as f64;
        let x = 2.0 * (j + 0.5) / self.width as f64 - 1.0;
        let y = 1.0 - 2.0 * (i + 0.5) / self.height as f64;
        DVec3::new(x * t * a, y * t, -1.0)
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
    tx: f64,
    ty: f64,
    width: f64,
    height: f64,
}

impl PixelRays {
    pub fn new(cam: &Camera) -> Self {
        let t = (cam.fov_y_deg.to_radians() * 0.5).tan();
        let a = cam.width as f64 / cam.height as f64;
        Self { frame: cam.frame(), tx: t * a, ty: t, width: cam.width as f64, height: cam.height as f64 }
    }

    /// Unit world direction through the centre of pixel (row `i`, column `j`).
    #[inline]
    pub fn world(&self, i: usize, j: usize) -> DVec3 {
        let x = (2.0 * (j as f64 + 0.5) / self.width - 1.0) * self.tx;
        let y = (1.0 - 2.0 * (i as f64 + 0.5) / self.height) * self.ty;
        (self.frame.right * x + self.frame.up * y + self.frame.forward).normalize()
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
