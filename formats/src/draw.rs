//! Line drawing for the project's plots and contact sheets: the pixels of
//! a segment (Bresenham), handed to the caller, which owns the canvas.

/// Calls `put(x, y, k)` for each pixel of the segment from `(x0, y0)` to
/// `(x1, y1)`, ends included, `k` counting from 0 (for dashes).
pub fn line_pixels((x0, y0): (i64, i64), (x1, y1): (i64, i64), mut put: impl FnMut(i64, i64, usize)) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err, mut k) = (x0, y0, dx + dy, 0);
    loop {
        put(x, y, k);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
        k += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_connected_and_end_where_asked() {
        for (a, b) in [((0, 0), (7, 3)), ((5, 9), (-2, 1)), ((3, 3), (3, 3)), ((0, 4), (0, -4))] {
            let mut pts = Vec::new();
            line_pixels(a, b, |x, y, k| pts.push((x, y, k)));
            assert_eq!((pts[0].0, pts[0].1), a);
            assert_eq!((pts[pts.len() - 1].0, pts[pts.len() - 1].1), b);
            let (dx, dy) = ((b.0 - a.0) as i64, (b.1 - a.1) as i64);
            assert_eq!(pts.len() as i64, dx.abs().max(dy.abs()) + 1);
            for w in pts.windows(2) {
                assert!((w[1].0 - w[0].0).abs() <= 1 && (w[1].1 - w[0].1).abs() <= 1 && w[1].2 == w[0].2 + 1);
            }
        }
    }
}
