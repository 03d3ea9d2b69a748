//! Soft silhouettes of triangle meshes and their analytic gradient (SoftRas,
//! Liu et al. 2019, Eq. 1 and 4 with the silhouette aggregate of Eq. 7;
//! PyTorch3D's `SoftSilhouetteShader`): for pixel i and face j,
//! `D_ij = sigmoid(delta_ij d_ij^2 / sigma)` with `d_ij` the distance from
//! the pixel centre to the face's edges (`delta = +1` inside, `-1` outside),
//! and the silhouette `S_i = 1 - prod_j (1 - D_ij)`.
//!
//! Plain Rust, generic over `f32` (training) and `f64` (gradient checks).
//! Faces are clipped to the near plane, projected with the pixel-centre
//! intrinsics of `formats::camera`, binned into screen tiles (PyTorch3D's
//! coarse pass) and shaded tile by tile in parallel. Every pixel sums its
//! faces in face order and every gradient is reduced in a fixed order, so
//! the bits do not depend on the thread count.

use num_traits::Float;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of the soft silhouette.
///
/// Distances are in NDC units, `2 / min(width, height)` per pixel (as in
/// PyTorch3D), so one `sigma` blurs the same share of the image at any
/// resolution: the default `1e-4` is 0.41 px^2 at 128x128.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoftConfig {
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
    /// How the faces make one silhouette (see [`Silhouette`]).
    pub silhouette: Silhouette,
}

/// How the faces of a mesh make its silhouette.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Silhouette {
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

impl Default for SoftConfig {
    fn default() -> Self {
        Self { sigma: 1e-4, eps: 1e-4, near: 0.1, tile: 16, silhouette: Silhouette::default() }
    }
}

impl SoftConfig {
    /// SoftRas' union at this sharpness (the formulation of the paper).
    pub fn soft_union(sigma: f64, eps: f64) -> Self {
        Self { sigma, eps, silhouette: Silhouette::SoftUnion, ..Self::default() }
    }
}

impl SoftConfig {
    /// `T = ln((1 - eps) / eps)`: a face counts where `delta d^2 / sigma >= -T`.
    pub fn cut(&self) -> f64 {
        ((1.0 - self.eps) / self.eps).ln()
    }

    /// The support radius in pixels for an image whose shorter side is `min_side`.
    pub fn support_px(&self, min_side: usize) -> f64 {
        (self.sigma * self.cut()).sqrt() * min_side as f64 / 2.0
    }

    /// Checks the values: sigma > 0, 0 < eps < 0.5, near > 0, tile > 0.
    pub fn validate(&self) -> Result<(), SoftError> {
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
            Err(SoftError::Config(*self))
        }
    }
}

/// A camera of the soft renderer: mesh-frame point `v` to camera space
/// `c = R v + t` (OpenGL: x right, y up, looking down -z), then to pixels
/// with centres at integers: `u = cx + fx c_x / w`, `v = cy - fy c_y / w`,
/// `w = -c_z` (`formats::camera`'s pixel-centre convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SoftCamera {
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

impl SoftCamera {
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

/// Why a batch cannot be rendered (bad geometry is skipped and counted instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoftError {
    #[error("vertex buffer of {len} values is not batch {batch} x V x 3")]
    Shape { len: usize, batch: usize },
    #[error("face {face} refers to vertex {index}, but the mesh has {vertices}")]
    FaceIndex { face: usize, index: u32, vertices: usize },
    #[error("no cameras, or cameras of different image sizes")]
    Cameras,
    #[error("camera {0} has a non-finite or zero value")]
    BadCamera(usize),
    #[error("bad silhouette renderer settings {0:?}: need sigma > 0, 0 < eps < 0.5, near > 0, tile > 0")]
    Config(SoftConfig),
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
    pub fn checked_vertex_count(&self) -> Result<usize, SoftError> {
        let len = self.vertices.len();
        if self.batch == 0 || len % (3 * self.batch) != 0 {
            return Err(SoftError::Shape { len, batch: self.batch });
        }
        let nv = len / (3 * self.batch);
        for (f, face) in self.faces.iter().enumerate() {
            if let Some(&index) = face.iter().find(|&&i| i as usize >= nv) {
                return Err(SoftError::FaceIndex { face: f, index, vertices: nv });
            }
        }
        Ok(nv)
    }
}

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
    fn add(&mut self, o: &Skipped) {
        self.non_finite += o.non_finite;
        self.degenerate += o.degenerate;
        self.behind_near += o.behind_near;
        self.clipped += o.clipped;
        self.off_image += o.off_image;
    }
}

/// Where a vertex of a clipped face polygon comes from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Source<T> {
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
pub(super) struct Poly<T> {
    pub(super) n: usize,
    pub(super) pts: [[T; 2]; 4],
    src: [Source<T>; 4],
    /// Per edge k (corner k to corner k + 1): outward unit normal and offset.
    pub(super) line: [[T; 3]; 4],
    /// Per edge: its direction and 1 / its squared length.
    edge: [[T; 3]; 4],
    /// Inclusive pixel box (x0, x1, y0, y1), clipped to the image.
    pub(super) bbox: [usize; 4],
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
pub(super) struct Image<T> {
    cam_verts: Vec<[T; 3]>,
    pub(super) polys: Vec<Poly<T>>,
    /// CSR: the polygons of tile `t` are `entries[start[t]..start[t + 1]]`, in face order.
    start: Vec<usize>,
    entries: Vec<u32>,
    skipped: Skipped,
}

impl<T> Image<T> {
    /// The polygons binned to tile `tile`, in face order.
    pub(super) fn tile_entries(&self, tile: usize) -> &[u32] {
        &self.entries[self.start[tile]..self.start[tile + 1]]
    }

    /// The pixel range of polygon `p` inside tile `tile` (inclusive, may be empty).
    pub(super) fn range_in_tile(&self, p: &Poly<T>, tile: usize, tx: usize, t: usize) -> (usize, usize, usize, usize) {
        tile_range(p, tile, tx, t)
    }
}

/// A [`SoftCamera`] in the working precision, shared by both kernels.
#[derive(Clone, Copy)]
pub(super) struct Cam<T> {
    pub(super) r: [[T; 3]; 3],
    pub(super) t: [T; 3],
    pub(super) fx: T,
    pub(super) fy: T,
    pub(super) cx: T,
    pub(super) cy: T,
}

impl<T: Float> Cam<T> {
    /// Checks the camera (finite values, non-zero focal lengths and size); `index` names it in the error.
    pub(super) fn new(k: &SoftCamera, index: usize) -> Result<Self, SoftError> {
        let vals = k.rotation.iter().flatten().chain(&k.translation).chain([&k.fx, &k.fy, &k.cx, &k.cy]);
        if vals.into_iter().any(|v| !v.is_finite()) || k.fx == 0.0 || k.fy == 0.0 || k.width == 0 || k.height == 0 {
            return Err(SoftError::BadCamera(index));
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
    pub(super) fn to_camera(&self, verts: &[T]) -> Vec<[T; 3]> {
        verts
            .chunks_exact(3)
            .map(|v| [0, 1, 2].map(|r| self.r[r][0] * v[0] + self.r[r][1] * v[1] + self.r[r][2] * v[2] + self.t[r]))
            .collect()
    }

    /// Camera-space gradients back to the mesh frame: `R^T g`, flat.
    pub(super) fn to_mesh(&self, g: &[[T; 3]]) -> Vec<T> {
        g.iter()
            .flat_map(|g| [0, 1, 2].map(|d| self.r[0][d] * g[0] + self.r[1][d] * g[1] + self.r[2][d] * g[2]))
            .collect()
    }
}

/// The forward result, kept for [`backward`].
pub struct SoftState<T> {
    pub batch: usize,
    pub views: usize,
    pub width: usize,
    pub height: usize,
    /// `[batch, views, height, width]`.
    pub silhouettes: Vec<T>,
    /// `P = prod_j (1 - D_ij)` per pixel (kept: `1 - S` loses digits where S is near 1);
    /// empty for [`Silhouette::Antialias`].
    transmission: Vec<T>,
    pub skipped: Skipped,
    /// Pixel-face pairs inside the support, or outline crossings antialiased (the work done).
    pub pairs: usize,
    images: Vec<Image<T>>,
    /// Per image, the antialiased outline crossings (empty for the union).
    crossings: Vec<Vec<super::antialias::Crossing<T>>>,
    vertices_per_mesh: usize,
}

#[inline]
fn c<T: Float>(x: f64) -> T {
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
const LANES: usize = 8;

/// `1 - D` of polygon `poly` at the pixels `(x0 + i, y)`, `i < LANES`, with
/// `1` where the pair is outside the support; and the pairs counted.
#[inline(always)]
fn row_transmission<T: Real, const N: usize>(poly: &Poly<T>, xs: &[T; LANES], y: T, scale: T, cut: T) -> [T; LANES] {
    let mut out = [T::one(); LANES];
    for (o, &x) in out.iter_mut().zip(xs) {
        let (d2_in, d2_out, inside) = lane_distances::<T, N>(poly, x, y);
        let arg = if inside { d2_in * scale } else { -(d2_out * scale) };
        let f = T::one() / (T::one() + arg.exp_fast());
        *o = if arg >= cut { f } else { T::one() };
    }
    out
}

/// Edge `k` of `poly` at pixel (x, y): the outward line distance `l`, and
/// for the closest point `a + t (b - a)` of the segment, `t`, the offset
/// `p - closest` and its squared length.
#[inline(always)]
fn edge_at<T: Real>(poly: &Poly<T>, k: usize, x: T, y: T) -> (T, T, T, T, T) {
    let l = poly.line[k];
    let lk = l[0] * x + l[1] * y + l[2];
    let a = poly.pts[k];
    let [ex, ey, inv] = poly.edge[k];
    let (ax, ay) = (x - a[0], y - a[1]);
    let t = ((ax * ex + ay * ey) * inv).max(T::zero()).min(T::one());
    let (rx, ry) = (ax - t * ex, ay - t * ey);
    (lk, t, rx, ry, rx * rx + ry * ry)
}

/// At pixel (x, y): the squared distance to the nearest edge line (exact
/// inside a convex polygon), the squared distance to the boundary over the
/// edges that face the pixel (exact outside), and whether it is inside.
#[inline(always)]
fn lane_distances<T: Real, const N: usize>(poly: &Poly<T>, x: T, y: T) -> (T, T, bool) {
    let mut lmax = T::neg_infinity();
    let mut d2_out = T::infinity();
    for k in 0..N {
        let (lk, _, _, _, d2) = edge_at(poly, k, x, y);
        lmax = lmax.max(lk);
        d2_out = if lk > T::zero() { d2_out.min(d2) } else { d2_out };
    }
    (lmax * lmax, d2_out, lmax <= T::zero())
}

#[inline]
fn project<T: Float>(p: [T; 3], cam: &Cam<T>) -> [T; 2] {
    let w = -p[2];
    [cam.cx + cam.fx * p[0] / w, cam.cy - cam.fy * p[1] / w]
}

/// Clips each face to the near plane, projects and bins it (the coarse pass):
/// a polygon goes to every tile within `radius` pixels of it.
fn prepare<T: Float>(
    cam_verts: Vec<[T; 3]>,
    faces: &[[u32; 3]],
    cam: &Cam<T>,
    cfg: &SoftConfig,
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
fn tile_range<T>(p: &Poly<T>, tile: usize, tx: usize, t: usize) -> (usize, usize, usize, usize) {
    let (col, row) = (tile % tx, tile / tx);
    let x0 = p.bbox[0].max(col * t);
    let x1 = p.bbox[1].min(col * t + t - 1);
    let y0 = p.bbox[2].max(row * t);
    let y1 = p.bbox[3].min(row * t + t - 1);
    (x0, x1, y0, y1)
}

pub(super) fn cams<T: Float>(cameras: &[SoftCamera]) -> Result<(Vec<Cam<T>>, usize, usize), SoftError> {
    let first = cameras.first().ok_or(SoftError::Cameras)?;
    let (w, h) = (first.width, first.height);
    if w == 0 || h == 0 || cameras.iter().any(|k| k.width != w || k.height != h) {
        return Err(SoftError::Cameras);
    }
    let out = cameras.iter().enumerate().map(|(i, k)| Cam::new(k, i)).collect::<Result<Vec<_>, _>>()?;
    Ok((out, w, h))
}

/// The transmission `prod (1 - D)` of one tile (row-major, `t` x `t`) and
/// its pixel-face pairs inside the support. Runs the AVX2 + FMA build of the
/// same code where the CPU has it (the same operations, so the same bits).
fn shade_tile<T: Real>(img: &Image<T>, tile: usize, tx: usize, t: usize, scale: T, cut: T) -> (Vec<T>, usize) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { shade_tile_avx2(img, tile, tx, t, scale, cut) };
    }
    shade_tile_body(img, tile, tx, t, scale, cut)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn shade_tile_avx2<T: Real>(
    img: &Image<T>,
    tile: usize,
    tx: usize,
    t: usize,
    scale: T,
    cut: T,
) -> (Vec<T>, usize) {
    shade_tile_body(img, tile, tx, t, scale, cut)
}

#[inline(always)]
fn shade_tile_body<T: Real>(img: &Image<T>, tile: usize, tx: usize, t: usize, scale: T, cut: T) -> (Vec<T>, usize) {
    // Rows padded by LANES so a lane block never needs a tail loop.
    let stride = t + LANES;
    let mut acc = vec![T::one(); t * stride];
    // Pairs per lane, summed at the end (a scalar count in the lane loop would not vectorise).
    let mut counts = [0u32; LANES];
    let (ox, oy) = ((tile % tx) * t, (tile / tx) * t);
    // Pixel coordinates as floats, worked out once (a conversion in the lane loop would not vectorise).
    let coords: Vec<T> = (0..ox.max(oy) + t + LANES).map(|v| c(v as f64)).collect();
    for &e in &img.entries[img.start[tile]..img.start[tile + 1]] {
        let poly = &img.polys[e as usize];
        let (x0, x1, y0, y1) = tile_range(poly, tile, tx, t);
        for y in y0..=y1 {
            let yt = coords[y];
            let row = &mut acc[(y - oy) * stride..(y - oy + 1) * stride];
            let mut xb = x0;
            while xb <= x1 {
                let xs: &[T; LANES] = coords[xb..xb + LANES].try_into().unwrap();
                let f = if poly.n == 3 {
                    row_transmission::<T, 3>(poly, xs, yt, scale, cut)
                } else {
                    row_transmission::<T, 4>(poly, xs, yt, scale, cut)
                };
                let live = (x1 + 1 - xb).min(LANES);
                let dst = &mut row[xb - ox..xb - ox + LANES];
                for i in 0..LANES {
                    let f = if i < live { f[i] } else { T::one() };
                    counts[i] += (f != T::one()) as u32;
                    dst[i] = dst[i] * f;
                }
                xb += LANES;
            }
        }
    }
    // Drop the padding.
    let mut out = Vec::with_capacity(t * t);
    for r in 0..t {
        out.extend_from_slice(&acc[r * stride..r * stride + t]);
    }
    (out, counts.iter().map(|&c| c as usize).sum())
}

/// Per lane and edge: the gradient of `x = delta scale d^2` pushed to the
/// edge's two ends, `-2 r (1 - t)` and `-2 r t` times the upstream weight.
type EdgeLanes<T> = [[[T; LANES]; 4]; 4];

/// Adds the gradient of one row block of polygon `poly` to `acc`: `wp[i]` is
/// the upstream weight times the transmission `G P` at pixel `xs[i]`, zero
/// where the lane is not a pixel of this tile. `dS/dx_j = P D_j`.
#[inline(always)]
fn row_gradient<T: Real, const N: usize>(
    poly: &Poly<T>,
    xs: &[T; LANES],
    y: T,
    wp: &[T; LANES],
    scale: T,
    cut: T,
    acc: &mut EdgeLanes<T>,
) {
    let two = T::one() + T::one();
    for i in 0..LANES {
        let x = xs[i];
        let mut lmax = T::neg_infinity();
        // Nearest edge over all edges (inside) and over the edges facing the pixel (outside).
        let (mut din, mut kin, mut dout, mut kout) = (T::infinity(), 0usize, T::infinity(), 0usize);
        let mut seg = [[T::zero(); 3]; 4];
        // edge_at written out: through the helper LLVM stops vectorising this loop (3x slower).
        for k in 0..N {
            let l = poly.line[k];
            let lk = l[0] * x + l[1] * y + l[2];
            lmax = lmax.max(lk);
            let a = poly.pts[k];
            let [ex, ey, inv] = poly.edge[k];
            let (ax, ay) = (x - a[0], y - a[1]);
            let t = ((ax * ex + ay * ey) * inv).max(T::zero()).min(T::one());
            let (rx, ry) = (ax - t * ex, ay - t * ey);
            let d2 = rx * rx + ry * ry;
            seg[k] = [t, rx, ry];
            let used = l[2] > T::neg_infinity();
            if used && d2 < din {
                (din, kin) = (d2, k);
            }
            if lk > T::zero() && d2 < dout {
                (dout, kout) = (d2, k);
            }
        }
        let inside = lmax <= T::zero();
        let arg = if inside { lmax * lmax * scale } else { -(dout * scale) };
        let d = T::one() / (T::one() + (-arg).exp_fast());
        let gx = if arg >= cut { wp[i] * d } else { T::zero() };
        let gd2 = if inside { gx * scale } else { -(gx * scale) };
        let best = if inside { kin } else { kout };
        // Per edge: w r and w r t; the start corner gets w r (1 - t) = w r - w r t.
        for k in 0..N {
            let [t, rx, ry] = seg[k];
            let wk = if k == best { -two * gd2 } else { T::zero() };
            let (wx, wy) = (wk * rx, wk * ry);
            acc[k][0][i] = acc[k][0][i] + wx;
            acc[k][1][i] = acc[k][1][i] + wy;
            acc[k][2][i] = acc[k][2][i] + wx * t;
            acc[k][3][i] = acc[k][3][i] + wy * t;
        }
    }
}

/// The corner gradients of every polygon binned to one tile, in bin order.
#[allow(clippy::too_many_arguments)]
fn grad_tile<T: Real>(
    img: &Image<T>,
    tile: usize,
    tx: usize,
    t: usize,
    size: (usize, usize),
    weight: &(dyn Fn(usize, usize) -> T + Sync),
    scale: T,
    cut: T,
) -> Vec<[[T; 2]; 4]> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { grad_tile_avx2(img, tile, tx, t, size, weight, scale, cut) };
    }
    grad_tile_body(img, tile, tx, t, size, weight, scale, cut)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn grad_tile_avx2<T: Real>(
    img: &Image<T>,
    tile: usize,
    tx: usize,
    t: usize,
    size: (usize, usize),
    weight: &(dyn Fn(usize, usize) -> T + Sync),
    scale: T,
    cut: T,
) -> Vec<[[T; 2]; 4]> {
    grad_tile_body(img, tile, tx, t, size, weight, scale, cut)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn grad_tile_body<T: Real>(
    img: &Image<T>,
    tile: usize,
    tx: usize,
    t: usize,
    (w, h): (usize, usize),
    weight: &(dyn Fn(usize, usize) -> T + Sync),
    scale: T,
    cut: T,
) -> Vec<[[T; 2]; 4]> {
    let stride = t + LANES;
    let (ox, oy) = ((tile % tx) * t, (tile / tx) * t);
    // G P per tile pixel, zero in the padding and outside the image.
    let mut wp = vec![T::zero(); t * stride];
    for y in oy..(oy + t).min(h) {
        for x in ox..(ox + t).min(w) {
            wp[(y - oy) * stride + (x - ox)] = weight(x, y);
        }
    }
    let coords: Vec<T> = (0..ox.max(oy) + t + LANES).map(|v| c(v as f64)).collect();
    let entries = &img.entries[img.start[tile]..img.start[tile + 1]];
    let mut out = Vec::with_capacity(entries.len());
    for &e in entries {
        let poly = &img.polys[e as usize];
        let (x0, x1, y0, y1) = tile_range(poly, tile, tx, t);
        let mut acc: EdgeLanes<T> = [[[T::zero(); LANES]; 4]; 4];
        for y in y0..=y1 {
            let row = &wp[(y - oy) * stride..(y - oy + 1) * stride];
            let mut xb = x0;
            while xb <= x1 {
                let xs: &[T; LANES] = coords[xb..xb + LANES].try_into().unwrap();
                let mut lanes: [T; LANES] = row[xb - ox..xb - ox + LANES].try_into().unwrap();
                for (i, l) in lanes.iter_mut().enumerate() {
                    if xb + i > x1 {
                        *l = T::zero();
                    }
                }
                if poly.n == 3 {
                    row_gradient::<T, 3>(poly, xs, coords[y], &lanes, scale, cut, &mut acc);
                } else {
                    row_gradient::<T, 4>(poly, xs, coords[y], &lanes, scale, cut, &mut acc);
                }
                xb += LANES;
            }
        }
        // Lanes summed in a fixed order; edge k's ends are corners k and k + 1.
        let mut g = [[T::zero(); 2]; 4];
        for k in 0..poly.n {
            let k1 = if k + 1 == poly.n { 0 } else { k + 1 };
            for i in 0..LANES {
                g[k][0] = g[k][0] + (acc[k][0][i] - acc[k][2][i]);
                g[k][1] = g[k][1] + (acc[k][1][i] - acc[k][3][i]);
                g[k1][0] = g[k1][0] + acc[k][2][i];
                g[k1][1] = g[k1][1] + acc[k][3][i];
            }
        }
        out.push(g);
    }
    out
}

/// Soft silhouettes `[batch, views, height, width]` of every mesh in every camera.
pub fn forward<T: Real>(
    mesh: MeshBatch<'_, T>,
    cameras: &[SoftCamera],
    cfg: &SoftConfig,
) -> Result<SoftState<T>, SoftError> {
    cfg.validate()?;
    let nv = mesh.checked_vertex_count()?;
    let (cams, w, h) = cams::<T>(cameras)?;
    let nk = cams.len();
    // The antialiased outline needs every polygon within a pixel of a pixel pair.
    let radius = match cfg.silhouette {
        Silhouette::SoftUnion => cfg.support_px(w.min(h)),
        Silhouette::Antialias => 1.0,
    };
    let images: Vec<Image<T>> = (0..mesh.batch * nk)
        .into_par_iter()
        .map(|m| {
            let (b, k) = (m / nk, m % nk);
            let verts = &mesh.vertices[b * nv * 3..(b + 1) * nv * 3];
            prepare(cams[k].to_camera(verts), mesh.faces, &cams[k], cfg, (w, h), radius)
        })
        .collect();
    let mut skipped = Skipped::default();
    for img in &images {
        skipped.add(&img.skipped);
    }
    if cfg.silhouette == Silhouette::Antialias {
        let per_image: Vec<(Vec<T>, Vec<super::antialias::Crossing<T>>)> =
            images.par_iter().map(|img| super::antialias::image(img, (w, h), cfg.tile)).collect();
        let pairs = per_image.iter().map(|(_, x)| x.len()).sum();
        let (silhouettes, crossings) = per_image.into_iter().unzip::<_, _, Vec<_>, Vec<_>>();
        return Ok(SoftState {
            batch: mesh.batch,
            views: nk,
            width: w,
            height: h,
            silhouettes: silhouettes.concat(),
            transmission: Vec::new(),
            skipped,
            pairs,
            images,
            crossings,
            vertices_per_mesh: nv,
        });
    }
    let t = cfg.tile;
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let cut: T = -c::<T>(cfg.cut());
    let scale: T = c::<T>((2.0 / w.min(h) as f64).powi(2) / cfg.sigma);
    // Fine pass: each (image, tile) multiplies 1 - D = 1 / (1 + e^x) over its faces, in face order.
    let tiles: Vec<(Vec<T>, usize)> = (0..images.len() * tx * ty)
        .into_par_iter()
        .map(|job| shade_tile(&images[job / (tx * ty)], job % (tx * ty), tx, t, scale, cut))
        .collect();
    let mut transmission = vec![T::one(); images.len() * w * h];
    let mut pairs = 0;
    for (job, (acc, p)) in tiles.iter().enumerate() {
        pairs += p;
        let (m, tile) = (job / (tx * ty), job % (tx * ty));
        let (ox, oy) = ((tile % tx) * t, (tile / tx) * t);
        for y in oy..(oy + t).min(h) {
            for x in ox..(ox + t).min(w) {
                transmission[(m * h + y) * w + x] = acc[(y - oy) * t + (x - ox)];
            }
        }
    }
    let silhouettes = transmission.iter().map(|&p| T::one() - p).collect();
    Ok(SoftState {
        batch: mesh.batch,
        views: nk,
        width: w,
        height: h,
        silhouettes,
        transmission,
        skipped,
        pairs,
        images,
        crossings: Vec::new(),
        vertices_per_mesh: nv,
    })
}

/// The gradient `[batch, V, 3]` of `sum(grad_out * S)` with respect to the
/// mesh-frame vertices, for the same inputs as the [`forward`] that made `state`.
pub fn backward<T: Real>(
    state: &SoftState<T>,
    cameras: &[SoftCamera],
    cfg: &SoftConfig,
    grad_out: &[T],
) -> Result<Vec<T>, SoftError> {
    let (w, h, nk, nv) = (state.width, state.height, state.views, state.vertices_per_mesh);
    if grad_out.len() != state.silhouettes.len() {
        return Err(SoftError::GradShape { got: grad_out.len(), expected: state.silhouettes.len() });
    }
    let (cams, _, _) = cams::<T>(cameras)?;
    let near: T = c(cfg.near);
    if cfg.silhouette == Silhouette::Antialias {
        let per_image: Vec<Vec<T>> = (0..state.images.len())
            .into_par_iter()
            .map(|m| {
                let img = &state.images[m];
                let at = m * w * h;
                let gpoly = super::antialias::corner_gradients(
                    img,
                    &state.crossings[m],
                    &state.silhouettes[at..at + w * h],
                    &grad_out[at..at + w * h],
                );
                chain_to_mesh(img, &gpoly, &cams[m % nk], near, nv)
            })
            .collect();
        return Ok(sum_per_mesh(&per_image, state.batch, nk, nv));
    }
    let t = cfg.tile;
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let cut: T = -c::<T>(cfg.cut());
    let scale: T = c::<T>((2.0 / w.min(h) as f64).powi(2) / cfg.sigma);
    // Per (image, tile): the screen-space gradient of every binned polygon's corners.
    let tiles: Vec<Vec<[[T; 2]; 4]>> = (0..state.images.len() * tx * ty)
        .into_par_iter()
        .map(|job| {
            let (m, tile) = (job / (tx * ty), job % (tx * ty));
            let weight = |x: usize, y: usize| {
                let pix = (m * h + y) * w + x;
                grad_out[pix] * state.transmission[pix]
            };
            grad_tile(&state.images[m], tile, tx, t, (w, h), &weight, scale, cut)
        })
        .collect();
    // Per image: reduce the tiles in tile order, then chain through projection and clipping.
    let per_image: Vec<Vec<T>> = (0..state.images.len())
        .into_par_iter()
        .map(|m| {
            let img = &state.images[m];
            let cam = &cams[m % nk];
            let mut gpoly = vec![[[T::zero(); 2]; 4]; img.polys.len()];
            for tile in 0..tx * ty {
                let entries = &img.entries[img.start[tile]..img.start[tile + 1]];
                for (&e, g) in entries.iter().zip(&tiles[m * tx * ty + tile]) {
                    for k in 0..4 {
                        for d in 0..2 {
                            gpoly[e as usize][k][d] = gpoly[e as usize][k][d] + g[k][d];
                        }
                    }
                }
            }
            chain_to_mesh(img, &gpoly, cam, c(cfg.near), nv)
        })
        .collect();
    Ok(sum_per_mesh(&per_image, state.batch, nk, nv))
}

/// The per-image mesh-frame gradients summed per mesh, in image order.
fn sum_per_mesh<T: Float>(per_image: &[Vec<T>], batch: usize, nk: usize, nv: usize) -> Vec<T> {
    let mut grad = vec![T::zero(); batch * nv * 3];
    for (m, g) in per_image.iter().enumerate() {
        let b = m / nk;
        for (o, &v) in grad[b * nv * 3..(b + 1) * nv * 3].iter_mut().zip(g) {
            *o = *o + v;
        }
    }
    grad
}

/// Screen-space gradients of every polygon's corners (`gpoly`, pixels) back
/// through the projection and the near-plane clipping to the mesh frame.
fn chain_to_mesh<T: Float>(img: &Image<T>, gpoly: &[[[T; 2]; 4]], cam: &Cam<T>, near: T, nv: usize) -> Vec<T> {
    let mut gcam = vec![[T::zero(); 3]; nv];
    for (poly, g) in img.polys.iter().zip(gpoly) {
        for k in 0..poly.n {
            let [gu, gv] = g[k];
            if gu == T::zero() && gv == T::zero() {
                continue;
            }
            let p = match poly.src[k] {
                Source::Vertex(i) => img.cam_verts[i as usize],
                Source::Clip { a, b, t } => {
                    let (ca, cb) = (img.cam_verts[a as usize], img.cam_verts[b as usize]);
                    [0, 1, 2].map(|d| ca[d] + t * (cb[d] - ca[d]))
                }
            };
            let inv = T::one() / (-p[2]);
            let gp = [gu * cam.fx * inv, -gv * cam.fy * inv, (gu * cam.fx * p[0] - gv * cam.fy * p[1]) * inv * inv];
            match poly.src[k] {
                Source::Vertex(i) => {
                    for d in 0..3 {
                        gcam[i as usize][d] = gcam[i as usize][d] + gp[d];
                    }
                }
                Source::Clip { a, b, t } => {
                    // c = c_a + t (c_b - c_a), t = (w_a - near) / (w_a - w_b), w = -c_z.
                    let (ca, cb) = (img.cam_verts[a as usize], img.cam_verts[b as usize]);
                    let (wa, wb) = (-ca[2], -cb[2]);
                    let dot = (0..3).fold(T::zero(), |s, d| s + gp[d] * (cb[d] - ca[d]));
                    let den = (wa - wb) * (wa - wb);
                    let dt_dwa = (near - wb) / den;
                    let dt_dwb = (wa - near) / den;
                    for d in 0..3 {
                        gcam[a as usize][d] = gcam[a as usize][d] + (T::one() - t) * gp[d];
                        gcam[b as usize][d] = gcam[b as usize][d] + t * gp[d];
                    }
                    gcam[a as usize][2] = gcam[a as usize][2] - dot * dt_dwa;
                    gcam[b as usize][2] = gcam[b as usize][2] - dot * dt_dwb;
                }
            }
        }
    }
    cam.to_mesh(&gcam)
}
