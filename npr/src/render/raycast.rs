//! The front-view images of a sample by ray casting one ray per pixel
//! centre (DESIGN.md section 3): mask, camera-space shading-normal map and
//! 16-bit depth.

use crate::render::bvh::{Hit, MeshBvh};
use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::{Camera, Mesh};
use serde::{Deserialize, Serialize};

/// Linear 16-bit depth: `value = 1 + round((z - z_min) / (z_max - z_min) * 65534)`,
/// clamped to 1..=65535, `z` the camera-space distance along -z; 0 is background.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthMapping {
    pub z_min: f64,
    pub z_max: f64,
}

impl DepthMapping {
    pub fn encode(&self, z: f64) -> u16 {
        let q = ((z - self.z_min) / (self.z_max - self.z_min) * 65534.0).round();
        (1.0 + q.clamp(0.0, 65534.0)) as u16
    }

    /// The depth of an encoded value (`None` for background).
    pub fn decode(&self, v: u16) -> Option<f64> {
        (v != 0).then(|| self.z_min + (v as f64 - 1.0) / 65534.0 * (self.z_max - self.z_min))
    }
}

/// Front-view images, row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontImages {
    /// 255 where a ray hits the object.
    pub mask: Vec<u8>,
    /// RGB8 of (n + 1) / 2 for the camera-space shading normal; black background.
    pub normal: Vec<u8>,
    pub depth: Vec<u16>,
}

/// The closest hit (face, distance, barycentrics) through every pixel
/// centre of `cam`, row-major, for the object scaled by `scale` about the
/// origin; `t` is in the object's own units (times `scale` for world
/// units, kept apart so no precision is lost). This is the visibility buffer
/// the trainer needs for a predicted mesh (face ids and barycentrics).
pub fn hit_buffer(bvh: &MeshBvh, cam: &Camera, scale: f64) -> Vec<Option<Hit>> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let rays = rdsr_formats::camera::PixelRays::new(cam);
    // The object is scaled by s: cast from eye / s in object space; a hit at
    // t there is at s t in world space along the same direction.
    let origin = cam.frame().eye / scale;
    (0..w * h)
        .into_par_iter()
        .with_min_len(w)
        .map(|k| bvh.closest_hit(origin, rays.world(k / w, k % w), 0.0, f32::INFINITY))
        .collect()
}

/// Casts the rays of `cam` at the object scaled by `scale` about the origin.
/// `normals` are the per-vertex shading normals, interpolated by barycentrics.
pub fn render_front(
    bvh: &MeshBvh,
    mesh: &Mesh,
    normals: &[DVec3],
    cam: &Camera,
    scale: f64,
    depth: &DepthMapping,
) -> FrontImages {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let frame = cam.frame();
    let rays = rdsr_formats::camera::PixelRays::new(cam);
    let hits = hit_buffer(bvh, cam, scale);
    let mut out = FrontImages { mask: vec![0; w * h], normal: vec![0; 3 * w * h], depth: vec![0; w * h] };
    for (k, hit) in hits.iter().enumerate() {
        let Some(hit) = hit else { continue };
        let f = mesh.faces[hit.face as usize];
        let (b1, b2) = (hit.b1 as f64, hit.b2 as f64);
        let n = (normals[f[0] as usize] * (1.0 - b1 - b2) + normals[f[1] as usize] * b1 + normals[f[2] as usize] * b2)
            .normalize_or_zero();
        let n_cam = DVec3::new(n.dot(frame.right), n.dot(frame.up), -n.dot(frame.forward));
        out.mask[k] = 255;
        for c in 0..3 {
            out.normal[3 * k + c] = ((n_cam[c] + 1.0) * 0.5 * 255.0).round().clamp(0.0, 255.0) as u8;
        }
        let z = hit.t as f64 * scale * rays.world(k / w, k % w).dot(frame.forward);
        out.depth[k] = depth.encode(z);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_round_trip() {
        let m = DepthMapping { z_min: 1.8, z_max: 4.2 };
        assert_eq!(m.encode(1.8), 1);
        assert_eq!(m.encode(4.2), 65535);
        assert_eq!(m.encode(0.0), 1);
        assert!((m.decode(m.encode(3.0)).unwrap() - 3.0).abs() < 2.4 / 65534.0);
        assert_eq!(m.decode(0), None);
    }
}
