//! Silhouettes of triangle meshes and their analytic gradient, in one of
//! two forms ([`SilhouetteKind`]):
//! * the default, the hard coverage of the pixel centres with analytic
//!   edge antialiasing ([`super::antialias`], Laine et al. 2020): unbiased in
//!   size, gradients at the outline only;
//! * SoftRas' soft union (Liu et al. 2019, Eq. 1 and 4 with the silhouette
//!   aggregate of Eq. 7; PyTorch3D's `SoftSilhouetteShader`): for pixel i
//!   and face j, `D_ij = sigmoid(delta_ij d_ij^2 / sigma)` with `d_ij` the
//!   distance from the pixel centre to the face's edges (`delta = +1`
//!   inside, `-1` outside), and the silhouette `S_i = 1 - prod_j (1 - D_ij)`.
//!
//! Plain Rust, generic over `f32` (training) and `f64` (gradient checks).
//! Faces are clipped to the near plane, projected with the pixel-centre
//! intrinsics of `formats::camera`, binned into screen tiles (PyTorch3D's
//! coarse pass) and shaded tile by tile in parallel. Every pixel sums its
//! faces in face order and every gradient is reduced in a fixed order, so
//! the bits do not depend on the thread count.
//!
//! The kernel is split as Burn's custom-kernel example is: the shared types
//! ([`super::kernel`]), the cameras ([`super::camera`]), the coarse pass
//! ([`super::binning`]), the forward pass ([`forward()`]) and the backward
//! pass ([`backward()`]).

mod backward;
mod forward;

pub use super::binning::Skipped;
pub use super::kernel::{KernelError, MeshBatch, Real, SilhouetteConfig, SilhouetteKind};
pub use backward::backward;
pub use forward::forward;

use super::binning::Image;

/// The forward result, kept for [`backward`].
pub struct SilhouetteState<T> {
    pub batch: usize,
    pub views: usize,
    pub width: usize,
    pub height: usize,
    /// `[batch, views, height, width]`.
    pub silhouettes: Vec<T>,
    /// `P = prod_j (1 - D_ij)` per pixel (kept: `1 - S` loses digits where S is near 1);
    /// empty for [`SilhouetteKind::Antialias`].
    pub(crate) transmission: Vec<T>,
    pub skipped: Skipped,
    /// Pixel-face pairs inside the support, or outline crossings antialiased (the work done).
    pub pairs: usize,
    pub(crate) images: Vec<Image<T>>,
    /// Per image, the antialiased outline crossings (empty for the union).
    pub(crate) crossings: Vec<Vec<super::antialias::Crossing<T>>>,
    pub(crate) vertices_per_mesh: usize,
}
