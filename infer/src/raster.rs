//! The front depth map and silhouette of a mesh in the front camera
//! ([`crate::front`]), from the project's z-buffer ([`crate::render`]):
//! per pixel centre the nearest face, either winding, edges included, and
//! its perspective-correct depth `3 - z`.

use crate::metrics::DepthMap;
use rdsr_formats::Mesh;

/// Front depth map (and mask) of `mesh` at the front camera's 128x128.
pub fn front_depth(mesh: &Mesh) -> DepthMap {
    crate::render::depth_map(mesh, &crate::front::camera())
}

/// Front silhouette of `mesh`, row-major, 128x128.
pub fn front_silhouette(mesh: &Mesh) -> Vec<bool> {
    front_depth(mesh).mask
}
