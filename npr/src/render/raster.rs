//! Silhouettes by rasterising the projected triangles at pixel centres: a
//! pixel is covered when its centre lies in any triangle (either winding,
//! edges included). No depth test is needed for a silhouette, which makes
//! this several times cheaper than casting a ray per pixel; the tests check
//! it against the ray-cast mask of the same camera.

use glam::DVec3;
use rdsr_formats::camera::{Frame, Pinhole};
use rdsr_formats::{Camera, Mesh};

/// Projection of object points into pixel coordinates of one camera
/// ([`Pinhole::project`] after the object scale and the camera frame).
pub struct Projector {
    frame: Frame,
    pinhole: Pinhole,
    scale: f64,
}

impl Projector {
    pub fn new(cam: &Camera, scale: f64) -> Self {
        Self { frame: cam.frame(), pinhole: Pinhole::new(cam), scale }
    }

    /// Column, row (pixel centres at integers, [`rdsr_formats::camera::PixelGrid::Centres`])
    /// and distance in front of the camera of the object point `p` scaled by `scale`.
    #[inline]
    pub fn project(&self, p: DVec3) -> (f64, f64, f64) {
        let rel = p * self.scale - self.frame.eye;
        let zf = rel.dot(self.frame.forward);
        let uv = self.pinhole.project(DVec3::new(rel.dot(self.frame.right), rel.dot(self.frame.up), -zf));
        (uv.x, uv.y, zf)
    }
}

/// Smallest integer >= x, for |x| well inside i64 (no libm call).
#[inline]
fn ceil_i(x: f64) -> i64 {
    let c = x as i64;
    if (c as f64) < x {
        c + 1
    } else {
        c
    }
}

/// Largest integer <= x.
#[inline]
fn floor_i(x: f64) -> i64 {
    let c = x as i64;
    if (c as f64) > x {
        c - 1
    } else {
        c
    }
}

/// Which faces can be skipped when filling a silhouette.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Culling {
    /// Draw every face (any mesh).
    None,
    /// Draw only faces whose counter-clockwise side faces the camera. Exact
    /// for a closed, consistently and outward-oriented mesh: every ray that
    /// hits it enters through such a face. Halves the work.
    BackFaces,
}

impl Culling {
    /// `BackFaces` when the topology guarantees it is exact, else `None`.
    pub fn for_mesh(topology: &rdsr_formats::topology::Topology, volume: f64) -> Self {
        if topology.closed && topology.edge_manifold && topology.inconsistently_oriented_edges == 0 && volume > 0.0 {
            Culling::BackFaces
        } else {
            Culling::None
        }
    }
}

/// Binary silhouette (255 object, 0 background), row-major from the top-left.
/// Triangles reaching behind the camera (closer than 1e-9) are skipped: the
/// dataset cameras see the whole object in front of them.
pub fn silhouette(mesh: &Mesh, cam: &Camera, scale: f64, culling: Culling) -> Vec<u8> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let pr = Projector::new(cam, scale);
    let proj: Vec<(f64, f64, f64)> = mesh.positions.iter().map(|&p| pr.project(p)).collect();
    let mut img = vec![0u8; w * h];
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| proj[i as usize]);
        if a.2 <= 1e-9 || b.2 <= 1e-9 || c.2 <= 1e-9 {
            continue;
        }
        let j0 = ceil_i(a.0.min(b.0).min(c.0)).max(0);
        let j1 = floor_i(a.0.max(b.0).max(c.0)).min(w as i64 - 1);
        let i0 = ceil_i(a.1.min(b.1).min(c.1)).max(0);
        let i1 = floor_i(a.1.max(b.1).max(c.1)).min(h as i64 - 1);
        if j0 > j1 || i0 > i1 {
            continue; // no pixel centre inside the bounding box: most faces at 128x128
        }
        // Rows go down, so a counter-clockwise (front) face has negative area here.
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area == 0.0 || (culling == Culling::BackFaces && area > 0.0) {
            continue;
        }
        let s = area.signum();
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
