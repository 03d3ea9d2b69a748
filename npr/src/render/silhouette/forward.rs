//! The forward pass of the soft silhouette: the antialiased outline, or
//! the union's transmission `prod (1 - D)` tile by tile.

use super::super::antialias;
use super::super::binning::{prepare, tile_range, Image, Poly, Skipped};
use super::super::camera::{cams, PixelCamera};
use super::super::kernel::{c, KernelError, MeshBatch, Real, SilhouetteConfig, SilhouetteKind, LANES};
use super::SilhouetteState;
use rayon::prelude::*;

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

/// Soft silhouettes `[batch, views, height, width]` of every mesh in every camera.
pub fn forward<T: Real>(
    mesh: MeshBatch<'_, T>,
    cameras: &[PixelCamera],
    cfg: &SilhouetteConfig,
) -> Result<SilhouetteState<T>, KernelError> {
    cfg.validate()?;
    let nv = mesh.checked_vertex_count()?;
    let (cams, w, h) = cams::<T>(cameras)?;
    let nk = cams.len();
    // The antialiased outline needs every polygon within a pixel of a pixel pair.
    let radius = match cfg.silhouette {
        SilhouetteKind::SoftUnion => cfg.support_px(w.min(h)),
        SilhouetteKind::Antialias => 1.0,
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
    if cfg.silhouette == SilhouetteKind::Antialias {
        let per_image: Vec<(Vec<T>, Vec<antialias::Crossing<T>>)> =
            images.par_iter().map(|img| antialias::image(img, (w, h), cfg.tile)).collect();
        let pairs = per_image.iter().map(|(_, x)| x.len()).sum();
        let (silhouettes, crossings) = per_image.into_iter().unzip::<_, _, Vec<_>, Vec<_>>();
        return Ok(SilhouetteState {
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
    Ok(SilhouetteState {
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
