//! Step 2, binarisation: Otsu's threshold with the paper's side found from
//! the border, into a [`Binary`] image, and the strokes' width.

use super::config::SketchConfig;
use super::error::SketchErrorKind;
use image::{GrayImage, Luma};
use imageproc::contrast::otsu_level;
use imageproc::distance_transform::euclidean_squared_distance_transform;

/// A binarised input: `true` on strokes (or inside, for a mask).
pub(super) struct Binary {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) on: Vec<bool>,
    pub(super) dark_on_light: bool,
}

impl Binary {
    pub(super) fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.on[y as usize * self.width + x as usize]
    }

    /// Positions of the edges between set and unset pixels: along x
    /// (within rows) and along y (within columns), in input pixels; at most
    /// about 20 000 of each, evenly taken.
    pub(super) fn edges(&self) -> (Vec<f64>, Vec<f64>) {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for y in 0..self.height {
            for x in 0..self.width {
                let on = self.on[y * self.width + x];
                if x > 0 && on != self.on[y * self.width + x - 1] {
                    xs.push(x as f64 - 0.5);
                }
                if y > 0 && on != self.on[(y - 1) * self.width + x] {
                    ys.push(y as f64 - 0.5);
                }
            }
        }
        let thin = |v: Vec<f64>| {
            let step = v.len().div_ceil(20_000).max(1);
            v.into_iter().step_by(step).collect::<Vec<_>>()
        };
        (thin(xs), thin(ys))
    }

    /// Inclusive bounding box (x0, y0, x1, y1) of the set pixels.
    pub(super) fn bbox(&self) -> Option<(usize, usize, usize, usize)> {
        let mut b: Option<(usize, usize, usize, usize)> = None;
        for y in 0..self.height {
            for x in 0..self.width {
                if self.on[y * self.width + x] {
                    b = Some(match b {
                        None => (x, y, x, y),
                        Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
                    });
                }
            }
        }
        b
    }
}

/// Otsu's threshold; the side with most border pixels is the paper.
pub(super) fn binarise(grey: &GrayImage, cfg: &SketchConfig) -> Result<Binary, SketchErrorKind> {
    let (lo, hi) = grey.pixels().fold((255u8, 0u8), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
    let contrast = hi.saturating_sub(lo);
    if contrast < cfg.min_contrast {
        return Err(SketchErrorKind::Uniform { contrast });
    }
    let t = otsu_level(grey);
    let (w, h) = grey.dimensions();
    let (mut light, mut n) = (0usize, 0usize);
    for (x, y, p) in grey.enumerate_pixels() {
        if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
            n += 1;
            if p[0] > t {
                light += 1;
            }
        }
    }
    let dark_on_light = 2 * light >= n;
    let on: Vec<bool> = grey.pixels().map(|p| (p[0] > t) != dark_on_light).collect();
    if !on.iter().any(|&b| b) {
        return Err(SketchErrorKind::Empty);
    }
    Ok(Binary { width: w as usize, height: h as usize, on, dark_on_light })
}

/// Stroke width in input pixels: `2 d - 1` for `d` the median, over the
/// strokes' ridge pixels (local maxima), of the distance to the paper.
pub(super) fn stroke_width(b: &Binary) -> f64 {
    let paper = GrayImage::from_fn(b.width as u32, b.height as u32, |x, y| {
        Luma([if b.on[y as usize * b.width + x as usize] { 0 } else { 255 }])
    });
    let d2 = euclidean_squared_distance_transform(&paper);
    let at = |x: i64, y: i64| {
        if x < 0 || y < 0 || x as usize >= b.width || y as usize >= b.height {
            0.0
        } else {
            d2.get_pixel(x as u32, y as u32)[0]
        }
    };
    let mut ridge = Vec::new();
    for y in 0..b.height as i64 {
        for x in 0..b.width as i64 {
            if !b.get(x, y) {
                continue;
            }
            let v = at(x, y);
            let top = (-1..=1).all(|dy| (-1..=1).all(|dx| at(x + dx, y + dy) <= v));
            if top {
                ridge.push(v.sqrt());
            }
        }
    }
    if ridge.is_empty() {
        return 1.0;
    }
    ridge.sort_by(f64::total_cmp);
    (2.0 * ridge[ridge.len() / 2] - 1.0).max(1.0)
}
