//! The backward pass of the soft silhouette: the screen-space gradient of
//! every polygon's corners, chained through the projection and the
//! near-plane clipping to the mesh frame.

use super::super::antialias;
use super::super::binning::{tile_range, Image, Poly, Source};
use super::super::camera::{cams, Cam, PixelCamera};
use super::super::kernel::{c, KernelError, Real, SilhouetteConfig, SilhouetteKind, LANES};
use super::SilhouetteState;
use num_traits::Float;
use rayon::prelude::*;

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

/// The gradient `[batch, V, 3]` of `sum(grad_out * S)` with respect to the
/// mesh-frame vertices, for the same inputs as the [`forward`] that made `state`.
pub fn backward<T: Real>(
    state: &SilhouetteState<T>,
    cameras: &[PixelCamera],
    cfg: &SilhouetteConfig,
    grad_out: &[T],
) -> Result<Vec<T>, KernelError> {
    let (w, h, nk, nv) = (state.width, state.height, state.views, state.vertices_per_mesh);
    if grad_out.len() != state.silhouettes.len() {
        return Err(KernelError::GradShape { got: grad_out.len(), expected: state.silhouettes.len() });
    }
    let (cams, _, _) = cams::<T>(cameras)?;
    let near: T = c(cfg.near);
    if cfg.silhouette == SilhouetteKind::Antialias {
        let per_image: Vec<Vec<T>> = (0..state.images.len())
            .into_par_iter()
            .map(|m| {
                let img = &state.images[m];
                let at = m * w * h;
                let gpoly = antialias::corner_gradients(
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
