//! The pinhole cameras of the differentiable renderer's kernels (the hard
//! z-buffer, the antialiased outline and the soft union share them): a
//! [`PixelCamera`] as the caller gives it, and [`Cam`], the same camera in
//! the kernels' working precision.

use super::kernel::{c, KernelError};
use num_traits::Float;
use serde::{Deserialize, Serialize};

/// A camera of the soft renderer: mesh-frame point `v` to camera space
/// `c = R v + t` (OpenGL: x right, y up, looking down -z), then to pixels
/// with centres at integers: `u = cx + fx c_x / w`, `v = cy - fy c_y / w`,
/// `w = -c_z` (`formats::camera`'s pixel-centre convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelCamera {
    /// Row-major rotation R.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: usize,
    pub height: usize,
}

impl PixelCamera {
    /// A camera of `formats` (its world is the mesh frame) with the
    /// pixel-centre intrinsics of `formats::camera`.
    pub fn from_camera(cam: &rdsr_formats::Camera) -> Self {
        let m = cam.world_to_camera();
        let k = cam.pinhole();
        let col = |j: usize| m.col(j);
        Self {
            rotation: [0, 1, 2].map(|r| [col(0)[r], col(1)[r], col(2)[r]]),
            translation: [col(3)[0], col(3)[1], col(3)[2]],
            fx: k.fx(),
            fy: k.fy(),
            cx: k.cx(),
            cy: k.cy(),
            width: cam.width as usize,
            height: cam.height as usize,
        }
    }
}

/// A [`PixelCamera`] in the working precision, shared by both kernels.
#[derive(Clone, Copy)]
pub(crate) struct Cam<T> {
    pub(crate) r: [[T; 3]; 3],
    pub(crate) t: [T; 3],
    pub(crate) fx: T,
    pub(crate) fy: T,
    pub(crate) cx: T,
    pub(crate) cy: T,
}

impl<T: Float> Cam<T> {
    /// Checks the camera (finite values, non-zero focal lengths and size); `index` names it in the error.
    pub(crate) fn new(k: &PixelCamera, index: usize) -> Result<Self, KernelError> {
        let vals = k.rotation.iter().flatten().chain(&k.translation).chain([&k.fx, &k.fy, &k.cx, &k.cy]);
        if vals.into_iter().any(|v| !v.is_finite()) || k.fx == 0.0 || k.fy == 0.0 || k.width == 0 || k.height == 0 {
            return Err(KernelError::BadCamera(index));
        }
        Ok(Self {
            r: k.rotation.map(|r| r.map(c)),
            t: k.translation.map(c),
            fx: c(k.fx),
            fy: c(k.fy),
            cx: c(k.cx),
            cy: c(k.cy),
        })
    }

    /// Mesh-frame vertices (flat xyz) to camera space: `R v + t`.
    pub(crate) fn to_camera(&self, verts: &[T]) -> Vec<[T; 3]> {
        verts
            .chunks_exact(3)
            .map(|v| [0, 1, 2].map(|r| self.r[r][0] * v[0] + self.r[r][1] * v[1] + self.r[r][2] * v[2] + self.t[r]))
            .collect()
    }

    /// Camera-space gradients back to the mesh frame: `R^T g`, flat.
    pub(crate) fn to_mesh(&self, g: &[[T; 3]]) -> Vec<T> {
        g.iter()
            .flat_map(|g| [0, 1, 2].map(|d| self.r[0][d] * g[0] + self.r[1][d] * g[1] + self.r[2][d] * g[2]))
            .collect()
    }
}

#[inline]
pub(crate) fn project<T: Float>(p: [T; 3], cam: &Cam<T>) -> [T; 2] {
    let w = -p[2];
    [cam.cx + cam.fx * p[0] / w, cam.cy - cam.fy * p[1] / w]
}

/// The cameras in the working precision, and their shared image size.
pub(crate) fn cams<T: Float>(cameras: &[PixelCamera]) -> Result<(Vec<Cam<T>>, usize, usize), KernelError> {
    let first = cameras.first().ok_or(KernelError::Cameras)?;
    let (w, h) = (first.width, first.height);
    if w == 0 || h == 0 || cameras.iter().any(|k| k.width != w || k.height != h) {
        return Err(KernelError::Cameras);
    }
    let out = cameras.iter().enumerate().map(|(i, k)| Cam::new(k, i)).collect::<Result<Vec<_>, _>>()?;
    Ok((out, w, h))
}
