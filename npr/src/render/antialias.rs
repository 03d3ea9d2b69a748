//! Hard silhouettes with analytic antialiasing of the outline (Laine et
//! al. 2020, "Modular Primitives for High-Performance Differentiable
//! Rendering", the antialiasing operation), the silhouette the mesh
//! generator is trained through (DESIGN.md section 6: measure the
//! geometry, not the blur).
//!
//! A pixel is 1 where its centre lies in a face (edges included, after the
//! near-plane clip), as in the hard renders of the dataset. For every pair
//! of horizontally or vertically adjacent pixels with one covered (`p`) and
//! one not (`q`), the covered run of the segment `p -> q` ends where the
//! outline crosses it, at `alpha` in `[0, 1)` (the union of the faces along
//! the segment, so many small faces and the front and back of a closed mesh
//! count once). The pixel on whose side the crossing lies takes its box
//! coverage along that axis: `S += alpha - 0.5` (for `p` when
//! `alpha < 0.5`, which lowers it below 1; otherwise for `q`, which raises
//! it above 0). The value is clamped to `[0, 1]`. Over the offsets of an
//! edge, `alpha` is uniform, so the adjustments average to zero: a fit to
//! hard target silhouettes has no size bias, which SoftRas' union has.
//! `d alpha` moves the edge that ends the run: the gradient reaches the
//! outline's vertices only. Where a crossing switches to another pixel pair
//! the value is continuous; corners where two adjustments meet are not,
//! as in the paper.

use super::binning::Image;
use super::kernel::Real;
use num_traits::Float;

/// The widest gap between two faces' intervals, in pixels, that still joins
/// them into one covered run (rounding at shared edges; far below what a
/// pixel can show).
const JOIN: f64 = 1e-3;

/// One antialiased pixel pair: the covered pixel centre `from`, the unit
/// step `dir` to its uncovered neighbour, where the covered run ends
/// (`alpha`, polygon `poly`, its edge `edge`), and the pixel adjusted.
#[derive(Debug, Clone, Copy)]
pub struct Crossing<T> {
    pixel: u32,
    poly: u32,
    edge: u8,
    from: [T; 2],
    dir: [T; 2],
}

/// The antialiased silhouette of one binned image (`w * h`, row-major) and
/// its crossings, in pixel-pair order (rows of horizontal pairs, then rows
/// of vertical pairs).
pub(crate) fn image<T: Real>(img: &Image<T>, (w, h): (usize, usize), t: usize) -> (Vec<T>, Vec<Crossing<T>>) {
    let tx = w.div_ceil(t);
    let covered = coverage(img, (w, h), t);
    let mut value: Vec<T> = covered.iter().map(|&c| if c { T::one() } else { T::zero() }).collect();
    let mut crossings = Vec::new();
    let mut runs = Vec::new();
    let pairs = (0..h).flat_map(|y| (0..w.saturating_sub(1)).map(move |x| (y * w + x, y * w + x + 1, 0)));
    let vertical = (0..h.saturating_sub(1)).flat_map(|y| (0..w).map(move |x| (y * w + x, (y + 1) * w + x, 1)));
    for (a, b, axis) in pairs.chain(vertical) {
        if covered[a] == covered[b] {
            continue;
        }
        let (p, q) = if covered[a] { (a, b) } else { (b, a) };
        let from = [c::<T>((p % w) as f64), c::<T>((p / w) as f64)];
        let step = if p < q { T::one() } else { -T::one() };
        let dir = if axis == 0 { [step, T::zero()] } else { [T::zero(), step] };
        let tile = (p / w / t) * tx + (p % w) / t;
        let Some((alpha, poly, edge)) = run_end(img, img.tile_entries(tile), (p % w, p / w), from, dir, &mut runs)
        else {
            continue;
        };
        let half = c::<T>(0.5);
        let pixel = if alpha < half { p } else { q };
        value[pixel] = value[pixel] + (alpha - half);
        crossings.push(Crossing { pixel: pixel as u32, poly, edge, from, dir });
    }
    for v in &mut value {
        *v = v.max(T::zero()).min(T::one());
    }
    (value, crossings)
}

/// Whether each pixel centre lies in a polygon (edges included).
fn coverage<T: Real>(img: &Image<T>, (w, h): (usize, usize), t: usize) -> Vec<bool> {
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let mut covered = vec![false; w * h];
    for tile in 0..tx * ty {
        for &e in img.tile_entries(tile) {
            let poly = &img.polys[e as usize];
            let (x0, x1, y0, y1) = img.range_in_tile(poly, tile, tx, t);
            for y in y0..=y1 {
                let yf = c::<T>(y as f64);
                for x in x0..=x1 {
                    if !covered[y * w + x] && inside(poly.line, poly.n, c(x as f64), yf) {
                        covered[y * w + x] = true;
                    }
                }
            }
        }
    }
    covered
}

#[inline]
fn inside<T: Float>(line: [[T; 3]; 4], n: usize, x: T, y: T) -> bool {
    (0..n).all(|k| line[k][0] * x + line[k][1] * y + line[k][2] <= T::zero())
}

/// Where the covered run of `from + s dir` (the centre of pixel `(px, py)`),
/// `s >= 0`, through the union of the polygons `entries` ends: `(alpha, polygon, edge)` with `alpha < 1`,
/// or `None` when the segment to the neighbour is covered throughout.
fn run_end<T: Real>(
    img: &Image<T>,
    entries: &[u32],
    (px, py): (usize, usize),
    from: [T; 2],
    dir: [T; 2],
    runs: &mut Vec<(T, T, u32, u8)>,
) -> Option<(T, u32, u8)> {
    runs.clear();
    for &e in entries {
        let poly = &img.polys[e as usize];
        // A polygon that meets the segment has pixel `p` in its box (binned a pixel wide).
        let b = poly.bbox;
        if px < b[0] || px > b[1] || py < b[2] || py > b[3] {
            continue;
        }
        // Cyrus-Beck: the parameter interval of the line inside the convex polygon.
        let (mut s_in, mut s_out, mut out_edge) = (T::neg_infinity(), T::infinity(), 0u8);
        let mut hit = true;
        for k in 0..poly.n {
            let l = poly.line[k];
            if l[2] == T::neg_infinity() {
                continue;
            }
            let at = l[0] * from[0] + l[1] * from[1] + l[2];
            let rate = l[0] * dir[0] + l[1] * dir[1];
            if rate == T::zero() {
                if at > T::zero() {
                    hit = false;
                    break;
                }
            } else {
                let s = -at / rate;
                if rate < T::zero() {
                    s_in = s_in.max(s);
                } else if s < s_out {
                    (s_out, out_edge) = (s, k as u8);
                }
            }
        }
        if hit && s_in <= s_out && s_out >= T::zero() && s_in <= T::one() && s_out.is_finite() {
            runs.push((s_in, s_out, e, out_edge));
        }
    }
    // The run from s = 0: merge the intervals in order of their start (ties in face order).
    // Faces that share an edge meet there only up to rounding, so a gap of up to
    // `JOIN` pixels does not end the run (without it, the run through a fan of thin
    // faces stopped at a shared edge: the mass of a 200-gon came out 3% short).
    runs.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
    let join = c::<T>(JOIN);
    let mut end: Option<(T, u32, u8)> = None;
    for &(s_in, s_out, poly, edge) in runs.iter() {
        let reach = end.map_or(T::zero(), |e| e.0);
        if s_in > reach + join {
            break;
        }
        if end.is_none() || s_out > reach {
            end = Some((s_out, poly, edge));
        }
    }
    end.filter(|e| e.0 < T::one())
}

/// The screen-space gradient of `sum(grad_out * S)` at every polygon's
/// corners (pixels), for one image of the forward that gave `value`.
pub(crate) fn corner_gradients<T: Real>(
    img: &Image<T>,
    crossings: &[Crossing<T>],
    value: &[T],
    grad_out: &[T],
) -> Vec<[[T; 2]; 4]> {
    let mut g = vec![[[T::zero(); 2]; 4]; img.polys.len()];
    for x in crossings {
        let pix = x.pixel as usize;
        let v = value[pix];
        // A pixel clamped to 0 or 1 (several adjustments at a corner) has no gradient.
        if v <= T::zero() || v >= T::one() || grad_out[pix] == T::zero() {
            continue;
        }
        let gw = grad_out[pix];
        let poly = &img.polys[x.poly as usize];
        let k = x.edge as usize;
        let k1 = if k + 1 == poly.n { 0 } else { k + 1 };
        let (a, b, p, u) = (poly.pts[k], poly.pts[k1], x.from, x.dir);
        // alpha = -N / D with N = cross(b - a, p - a), D = cross(b - a, u).
        let e = [b[0] - a[0], b[1] - a[1]];
        let n = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0]);
        let d = e[0] * u[1] - e[1] * u[0];
        let dn_da = [b[1] - p[1], p[0] - b[0]];
        let dn_db = [p[1] - a[1], a[0] - p[0]];
        let dd_da = [-u[1], u[0]];
        let dd_db = [u[1], -u[0]];
        for j in 0..2 {
            let da = -dn_da[j] / d + n * dd_da[j] / (d * d);
            let db = -dn_db[j] / d + n * dd_db[j] / (d * d);
            g[x.poly as usize][k][j] = g[x.poly as usize][k][j] + gw * da;
            g[x.poly as usize][k1][j] = g[x.poly as usize][k1][j] + gw * db;
        }
    }
    g
}

#[inline]
fn c<T: Float>(x: f64) -> T {
    T::from(x).unwrap()
}
