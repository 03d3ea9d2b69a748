//! The coarse pass of the soft kernels (PyTorch3D's binning): every face
//! clipped to the near plane, projected, and listed in the screen tiles its
//! support reaches, in face order.

use super::camera::{project, Cam};
use super::kernel::{c, SilhouetteConfig};
use num_traits::Float;
use serde::{Deserialize, Serialize};

/// Faces left out of an image, summed over all images of a batch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    /// A vertex has a NaN or infinite coordinate.
    pub non_finite: usize,
    /// Zero area on screen (also faces seen exactly edge-on).
    pub degenerate: usize,
    /// Entirely in front of the near plane (behind the camera).
    pub behind_near: usize,
    /// Crossing the near plane: clipped, the part beyond it kept.
    pub clipped: usize,
    /// Beyond the support radius of every pixel.
    pub off_image: usize,
}

impl Skipped {
    pub(crate) fn add(&mut self, o: &Skipped) {
        self.non_finite += o.non_finite;
        self.degenerate += o.degenerate;
        self.behind_near += o.behind_near;
        self.clipped += o.clipped;
        self.off_image += o.off_image;
    }
}

/// Where a vertex of a clipped face polygon comes from.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Source<T> {
    Vertex(u32),
    /// `c = c_a + t (c_b - c_a)`, on the near plane.
    Clip {
        a: u32,
        b: u32,
        t: T,
    },
}

/// A face on screen: its near-clipped polygon (3 or 4 corners), each edge
/// as an outward line `l(p) = n . p + c` (unit normal, pixels, positive
/// outside) for the inside test and the inside distance, and the pixel box
/// its support reaches.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Poly<T> {
    pub(crate) n: usize,
    pub(crate) pts: [[T; 2]; 4],
    pub(crate) src: [Source<T>; 4],
    /// Per edge k (corner k to corner k + 1): outward unit normal and offset.
    pub(crate) line: [[T; 3]; 4],
    /// Per edge: its direction and 1 / its squared length.
    pub(crate) edge: [[T; 3]; 4],
    /// Inclusive pixel box (x0, x1, y0, y1), clipped to the image.
    pub(crate) bbox: [usize; 4],
}

impl<T: Float> Poly<T> {
    fn new(n: usize, pts: [[T; 2]; 4], src: [Source<T>; 4], sign: T, bbox: [usize; 4]) -> Self {
        // Unused edges (triangles) never face a pixel and never attain the maximum.
        let mut line = [[T::zero(), T::zero(), T::neg_infinity()]; 4];
        let mut edge = [[T::zero(); 3]; 4];
        for k in 0..n {
            let (a, b) = (pts[k], pts[if k + 1 == n { 0 } else { k + 1 }]);
            let e = [b[0] - a[0], b[1] - a[1]];
            let len2 = e[0] * e[0] + e[1] * e[1];
            let len = len2.sqrt();
            // Inside is sign * cross(e, p - a) >= 0; l = -sign * cross(e, p - a) / |e|.
            if len > T::zero() {
                line[k] = [sign * e[1] / len, -sign * e[0] / len, sign * (e[0] * a[1] - e[1] * a[0]) / len];
                edge[k] = [e[0], e[1], T::one() / len2];
            } else {
                // A zero-length edge (two corners on one pixel point): its line never decides.
                line[k] = [T::zero(), T::zero(), T::neg_infinity()];
            }
        }
        Self { n, pts, src, line, edge, bbox }
    }
}

/// One image (mesh b, camera k) after the binning pass.
pub(crate) struct Image<T> {
    pub(crate) cam_verts: Vec<[T; 3]>,
    pub(crate) polys: Vec<Poly<T>>,
    /// CSR: the polygons of tile `t` are `entries[start[t]..start[t + 1]]`, in face order.
    pub(crate) start: Vec<usize>,
    pub(crate) entries: Vec<u32>,
    pub(crate) skipped: Skipped,
}

impl<T> Image<T> {
    /// The polygons binned to tile `tile`, in face order.
    pub(crate) fn tile_entries(&self, tile: usize) -> &[u32] {
        &self.entries[self.start[tile]..self.start[tile + 1]]
    }

    /// The pixel range of polygon `p` inside tile `tile` (inclusive, may be empty).
    pub(crate) fn range_in_tile(&self, p: &Poly<T>, tile: usize, tx: usize, t: usize) -> (usize, usize, usize, usize) {
        tile_range(p, tile, tx, t)
    }
}

/// Clips each face to the near plane, projects and bins it (the coarse pass):
/// a polygon goes to every tile within `radius` pixels of it.
pub(crate) fn prepare<T: Float>(
    cam_verts: Vec<[T; 3]>,
    faces: &[[u32; 3]],
    cam: &Cam<T>,
    cfg: &SilhouetteConfig,
    (w, h): (usize, usize),
    radius: f64,
) -> Image<T> {
    let near: T = c(cfg.near);
    let radius: T = c(radius);
    let mut skipped = Skipped::default();
    let mut polys = Vec::with_capacity(faces.len());
    for face in faces {
        let cv = face.map(|i| cam_verts[i as usize]);
        if cv.iter().flatten().any(|x| !x.is_finite()) {
            skipped.non_finite += 1;
            continue;
        }
        let depth = cv.map(|p| -p[2]);
        let front = depth.map(|d| d > near);
        if !front.iter().any(|&f| f) {
            skipped.behind_near += 1;
            continue;
        }
        // Sutherland-Hodgman against w = near: at most 4 corners.
        let mut n = 0;
        let mut src = [Source::Vertex(0); 4];
        let mut cam_pts = [[T::zero(); 3]; 4];
        for k in 0..3 {
            let k1 = (k + 1) % 3;
            if front[k] {
                src[n] = Source::Vertex(face[k]);
                cam_pts[n] = cv[k];
                n += 1;
            }
            if front[k] != front[k1] {
                let t = (depth[k] - near) / (depth[k] - depth[k1]);
                src[n] = Source::Clip { a: face[k], b: face[k1], t };
                cam_pts[n] = [0, 1, 2].map(|d| cv[k][d] + t * (cv[k1][d] - cv[k][d]));
                n += 1;
            }
        }
        if n != 3 || front.iter().any(|&f| !f) {
            skipped.clipped += 1;
        }
        let mut pts = [[T::zero(); 2]; 4];
        for k in 0..n {
            pts[k] = project(cam_pts[k], cam);
        }
        let mut area = T::zero();
        for k in 0..n {
            let (a, b) = (pts[k], pts[(k + 1) % n]);
            area = area + (a[0] * b[1] - a[1] * b[0]);
        }
        if !(area.abs() > c(1e-12)) || pts[..n].iter().flatten().any(|x| !x.is_finite()) {
            skipped.degenerate += 1;
            continue;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (T::infinity(), T::neg_infinity(), T::infinity(), T::neg_infinity());
        for p in &pts[..n] {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        let lo = |v: T| (v - radius).ceil().max(T::zero());
        let hi = |v: T, size: usize| (v + radius).floor().min(c((size - 1) as f64));
        let (bx0, bx1, by0, by1) = (lo(x0), hi(x1, w), lo(y0), hi(y1, h));
        if bx0 > bx1 || by0 > by1 {
            skipped.off_image += 1;
            continue;
        }
        let bbox = [bx0, bx1, by0, by1].map(|v| v.to_usize().unwrap());
        polys.push(Poly::new(n, pts, src, area.signum(), bbox));
    }
    // Bin into tiles (counting pass, then fill in face order).
    let t = cfg.tile;
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let mut count = vec![0usize; tx * ty + 1];
    for p in &polys {
        for row in p.bbox[2] / t..=p.bbox[3] / t {
            for col in p.bbox[0] / t..=p.bbox[1] / t {
                count[row * tx + col + 1] += 1;
            }
        }
    }
    for i in 1..count.len() {
        count[i] += count[i - 1];
    }
    let start = count.clone();
    let mut fill = count;
    let mut entries = vec![0u32; *start.last().unwrap()];
    for (pi, p) in polys.iter().enumerate() {
        for row in p.bbox[2] / t..=p.bbox[3] / t {
            for col in p.bbox[0] / t..=p.bbox[1] / t {
                let slot = &mut fill[row * tx + col];
                entries[*slot] = pi as u32;
                *slot += 1;
            }
        }
    }
    Image { cam_verts, polys, start, entries, skipped }
}

/// The pixel range of polygon `p` inside tile `tile` (inclusive, may be empty).
#[inline]
pub(crate) fn tile_range<T>(p: &Poly<T>, tile: usize, tx: usize, t: usize) -> (usize, usize, usize, usize) {
    let (col, row) = (tile % tx, tile / tx);
    let x0 = p.bbox[0].max(col * t);
    let x1 = p.bbox[1].min(col * t + t - 1);
    let y0 = p.bbox[2].max(row * t);
    let y1 = p.bbox[3].min(row * t + t - 1);
    (x0, x1, y0, y1)
}
