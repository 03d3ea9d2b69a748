//! Silhouettes by rasterising the projected triangles at pixel centres: a
//! pixel is covered when its centre lies in any triangle (either winding,
//! edges included). No depth test is needed for a silhouette, which makes
//! this several times cheaper than casting a ray per pixel; the tests check
//! it against the ray-cast mask of the same camera.

use glam::DVec3;
use rdsr_formats::{Camera, Mesh};

/// Pixel coordinates (column, row; pixel centres at integers) and the
/// distance in front of the camera of the object point `p` scaled by `scale`.
#[inline]
pub fn project(cam: &Camera, frame: &rdsr_formats::camera::Frame, p: DVec3, scale: f64) -> (f64, f64, f64) {
    let t = (cam.fov_y_deg.to_radians() * 0.5).tan();
    let a = cam.width as f64 / cam.height as f64;
    let rel = p * scale - frame.eye;
    let zf = rel.dot(frame.forward);
    let x = rel.dot(frame.right) / (zf * t * a);
    let y = rel.dot(frame.up) / (zf * t);
    ((x + 1.0) * cam.width as f64 * 0.5 - 0.5, (1.0 - y) * cam.height as f64 * 0.5 - 0.5, zf)
}

/// Binary silhouette (255 object, 0 background), row-major from the top-left.
/// Triangles reaching behind the camera (closer than 1e-9) are skipped: the
/// dataset cameras see the whole object in front of them.
pub fn silhouette(mesh: &Mesh, cam: &Camera, scale: f64) -> Vec<u8> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let frame = cam.frame();
    let proj: Vec<(f64, f64, f64)> = mesh.positions.iter().map(|&p| project(cam, &frame, p, scale)).collect();
    let mut img = vec![0u8; w * h];
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| proj[i as usize]);
        if a.2 <= 1e-9 || b.2 <= 1e-9 || c.2 <= 1e-9 {
            continue;
        }
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area == 0.0 {
            continue;
        }
        let s = area.signum();
        let j0 = a.0.min(b.0).min(c.0).ceil().max(0.0) as i64;
        let j1 = a.0.max(b.0).max(c.0).floor().min(w as f64 - 1.0) as i64;
        let i0 = a.1.min(b.1).min(c.1).ceil().max(0.0) as i64;
        let i1 = a.1.max(b.1).max(c.1).floor().min(h as f64 - 1.0) as i64;
        for i in i0..=i1 {
            let y = i as f64;
            for j in j0..=j1 {
                let x = j as f64;
                let e0 = s * ((b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0));
                let e1 = s * ((c.0 - b.0) * (y - b.1) - (c.1 - b.1) * (x - b.0));
                let e2 = s * ((a.0 - c.0) * (y - c.1) - (a.1 - c.1) * (x - c.0));
                if e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 {
                    img[i as usize * w + j as usize] = 255;
                }
            }
        }
    }
    img
}
