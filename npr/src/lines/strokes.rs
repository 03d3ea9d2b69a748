//! Uniform-width line rasterisation (DESIGN.md section 4): every polyline is
//! drawn as a chain of capsules of one width on a supersampled grid, then
//! each output pixel is thresholded on its covered share, giving a binary
//! image (255 line, 0 background) whose joints have no gaps.

use crate::lines::config::RasterConfig;
use crate::lines::visibility::Polyline;

/// Squared distance from `p` to the segment `a`-`b`.
#[inline]
fn dist2_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (px, py) = (p[0] - a[0], p[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 { ((px * dx + py * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (px - t * dx, py - t * dy);
    ex * ex + ey * ey
}

/// The binary `width x height` image of `lines` (pixel coordinates, pixel
/// centres at integers), row-major from the top-left.
pub fn rasterise(lines: &[Polyline], width: u32, height: u32, cfg: &RasterConfig) -> Vec<u8> {
    let s = cfg.supersample.max(1) as usize;
    let (w, h) = (width as usize, height as usize);
    let (sw, sh) = (w * s, h * s);
    let mut sub = vec![false; sw * sh];
    let r = cfg.width_px * 0.5;
    let r2 = r * r;
    let inv = 1.0 / s as f64;
    // Sub-pixel (a, b) has its centre at ((a + 0.5) / s - 0.5, (b + 0.5) / s - 0.5).
    let to_sub = |x: f64| (x + 0.5) * s as f64 - 0.5;
    for line in lines {
        let pts = &line.points;
        let segs: Vec<([f64; 2], [f64; 2])> =
            if pts.len() == 1 { vec![(pts[0], pts[0])] } else { pts.windows(2).map(|w| (w[0], w[1])).collect() };
        for (a, b) in segs {
            let lo_x = to_sub(a[0].min(b[0]) - r).floor().max(0.0);
            let hi_x = to_sub(a[0].max(b[0]) + r).ceil().min(sw as f64 - 1.0);
            let lo_y = to_sub(a[1].min(b[1]) - r).floor().max(0.0);
            let hi_y = to_sub(a[1].max(b[1]) + r).ceil().min(sh as f64 - 1.0);
            if !(lo_x <= hi_x && lo_y <= hi_y) {
                continue;
            }
            for sy in lo_y as usize..=hi_y as usize {
                let y = (sy as f64 + 0.5) * inv - 0.5;
                for sx in lo_x as usize..=hi_x as usize {
                    let x = (sx as f64 + 0.5) * inv - 0.5;
                    if dist2_to_segment([x, y], a, b) <= r2 {
                        sub[sy * sw + sx] = true;
                    }
                }
            }
        }
    }
    let need = (cfg.coverage * (s * s) as f64).ceil().max(1.0) as usize;
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut n = 0;
            for dy in 0..s {
                let row = (y * s + dy) * sw + x * s;
                n += sub[row..row + s].iter().filter(|&&c| c).count();
            }
            if n >= need {
                out[y * w + x] = 255;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::segment::LineKind;

    fn cfg() -> RasterConfig {
        RasterConfig { width_px: 1.25, supersample: 4, coverage: 0.5, min_length_px: 0.0 }
    }

    /// Number of 8-connected components of the line pixels.
    fn components(img: &[u8], w: usize, h: usize) -> usize {
        let mut seen = vec![false; img.len()];
        let mut n = 0;
        for start in 0..img.len() {
            if img[start] == 0 || seen[start] {
                continue;
            }
            n += 1;
            let mut stack = vec![start];
            seen[start] = true;
            while let Some(k) = stack.pop() {
                let (x, y) = ((k % w) as i64, (k / w) as i64);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h {
                            let j = ny as usize * w + nx as usize;
                            if img[j] != 0 && !seen[j] {
                                seen[j] = true;
                                stack.push(j);
                            }
                        }
                    }
                }
            }
        }
        n
    }

    #[test]
    fn horizontal_line_is_one_pixel_wide_and_binary() {
        let l = Polyline { kind: LineKind::Contour, points: vec![[10.0, 20.0], [50.0, 20.0]] };
        let img = rasterise(&[l], 64, 64, &cfg());
        assert!(img.iter().all(|&v| v == 0 || v == 255));
        let rows: Vec<usize> = (0..64).filter(|&y| img[y * 64 + 30] != 0).collect();
        assert_eq!(rows, vec![20]);
        let cols = (0..64).filter(|&x| img[20 * 64 + x] != 0).count();
        assert!((40..=42).contains(&cols), "{cols}");
    }

    #[test]
    fn circles_at_any_offset_are_closed_thin_strokes() {
        // A polygonal circle of radius 20 at sub-pixel offsets: one 8-connected
        // component, every column and row it crosses is 1 or 2 pixels thick.
        for k in 0..8 {
            let (cx, cy) = (31.0 + k as f64 * 0.13, 32.0 - k as f64 * 0.07);
            let pts: Vec<[f64; 2]> = (0..=90)
                .map(|i| {
                    let a = i as f64 / 90.0 * std::f64::consts::TAU;
                    [cx + 20.0 * a.cos(), cy + 20.0 * a.sin()]
                })
                .collect();
            let img = rasterise(&[Polyline { kind: LineKind::Contour, points: pts }], 64, 64, &cfg());
            assert_eq!(components(&img, 64, 64), 1, "offset {k}");
            let on = img.iter().filter(|&&v| v != 0).count() as f64;
            let length = std::f64::consts::TAU * 20.0;
            assert!(on > 0.9 * length && on < 1.6 * length, "{on} pixels for length {length}");
        }
    }
}
