//! Step 6, the silhouette when no mask is given: free stroke ends linked,
//! a flood from the border, and outline strokes split along their middle.

use image::{GrayImage, Luma};
use imageproc::distance_transform::euclidean_squared_distance_transform;

/// Gaussian blur of the strokes whose ridge is taken as their middle (see
/// [`flood_silhouette`]). 0.5 px evens out the 1- and 2-pixel steps of a
/// rasterised 1.25 px line; over every 7th sample of the example shards
/// (`examples/gap_sweep.rs`, before the scale search of
/// [`Grid::aligned`](super::grid::Grid::aligned)) it raised the mean mask
/// IoU from 0.966 (nearest side by distance alone) to 0.971, and 0.75 or
/// 1 px lowered it.
const RIDGE_SIGMA_PX: f64 = 0.5;

/// A stroke cell is on an outline (between the outside and the enclosed
/// cells) when its distances to both sum to at most the stroke width plus
/// this; strokes inside the object (creases, suggestive contours) are not.
const BOUNDARY_MARGIN_PX: f64 = 1.0;

/// The silhouette on the fine grid (`128 ss` cells a side), as a weight
/// per cell (0, 1/2 or 1), and the count of enclosed cells (neither stroke
/// nor reached from the border).
///
/// 1. **Barrier:** the strokes as drawn, plus a straight link from every
///    free end of the centre lines to the nearest centre-line cell within
///    `gap_px` that is not its own stroke's (not within `3 gap_px` along
///    the line). Outlines are open where a contour was trimmed or hidden;
///    joining ends, rather than thickening every stroke until the gaps
///    close, keeps narrow spaces between parts (a leg and the body)
///    outside and thin parts whole.
/// 2. **Flood:** a 4-connected flood from the border (imageproc) over the
///    rest is the outside; an 8-connected barrier stops it.
/// 3. **Stroke cells:** the silhouette's edge runs along an outline's
///    middle. A cell of an outline stroke is inside when it lies on the
///    inner side of the stroke's ridge, the ridge of the strokes blurred by
///    [`RIDGE_SIGMA_PX`]: the ink rises towards the outside there (the
///    blur's gradient against the gradient of distance-to-outside minus
///    distance-to-enclosed). The blur averages along the line, so a line
///    rasterised in 1- and 2-pixel steps splits where its centre is rather
///    than at each pixel's middle. Other stroke cells (and those with no
///    gradient) go to the nearer of the enclosed cells and the outside,
///    half when equally near.
pub(super) fn flood_silhouette(
    strokes: &[bool],
    skeleton: &[bool],
    ss: usize,
    stroke_px: f64,
    gap_px: f64,
) -> (Vec<f32>, usize) {
    let side = 128 * ss;
    let gap = gap_px * ss as f64;
    let mut barrier = strokes.to_vec();
    for (from, to) in end_links(skeleton, side, gap) {
        for (a, b) in line_cells(from, to) {
            barrier[a * side + b] = true;
        }
    }
    // One cell of padding so the flood goes round objects touching the frame.
    let s = side as u32 + 2;
    let at = |x: u32, y: u32| x >= 1 && y >= 1 && x <= side as u32 && y <= side as u32;
    let idx = |x: u32, y: u32| (y as usize - 1) * side + (x as usize - 1);
    let mut img = GrayImage::from_fn(s, s, |x, y| Luma([if at(x, y) && barrier[idx(x, y)] { 255 } else { 0 }]));
    imageproc::drawing::flood_fill_mut(&mut img, 0, 0, Luma([128u8]));
    let region = |code: u8| {
        GrayImage::from_fn(side as u32, side as u32, |x, y| {
            Luma([if img.get_pixel(x + 1, y + 1)[0] == code { 255 } else { 0 }])
        })
    };
    let (outside, enclosed) = (region(128), region(0));
    let n_enclosed = enclosed.pixels().filter(|p| p[0] > 0).count();
    let d_out = euclidean_squared_distance_transform(&outside);
    let d_in = euclidean_squared_distance_transform(&enclosed);
    let ss = ss as f64;
    let band = (stroke_px + BOUNDARY_MARGIN_PX) * ss;
    let ink = image::ImageBuffer::<Luma<f32>, Vec<f32>>::from_fn(side as u32, side as u32, |x, y| {
        Luma([barrier[y as usize * side + x as usize] as u8 as f32])
    });
    let blurred = imageproc::filter::gaussian_blur_f32(&ink, (RIDGE_SIGMA_PX * ss) as f32);
    // Cell coordinates clamped to the grid (the gradients' edge cells).
    let clamp = |v: i64| v.clamp(0, side as i64 - 1) as u32;
    let depth =
        |x: i64, y: i64| d_out.get_pixel(clamp(x), clamp(y))[0].sqrt() - d_in.get_pixel(clamp(x), clamp(y))[0].sqrt();
    let ink_at = |x: i64, y: i64| blurred.get_pixel(clamp(x), clamp(y))[0] as f64;
    let weights = (0..side * side)
        .map(|k| {
            let (x, y) = ((k % side) as u32, (k / side) as u32);
            if !barrier[k] {
                return if enclosed.get_pixel(x, y)[0] > 0 { 1.0 } else { 0.0 };
            }
            let (o, i) = (d_out.get_pixel(x, y)[0], d_in.get_pixel(x, y)[0]);
            // A stroke between the outside and the enclosed cells: the
            // side of its blurred ridge (where the ink rises) decides.
            if n_enclosed > 0 && o.sqrt() + i.sqrt() <= band {
                let (xi, yi) = (x as i64, y as i64);
                let g = (ink_at(xi + 1, yi) - ink_at(xi - 1, yi)) * (depth(xi + 1, yi) - depth(xi - 1, yi))
                    + (ink_at(xi, yi + 1) - ink_at(xi, yi - 1)) * (depth(xi, yi + 1) - depth(xi, yi - 1));
                if g.abs() > 1e-9 {
                    return if g < 0.0 { 1.0 } else { 0.0 };
                }
            }
            if n_enclosed == 0 || i > o {
                0.0
            } else if i < o {
                1.0
            } else {
                0.5
            }
        })
        .collect();
    (weights, n_enclosed)
}

/// Links (end cell, target cell) from each free end of the centre lines
/// (a cell with one 8-neighbour) to the nearest centre-line cell within
/// `gap` cells that is more than `3 gap` cells away along the lines.
fn end_links(skeleton: &[bool], side: usize, gap: f64) -> Vec<((usize, usize), (usize, usize))> {
    let on = |a: i64, b: i64| {
        a >= 0 && b >= 0 && (a as usize) < side && (b as usize) < side && skeleton[a as usize * side + b as usize]
    };
    let neighbours = |a: i64, b: i64| {
        (-1i64..=1)
            .flat_map(move |da| (-1i64..=1).map(move |db| (a + da, b + db)))
            .filter(move |&(x, y)| (x, y) != (a, b))
    };
    let r = gap.ceil() as i64;
    let own_steps = (3.0 * gap).ceil() as u32;
    // Steps along the lines from the current end; u32::MAX where unvisited.
    let mut steps = vec![u32::MAX; side * side];
    let mut links = Vec::new();
    for a in 0..side as i64 {
        for b in 0..side as i64 {
            if !on(a, b) || neighbours(a, b).filter(|&(x, y)| on(x, y)).count() != 1 {
                continue;
            }
            // Breadth-first along the lines: the end's own stroke.
            let mut visited = vec![(a, b)];
            steps[a as usize * side + b as usize] = 0;
            let mut k = 0;
            while k < visited.len() {
                let (x, y) = visited[k];
                let d = steps[x as usize * side + y as usize];
                k += 1;
                if d >= own_steps {
                    continue;
                }
                for (nx, ny) in neighbours(x, y) {
                    if on(nx, ny) && steps[nx as usize * side + ny as usize] == u32::MAX {
                        steps[nx as usize * side + ny as usize] = d + 1;
                        visited.push((nx, ny));
                    }
                }
            }
            let mut best: Option<(i64, (i64, i64))> = None;
            for x in a - r..=a + r {
                for y in b - r..=b + r {
                    let d2 = (x - a).pow(2) + (y - b).pow(2);
                    if on(x, y)
                        && steps[x as usize * side + y as usize] == u32::MAX
                        && (d2 as f64) <= gap * gap
                        && best.is_none_or(|(bd, _)| d2 < bd)
                    {
                        best = Some((d2, (x, y)));
                    }
                }
            }
            if let Some((_, (x, y))) = best {
                links.push(((a as usize, b as usize), (x as usize, y as usize)));
            }
            for (x, y) in visited {
                steps[x as usize * side + y as usize] = u32::MAX;
            }
        }
    }
    links
}

/// The cells of an 8-connected straight line from `p` to `q`, both included.
fn line_cells(p: (usize, usize), q: (usize, usize)) -> impl Iterator<Item = (usize, usize)> {
    let (da, db) = (q.0 as f64 - p.0 as f64, q.1 as f64 - p.1 as f64);
    let n = da.abs().max(db.abs()) as usize;
    (0..=n).map(move |k| {
        let t = if n == 0 { 0.0 } else { k as f64 / n as f64 };
        ((p.0 as f64 + t * da).round() as usize, (p.1 as f64 + t * db).round() as usize)
    })
}
