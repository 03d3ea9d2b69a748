//! What the metrics compare, rendered with the project's renderers: depth
//! maps from the z-buffer of `rdsr_npr::render::zbuffer` (per pixel centre
//! the nearest face, either winding, edges included, perspective-correct
//! barycentrics and the depth along -z: the same hits as the dataset's
//! ray-cast `depth.png`), and hard silhouettes from the raster of
//! `rdsr_npr::render::raster` (every face, either winding) for the six views.

use rdsr_formats::measure::metrics::DepthMap;
use rdsr_formats::{Camera, Mesh};
use rdsr_npr::render::camera::PixelCamera;
use rdsr_npr::render::raster::{silhouette, Culling};
use rdsr_npr::render::silhouette::MeshBatch;
use rdsr_npr::render::zbuffer::{rasterize, Fragments};

/// Hits nearer than this to the eye do not count (the dataset's cameras see
/// every object whole, at distance 3 - 1.2 or more).
pub const NEAR: f64 = 1e-6;

/// The z-buffer of `mesh` (front-frame coordinates) seen by `cam`.
pub fn fragments(mesh: &Mesh, cam: &Camera) -> Fragments<f64> {
    let vertices: Vec<f64> = mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    let batch = MeshBatch { vertices: &vertices, batch: 1, faces: &mesh.faces };
    rasterize(batch, &PixelCamera::from_camera(cam), NEAR).expect("a mesh with valid indices and a valid camera")
}

/// The depth map (camera-space depth along -z) and mask of `mesh` seen by `cam`.
pub fn depth_map(mesh: &Mesh, cam: &Camera) -> DepthMap {
    let f = fragments(mesh, cam);
    let mask = f.face.iter().map(|&x| x != Fragments::<f64>::NONE).collect();
    DepthMap { width: f.width, height: f.height, depth: f.depth, mask }
}

/// The hard silhouettes of `mesh` (already in the frame: scale 1) in each
/// camera, every face drawn.
pub fn silhouettes<const N: usize>(mesh: &Mesh, cams: &[Camera; N]) -> [Vec<bool>; N] {
    cams.each_ref().map(|c| silhouette(mesh, c, 1.0, Culling::None).into_iter().map(|v| v != 0).collect())
}

/// Front depth map (and mask) of `mesh` at the front camera's 128x128.
pub fn front_depth(mesh: &Mesh) -> DepthMap {
    depth_map(mesh, &crate::front::camera())
}

/// Front silhouette of `mesh`, row-major, 128x128.
pub fn front_silhouette(mesh: &Mesh) -> Vec<bool> {
    front_depth(mesh).mask
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn sphere(r: f64) -> Mesh {
        let mut m = rdsr_data::icosphere::icosphere(4);
        for p in &mut m.positions {
            *p *= r;
        }
        m
    }

    #[test]
    fn depth_of_a_sphere() {
        let cam = crate::front::camera();
        let d = depth_map(&sphere(0.5), &cam);
        let c = 64 * 128 + 64;
        assert!(d.mask[c] && !d.mask[0]);
        // Near the centre the depth is 3 - 0.5 (the icosphere's facets are a little inside).
        assert!((d.depth[c] - 2.5).abs() < 2e-3, "{}", d.depth[c]);
        // The z-buffer's mask and the raster silhouette agree up to edge pixels.
        let [s] = silhouettes(&sphere(0.5), &[cam]);
        let diff = s.iter().zip(&d.mask).filter(|(a, b)| a != b).count();
        assert!(diff <= 4, "{diff}");
    }
}
