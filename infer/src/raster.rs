//! A small pixel-centre rasteriser of a mesh in the front camera: its
//! silhouette (the union of the projected faces, every face counted) and
//! its front depth map (z-buffer of `3 - z`, perspective-correct). Enough
//! for checking the inflation and for depth metrics until the project's
//! renderer is wired in.

use crate::front;
use crate::metrics::DepthMap;
use glam::DVec2;
use rdsr_formats::Mesh;

/// Front depth map (and mask) of `mesh` at the front camera's 128x128.
pub fn front_depth(mesh: &Mesh) -> DepthMap {
    let n = front::SIZE;
    let mut depth = vec![f64::INFINITY; n * n];
    for f in 0..mesh.faces.len() {
        let p = mesh.corners(f);
        if p.iter().any(|c| c.z >= front::DISTANCE) {
            continue; // behind the eye
        }
        let uv: [DVec2; 3] = p.map(front::project);
        let t: [f64; 3] = p.map(|c| front::DISTANCE - c.z);
        let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
        if area == 0.0 {
            continue;
        }
        let lo = uv[0].min(uv[1]).min(uv[2]);
        let hi = uv[0].max(uv[1]).max(uv[2]);
        let (j0, j1) = (lo.x.ceil().max(0.0) as i64, hi.x.floor().min(n as f64 - 1.0) as i64);
        let (i0, i1) = (lo.y.ceil().max(0.0) as i64, hi.y.floor().min(n as f64 - 1.0) as i64);
        for i in i0..=i1 {
            for j in j0..=j1 {
                let q = DVec2::new(j as f64, i as f64);
                let w0 = (uv[2] - uv[1]).perp_dot(q - uv[1]) / area;
                let w1 = (uv[0] - uv[2]).perp_dot(q - uv[2]) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let inv = w0 / t[0] + w1 / t[1] + w2 / t[2];
                let d = 1.0 / inv;
                let k = i as usize * n + j as usize;
                if d < depth[k] {
                    depth[k] = d;
                }
            }
        }
    }
    let mask: Vec<bool> = depth.iter().map(|d| d.is_finite()).collect();
    let depth = depth.into_iter().map(|d| if d.is_finite() { d } else { 0.0 }).collect();
    DepthMap { width: n, height: n, depth, mask }
}

/// Front silhouette of `mesh`, row-major, 128x128.
pub fn front_silhouette(mesh: &Mesh) -> Vec<bool> {
    front_depth(mesh).mask
}
