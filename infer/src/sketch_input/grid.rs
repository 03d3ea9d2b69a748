//! Steps 3 to 5 on the output side: the fine grid over the 128x128 frame,
//! its crop, scale and phase ([`Grid::aligned`]), resampling and reduction.

use super::binarise::Binary;
use image::{GrayImage, Luma};

/// How far (relative) [`Grid::aligned`] looks from the box-derived scale
/// for one that puts an enlarged raster's pixels on whole output pixels:
/// the box of a dataset sketch's strokes, less their width, differs from
/// its mask's extent by up to 1 %.
const SCALE_SEARCH: f64 = 0.015;
const SCALE_STEP: f64 = 0.0005;

/// The fine grid: `side = 128 * supersample` cells over the output frame,
/// mapped onto the input by the crop-and-scale transform.
pub(super) struct Grid {
    ss: usize,
    pub(super) side: usize,
    /// Output pixels per input pixel.
    pub(super) scale: f64,
    /// Input pixel position that lands on the frame's centre.
    centre: (f64, f64),
}

impl Grid {
    fn new(ss: usize, scale: f64, centre: (f64, f64)) -> Self {
        Self { ss, side: 128 * ss, scale, centre }
    }

    /// The grid that puts the strokes' edges nearest the output pixels'
    /// edges. A drawing that is an enlarged raster (a dataset sketch saved
    /// at 3x) then lands pixel on pixel: centred on its box, it can sit half
    /// a pixel off, and every line would straddle two pixels and come out
    /// thicker; scaled by its strokes' box, its scale can be 1 % off, and
    /// the lines drift by a pixel towards the edges.
    /// - The offset is searched in eighths of an output pixel, from -3/8
    ///   to 1/2 along each axis, and kept only for a clear gain (10 %), so
    ///   drawings without a pixel grid stay put.
    /// - The scale is searched within `SCALE_SEARCH` of `scale` and kept
    ///   only where the edges then fall on pixel edges at least twice as
    ///   well: a drawing with a pixel grid.
    pub(super) fn aligned(ss: usize, scale: f64, centre: (f64, f64), strokes: &Binary) -> Self {
        let (along_x, along_y) = strokes.edges();
        let c = crate::front::CENTRE;
        // Summed distance, in output pixels, of the edges from the nearest pixel edge.
        let cost = |edges: &[f64], at: f64, scale: f64| {
            edges
                .iter()
                .map(|&e| {
                    let t = (e - at) * scale + c - 0.5;
                    (t - t.round()).abs()
                })
                .sum::<f64>()
        };
        // The best offset along one axis, and its cost.
        let phase = |edges: &[f64], at: f64, scale: f64| {
            let mut pick = (at, cost(edges, at, scale));
            for k in [1, -1, 2, -2, 3, -3, 4] {
                let moved = at + k as f64 / 8.0 / scale;
                let v = cost(edges, moved, scale);
                if v < 0.9 * pick.1 {
                    pick = (moved, v);
                }
            }
            pick
        };
        let fit = |scale: f64| {
            let ((x, cx), (y, cy)) = (phase(&along_x, centre.0, scale), phase(&along_y, centre.1, scale));
            ((x, y), cx + cy)
        };
        let (at, least) = fit(scale);
        let mut pick = (scale, at, least);
        let steps = (SCALE_SEARCH / SCALE_STEP).round() as i64;
        for k in -steps..=steps {
            let s = scale * (1.0 + k as f64 * SCALE_STEP);
            let (at, v) = fit(s);
            if v < pick.2 {
                pick = (s, at, v);
            }
        }
        if pick.2 < 0.5 * least {
            Self::new(ss, pick.0, pick.1)
        } else {
            Self::new(ss, scale, at)
        }
    }

    /// Input position of cell (row a, column b)'s centre.
    fn to_input(&self, a: usize, b: usize) -> (f64, f64) {
        let c = crate::front::CENTRE;
        let j = (b as f64 + 0.5) / self.ss as f64 - 0.5;
        let i = (a as f64 + 0.5) / self.ss as f64 - 0.5;
        (self.centre.0 + (j - c) / self.scale, self.centre.1 + (i - c) / self.scale)
    }

    /// Cell of input pixel (x, y)'s centre, if inside the grid.
    fn to_cell(&self, x: usize, y: usize) -> Option<(usize, usize)> {
        let c = crate::front::CENTRE;
        let j = (x as f64 - self.centre.0) * self.scale + c;
        let i = (y as f64 - self.centre.1) * self.scale + c;
        let b = ((j + 0.5) * self.ss as f64).floor();
        let a = ((i + 0.5) * self.ss as f64).floor();
        (a >= 0.0 && b >= 0.0 && (a as usize) < self.side && (b as usize) < self.side).then(|| (a as usize, b as usize))
    }

    /// Nearest-input sampling at every cell; with `splat`, also every set
    /// input pixel marks its cell, so strokes thinner than a cell survive
    /// downscaling.
    pub(super) fn resample(&self, input: &Binary, splat: bool) -> Vec<bool> {
        let mut cells = vec![false; self.side * self.side];
        for a in 0..self.side {
            for b in 0..self.side {
                let (x, y) = self.to_input(a, b);
                cells[a * self.side + b] = input.get(x.round() as i64, y.round() as i64);
            }
        }
        if splat && self.scale * (self.ss as f64) < 1.0 {
            for y in 0..input.height {
                for x in 0..input.width {
                    if input.on[y * input.width + x] {
                        if let Some((a, b)) = self.to_cell(x, y) {
                            cells[a * self.side + b] = true;
                        }
                    }
                }
            }
        }
        cells
    }

    /// 128x128 image: 255 where at least `share` of a pixel's cells are set.
    pub(super) fn reduce(&self, cells: &[bool], share: f64) -> GrayImage {
        let w: Vec<f32> = cells.iter().map(|&c| c as u8 as f32).collect();
        self.reduce_weights(&w, share)
    }

    /// 128x128 image: 255 where a pixel's cells' weights sum to at least
    /// `share` of its cell count (and to more than zero).
    pub(super) fn reduce_weights(&self, cells: &[f32], share: f64) -> GrayImage {
        let need = (share * (self.ss * self.ss) as f64) as f32;
        GrayImage::from_fn(128, 128, |x, y| {
            let mut n = 0.0f32;
            for a in y as usize * self.ss..(y as usize + 1) * self.ss {
                for b in x as usize * self.ss..(x as usize + 1) * self.ss {
                    n += cells[a * self.side + b];
                }
            }
            Luma([if n >= need && n > 0.0 { 255 } else { 0 }])
        })
    }
}
