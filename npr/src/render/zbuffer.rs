//! The visibility buffer of a predicted mesh: per pixel centre the nearest
//! face and its perspective-correct barycentrics, with the dataset's
//! conventions (a ray through each pixel centre, faces of either winding,
//! edges included: the same hits as the ray-cast `normal.png` and
//! `depth.png`), and the gradient of the barycentrics with respect to the
//! vertices. Which face a pixel sees is not differentiated.
//!
//! Barycentrics come from the pixel ray `d` and the camera-space corners:
//! `a_0 = d . (c_1 x c_2)`, `a_1 = d . (c_2 x c_0)`, `a_2 = d . (c_0 x c_1)`,
//! `lambda_i = a_i / sum(a)` (signed volumes with the eye: exact in 3D, so
//! perspective-correct by construction).

use super::camera::{Cam, PixelCamera};
use super::kernel::{KernelError, MeshBatch};
use num_traits::Float;
use rayon::prelude::*;

/// The face seen through each pixel (`NONE` for background) and its barycentrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragments<T> {
    pub batch: usize,
    pub width: usize,
    pub height: usize,
    /// `[batch, height, width]`.
    pub face: Vec<u32>,
    /// `[batch, height, width, 3]`, zero on background.
    pub bary: Vec<T>,
    /// `[batch, height, width]`: camera-space depth along -z, zero on background.
    pub depth: Vec<T>,
    /// Faces left out because a vertex is NaN or infinite, summed over the batch.
    pub non_finite: usize,
}

impl<T> Fragments<T> {
    pub const NONE: u32 = u32::MAX;
}

#[inline]
fn cross<T: Float>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline]
fn dot<T: Float>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn c<T: Float>(x: f64) -> T {
    T::from(x).unwrap()
}

/// The camera-space direction of the ray through pixel centre (column x, row y).
#[inline]
fn ray<T: Float>(k: &Cam<T>, x: usize, y: usize) -> [T; 3] {
    [(c::<T>(x as f64) - k.cx) / k.fx, -(c::<T>(y as f64) - k.cy) / k.fy, -T::one()]
}

/// `a_i` of the pixel ray against the corners (see the module comment).
#[inline]
fn volumes<T: Float>(d: [T; 3], cv: &[[T; 3]; 3]) -> [T; 3] {
    [dot(d, cross(cv[1], cv[2])), dot(d, cross(cv[2], cv[0])), dot(d, cross(cv[0], cv[1]))]
}

/// Whether the face's plane passes through the eye (or the face has no
/// area): every ray then misses it or lies in it, and the barycentrics of
/// the ray are undefined.
#[inline]
fn edge_on<T: Float>(p: &[[T; 3]; 3]) -> bool {
    let e1 = [0, 1, 2].map(|d| p[1][d] - p[0][d]);
    let e2 = [0, 1, 2].map(|d| p[2][d] - p[0][d]);
    let n = cross(e1, e2);
    let nn = dot(n, n).sqrt();
    let reach = dot(p[0], p[0]).sqrt().max(dot(p[1], p[1]).sqrt()).max(dot(p[2], p[2]).sqrt());
    !(dot(n, p[0]).abs() > c::<T>(1e-9) * nn * reach)
}

/// Perspective-correct barycentrics `[batch, height, width, 3]` of the
/// given face per pixel (`u32::MAX`: background, zeros), without any
/// inside test: the function [`bary_backward`] differentiates.
pub fn barycentrics<T: Float + Send + Sync>(
    mesh: MeshBatch<'_, T>,
    camera: &PixelCamera,
    face: &[u32],
) -> Result<Vec<T>, KernelError> {
    let nv = mesh.checked_vertex_count()?;
    let k = Cam::<T>::new(camera, 0)?;
    let (w, h) = (camera.width, camera.height);
    if face.len() != mesh.batch * w * h {
        return Err(KernelError::GradShape { got: face.len(), expected: mesh.batch * w * h });
    }
    let per: Vec<Vec<T>> = (0..mesh.batch)
        .into_par_iter()
        .map(|b| {
            let cv = k.to_camera(&mesh.vertices[b * nv * 3..(b + 1) * nv * 3]);
            let mut out = vec![T::zero(); w * h * 3];
            for pix in 0..w * h {
                let f = face[b * w * h + pix];
                if f == u32::MAX {
                    continue;
                }
                let Some(idx) = mesh.faces.get(f as usize) else { continue };
                let p = idx.map(|i| cv[i as usize]);
                let a = volumes(ray(&k, pix % w, pix / w), &p);
                let s = a[0] + a[1] + a[2];
                if s != T::zero() {
                    for d in 0..3 {
                        out[pix * 3 + d] = a[d] / s;
                    }
                }
            }
            out
        })
        .collect();
    Ok(per.concat())
}

/// Nearest face per pixel for each mesh of the batch, seen by `camera`;
/// hits nearer than `near` do not count. Ties go to the lower face index.
pub fn rasterize<T: Float + Send + Sync>(
    mesh: MeshBatch<'_, T>,
    camera: &PixelCamera,
    near: f64,
) -> Result<Fragments<T>, KernelError> {
    let nv = mesh.checked_vertex_count()?;
    let k = Cam::<T>::new(camera, 0)?;
    let (w, h) = (camera.width, camera.height);
    let near_t: T = c(near);
    let per: Vec<(Vec<u32>, Vec<T>, Vec<T>, usize)> = (0..mesh.batch)
        .into_par_iter()
        .map(|b| {
            let cv = k.to_camera(&mesh.vertices[b * nv * 3..(b + 1) * nv * 3]);
            let mut face = vec![u32::MAX; w * h];
            let mut zbuf = vec![T::infinity(); w * h];
            let mut bary = vec![T::zero(); w * h * 3];
            let mut non_finite = 0;
            for (f, idx) in mesh.faces.iter().enumerate() {
                let p = idx.map(|i| cv[i as usize]);
                if p.iter().flatten().any(|x| !x.is_finite()) {
                    non_finite += 1;
                    continue;
                }
                let depth = p.map(|q| -q[2]);
                if depth.iter().all(|&d| d <= near_t) || edge_on(&p) {
                    continue;
                }
                // Pixel box: the projected corners when all are in front, else the whole image.
                let (mut x0, mut x1, mut y0, mut y1) = (0usize, w - 1, 0usize, h - 1);
                if depth.iter().all(|&d| d > near_t) {
                    let uv = p.map(|q| [k.cx + k.fx * q[0] / -q[2], k.cy - k.fy * q[1] / -q[2]]);
                    let lo = |a: T, b: T, c: T| a.min(b).min(c).ceil().max(T::zero());
                    let hi = |a: T, b: T, c: T, n: usize| a.max(b).max(c).floor().min(self::c((n - 1) as f64));
                    let (bx0, bx1) = (lo(uv[0][0], uv[1][0], uv[2][0]), hi(uv[0][0], uv[1][0], uv[2][0], w));
                    let (by0, by1) = (lo(uv[0][1], uv[1][1], uv[2][1]), hi(uv[0][1], uv[1][1], uv[2][1], h));
                    if !(bx0 <= bx1 && by0 <= by1) {
                        continue;
                    }
                    (x0, x1, y0, y1) = (
                        bx0.to_usize().unwrap(),
                        bx1.to_usize().unwrap(),
                        by0.to_usize().unwrap(),
                        by1.to_usize().unwrap(),
                    );
                }
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let a = volumes(ray(&k, x, y), &p);
                        let s = a[0] + a[1] + a[2];
                        if s == T::zero() || a.iter().any(|&ai| ai * s < T::zero()) {
                            continue;
                        }
                        let l = a.map(|ai| ai / s);
                        let z = l[0] * depth[0] + l[1] * depth[1] + l[2] * depth[2];
                        let pix = y * w + x;
                        if z > near_t && z < zbuf[pix] {
                            zbuf[pix] = z;
                            face[pix] = f as u32;
                            bary[pix * 3..pix * 3 + 3].copy_from_slice(&l);
                        }
                    }
                }
            }
            let depth = zbuf.into_iter().map(|z| if z.is_finite() { z } else { T::zero() }).collect();
            (face, bary, depth, non_finite)
        })
        .collect();
    let mut out =
        Fragments { batch: mesh.batch, width: w, height: h, face: vec![], bary: vec![], depth: vec![], non_finite: 0 };
    for (f, b, d, n) in per {
        out.face.extend(f);
        out.bary.extend(b);
        out.depth.extend(d);
        out.non_finite += n;
    }
    Ok(out)
}

/// The gradient `[batch, V, 3]` of `sum(grad_bary * bary)` with respect to
/// the mesh-frame vertices, for the faces `face` (`[batch, height, width]`,
/// from [`rasterize`], held fixed) of [`barycentrics`].
pub fn bary_backward<T: Float + Send + Sync>(
    mesh: MeshBatch<'_, T>,
    camera: &PixelCamera,
    face: &[u32],
    grad_bary: &[T],
) -> Result<Vec<T>, KernelError> {
    let nv = mesh.checked_vertex_count()?;
    let k = Cam::<T>::new(camera, 0)?;
    let (w, h) = (camera.width, camera.height);
    if face.len() != mesh.batch * w * h || grad_bary.len() != face.len() * 3 {
        return Err(KernelError::GradShape { got: grad_bary.len(), expected: mesh.batch * w * h * 3 });
    }
    let per: Vec<Vec<T>> = (0..mesh.batch)
        .into_par_iter()
        .map(|b| {
            let cv = k.to_camera(&mesh.vertices[b * nv * 3..(b + 1) * nv * 3]);
            let mut g = vec![[T::zero(); 3]; nv];
            for pix in 0..w * h {
                let f = face[b * w * h + pix];
                if f == u32::MAX {
                    continue;
                }
                let gl = &grad_bary[(b * w * h + pix) * 3..(b * w * h + pix) * 3 + 3];
                if gl.iter().all(|&v| v == T::zero()) {
                    continue;
                }
                let Some(&idx) = mesh.faces.get(f as usize) else { continue };
                let p = idx.map(|i| cv[i as usize]);
                let d = ray(&k, pix % w, pix / w);
                let a = volumes(d, &p);
                let s = a[0] + a[1] + a[2];
                if s == T::zero() || p.iter().flatten().any(|x| !x.is_finite()) {
                    continue;
                }
                let l = a.map(|ai| ai / s);
                // d lambda_i / d a_m = (delta_im - lambda_i) / s.
                let mean = gl[0] * l[0] + gl[1] * l[1] + gl[2] * l[2];
                let ga = [0, 1, 2].map(|m| (gl[m] - mean) / s);
                // a_0 = d.(c1 x c2): d/dc1 = c2 x d, d/dc2 = d x c1; cyclically for a_1, a_2.
                let terms = [
                    (1, cross(p[2], d), 0),
                    (2, cross(d, p[1]), 0),
                    (2, cross(p[0], d), 1),
                    (0, cross(d, p[2]), 1),
                    (0, cross(p[1], d), 2),
                    (1, cross(d, p[0]), 2),
                ];
                for (corner, v, m) in terms {
                    let gi = &mut g[idx[corner] as usize];
                    for dim in 0..3 {
                        gi[dim] = gi[dim] + ga[m] * v[dim];
                    }
                }
            }
            k.to_mesh(&g)
        })
        .collect();
    Ok(per.concat())
}
