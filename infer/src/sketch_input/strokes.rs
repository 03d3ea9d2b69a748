//! Step 5's redrawing: strokes thinned to one-cell centre lines
//! (Zhang-Suen) and widened again to the dataset's line width.

use image::{GrayImage, Luma};
use imageproc::distance_transform::euclidean_squared_distance_transform;

/// Zhang-Suen thinning (1984) to 8-connected one-cell centre lines.
pub(super) fn thin(cells: &[bool], side: usize) -> Vec<bool> {
    let mut img = cells.to_vec();
    let at = |img: &[bool], a: i64, b: i64| {
        a >= 0 && b >= 0 && (a as usize) < side && (b as usize) < side && img[a as usize * side + b as usize]
    };
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut remove = Vec::new();
            for a in 0..side as i64 {
                for b in 0..side as i64 {
                    if !img[a as usize * side + b as usize] {
                        continue;
                    }
                    // Neighbours P2..P9 clockwise from north.
                    let p = [
                        at(&img, a - 1, b),
                        at(&img, a - 1, b + 1),
                        at(&img, a, b + 1),
                        at(&img, a + 1, b + 1),
                        at(&img, a + 1, b),
                        at(&img, a + 1, b - 1),
                        at(&img, a, b - 1),
                        at(&img, a - 1, b - 1),
                    ];
                    let count = p.iter().filter(|&&v| v).count();
                    if !(2..=6).contains(&count) {
                        continue;
                    }
                    let transitions = (0..8).filter(|&k| !p[k] && p[(k + 1) % 8]).count();
                    if transitions != 1 {
                        continue;
                    }
                    let (p2, p4, p6, p8) = (p[0], p[2], p[4], p[6]);
                    let ok = if pass == 0 {
                        !(p2 && p4 && p6) && !(p4 && p6 && p8)
                    } else {
                        !(p2 && p4 && p8) && !(p2 && p6 && p8)
                    };
                    if ok {
                        remove.push(a as usize * side + b as usize);
                    }
                }
            }
            changed |= !remove.is_empty();
            for k in remove {
                img[k] = false;
            }
        }
        if !changed {
            return img;
        }
    }
}

/// Cells within `radius` cells of a set cell (Euclidean distance transform).
pub(super) fn widen(cells: &[bool], side: usize, radius: f64) -> Vec<bool> {
    let img = GrayImage::from_fn(side as u32, side as u32, |x, y| {
        Luma([if cells[y as usize * side + x as usize] { 255 } else { 0 }])
    });
    let d2 = euclidean_squared_distance_transform(&img);
    d2.pixels().map(|p| p[0] <= radius * radius).collect()
}
