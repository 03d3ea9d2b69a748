//! What the renderers' kernels share, below all of them: the silhouette
//! settings ([`SilhouetteConfig`], [`SilhouetteKind`]), the errors of a
//! batch that cannot be rendered ([`KernelError`]), a batch of meshes
//! ([`MeshBatch`]) and the float types the kernels run in ([`Real`]).

use num_traits::Float;
use serde::{Deserialize, Serialize};

/// Settings of the silhouette renderer (both kinds).
///
/// Distances are in NDC units, `2 / min(width, height)` per pixel (as in
/// PyTorch3D), so one `sigma` blurs the same share of the image at any
/// resolution: the default `1e-4` is 0.41 px^2 at 128x128.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SilhouetteConfig {
    /// Sharpness: `D = sigmoid(delta d^2 / sigma)`, `d` in NDC units (NDC^2).
    pub sigma: f64,
    /// A face counts at a pixel only where `D >= eps`; outside the support
    /// radius `sqrt(sigma ln((1 - eps) / eps))` it is skipped.
    pub eps: f64,
    /// Near plane (camera-space distance along -z): only the parts of the
    /// faces beyond it count.
    pub near: f64,
    /// Edge of the screen tiles of the binning pass, in pixels.
    pub tile: usize,
    /// How the faces make one silhouette (see [`SilhouetteKind`]).
    pub silhouette: SilhouetteKind,
}

/// How the faces of a mesh make its silhouette.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SilhouetteKind {
    /// The hard coverage of the pixel centres with analytic edge
    /// antialiasing ([`super::antialias`], Laine et al. 2020): unbiased in
    /// size, gradients at the outline only; `sigma` and `eps` are unused.
    #[default]
    Antialias,
    /// SoftRas' probabilistic union `1 - prod_j (1 - D_ij)`: gradients
    /// within the blur's support, but with many small faces (or the front
    /// and back of a closed mesh) the union passes 0.5 outside the outline,
    /// so a fit to it comes out too small.
    SoftUnion,
}

impl Default for SilhouetteConfig {
    fn default() -> Self {
        Self { sigma: 1e-4, eps: 1e-4, near: 0.1, tile: 16, silhouette: SilhouetteKind::default() }
    }
}

impl SilhouetteConfig {
    /// SoftRas' union at this sharpness (the formulation of the paper).
    pub fn soft_union(sigma: f64, eps: f64) -> Self {
        Self { sigma, eps, silhouette: SilhouetteKind::SoftUnion, ..Self::default() }
    }
}

impl SilhouetteConfig {
    /// `T = ln((1 - eps) / eps)`: a face counts where `delta d^2 / sigma >= -T`.
    pub fn cut(&self) -> f64 {
        ((1.0 - self.eps) / self.eps).ln()
    }

    /// The support radius in pixels for an image whose shorter side is `min_side`.
    pub fn support_px(&self, min_side: usize) -> f64 {
        (self.sigma * self.cut()).sqrt() * min_side as f64 / 2.0
    }

    /// Checks the values: sigma > 0, 0 < eps < 0.5, near > 0, tile > 0.
    pub fn validate(&self) -> Result<(), KernelError> {
        let ok = self.sigma.is_finite()
            && self.sigma > 0.0
            && self.eps > 0.0
            && self.eps < 0.5
            && self.near.is_finite()
            && self.near > 0.0
            && self.tile > 0;
        if ok {
            Ok(())
        } else {
            Err(KernelError::Config(*self))
        }
    }
}

/// Why a batch cannot be rendered (bad geometry is skipped and counted instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KernelError {
    #[error("vertex buffer of {len} values is not batch {batch} x V x 3")]
    Shape { len: usize, batch: usize },
    #[error("face {face} refers to vertex {index}, but the mesh has {vertices}")]
    FaceIndex { face: usize, index: u32, vertices: usize },
    #[error("no cameras, or cameras of different image sizes")]
    Cameras,
    #[error("camera {0} has a non-finite or zero value")]
    BadCamera(usize),
    #[error("bad silhouette renderer settings {0:?}: need sigma > 0, 0 < eps < 0.5, near > 0, tile > 0")]
    Config(SilhouetteConfig),
    #[error("upstream gradient has {got} values, expected {expected}")]
    GradShape { got: usize, expected: usize },
}

/// B meshes sharing one face list: `vertices` is `[batch, V, 3]`, flat.
#[derive(Debug, Clone, Copy)]
pub struct MeshBatch<'a, T> {
    pub vertices: &'a [T],
    pub batch: usize,
    pub faces: &'a [[u32; 3]],
}

impl<T> MeshBatch<'_, T> {
    /// Vertices per mesh, after checking the buffer and the face indices.
    pub fn checked_vertex_count(&self) -> Result<usize, KernelError> {
        let len = self.vertices.len();
        if self.batch == 0 || len % (3 * self.batch) != 0 {
            return Err(KernelError::Shape { len, batch: self.batch });
        }
        let nv = len / (3 * self.batch);
        for (f, face) in self.faces.iter().enumerate() {
            if let Some(&index) = face.iter().find(|&&i| i as usize >= nv) {
                return Err(KernelError::FaceIndex { face: f, index, vertices: nv });
            }
        }
        Ok(nv)
    }
}

#[inline]
pub(crate) fn c<T: Float>(x: f64) -> T {
    T::from(x).unwrap()
}

/// The float types the kernels run in: `f32` for training, `f64` for
/// gradient checks.
pub trait Real: Float + Send + Sync + 'static {
    /// `e^x`, as plain arithmetic where that lets the lane loops vectorise.
    fn exp_fast(self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn exp_fast(self) -> f64 {
        self.exp()
    }
}

impl Real for f32 {
    /// Cody-Waite reduction `x = n ln 2 + f`, `|f| <= ln 2 / 2`, and the
    /// degree-7 Taylor polynomial of `e^f` (relative error below 2e-7), scaled
    /// by `2^n` through the exponent bits. Written by hand because libm's
    /// `expf` is a call that stops the pixel loops from vectorising, and no
    /// maintained crate offers an inlinable one; `x` is clamped to [-87, 88].
    #[inline(always)]
    fn exp_fast(self) -> f32 {
        const LOG2E: f32 = std::f32::consts::LOG2_E;
        const LN2_HI: f32 = 0.693_145_75;
        const LN2_LO: f32 = 1.428_606_8e-6;
        const ROUND: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
        let x = self.clamp(-87.0, 88.0);
        let n = (x * LOG2E + ROUND) - ROUND;
        let f = (x - n * LN2_HI) - n * LN2_LO;
        let mut p = 1.0 / 5040.0;
        p = p * f + 1.0 / 720.0;
        p = p * f + 1.0 / 120.0;
        p = p * f + 1.0 / 24.0;
        p = p * f + 1.0 / 6.0;
        p = p * f + 0.5;
        p = p * f + 1.0;
        p = p * f + 1.0;
        p * f32::from_bits(((n as i32 + 127) as u32) << 23)
    }
}

/// Pixels evaluated together along a row: the loops over them are free of
/// branches so that the compiler vectorises them.
pub(crate) const LANES: usize = 8;
