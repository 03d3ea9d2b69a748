//! The outline of one silhouette region as a simple polygon: marching
//! squares at the level halfway between inside and outside pixel centres,
//! then Douglas-Peucker simplification that never makes the polygon cross
//! itself.
//!
//! Why not imageproc's contour tracing: its contours are chains of boundary
//! pixel centres, which run out and back over the same pixels where a region
//! is one pixel wide (not a simple polygon, so no triangulation can use it)
//! and lie half a pixel inside the region, which a 128x128 silhouette cannot
//! afford. The crossings of marching squares lie between an inside and an
//! outside pixel centre, so a pixel-centre rasterisation of the polygon gives
//! the region back, and its loops are simple by construction.

use glam::DVec2;
use std::collections::HashMap;

/// One region's pixels: `inside(row, col)` on a `height x width` grid.
pub struct Region<'a> {
    pub width: usize,
    pub height: usize,
    pub inside: &'a dyn Fn(usize, usize) -> bool,
}

/// The crossing between two 4-adjacent pixel centres: horizontal pair
/// (row, col)-(row, col + 1) or vertical pair (row, col)-(row + 1, col),
/// rows and columns shifted by one for the padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Crossing {
    H(i32, i32),
    V(i32, i32),
}

impl Crossing {
    /// Pixel position (u = column, v = row) of the crossing.
    fn position(self) -> DVec2 {
        match self {
            Crossing::H(i, j) => DVec2::new(j as f64 + 0.5, i as f64),
            Crossing::V(i, j) => DVec2::new(j as f64, i as f64 + 0.5),
        }
    }
}

/// Every closed outline loop of the region, in pixel coordinates (u, v),
/// counter-clockwise as seen with y up (that is, with v pointing down, the
/// loop turns clockwise on screen). Diagonal neighbours count as connected
/// (8-connectivity), matching the region labelling.
pub fn outline_loops(region: &Region) -> Vec<Vec<DVec2>> {
    let (w, h) = (region.width as i32, region.height as i32);
    let at = |i: i32, j: i32| i >= 0 && j >= 0 && i < h && j < w && (region.inside)(i as usize, j as usize);
    let mut next: HashMap<Crossing, Vec<Crossing>> = HashMap::new();
    let mut link = |a: Crossing, b: Crossing| {
        next.entry(a).or_default().push(b);
        next.entry(b).or_default().push(a);
    };
    // Cell with top-left pixel centre (i, j): corners a (i, j), b (i, j+1),
    // c (i+1, j+1), d (i+1, j); edges top a-b, right b-c, bottom d-c, left a-d.
    for i in -1..h {
        for j in -1..w {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            let top = Crossing::H(i, j);
            let right = Crossing::V(i, j + 1);
            let bottom = Crossing::H(i + 1, j);
            let left = Crossing::V(i, j);
            let mut cuts = Vec::with_capacity(4);
            if a != b {
                cuts.push(top);
            }
            if b != c {
                cuts.push(right);
            }
            if c != d {
                cuts.push(bottom);
            }
            if d != a {
                cuts.push(left);
            }
            match cuts.len() {
                0 => {}
                2 => link(cuts[0], cuts[1]),
                4 => {
                    // Saddle: the inside diagonal stays connected, so each
                    // segment cuts off one outside corner.
                    if a {
                        link(top, right); // cuts off b
                        link(bottom, left); // cuts off d
                    } else {
                        link(left, top); // cuts off a
                        link(right, bottom); // cuts off c
                    }
                }
                _ => unreachable!("a cell has 0, 2 or 4 crossings"),
            }
        }
    }
    // Walk the loops; every crossing has exactly two neighbours.
    let mut keys: Vec<Crossing> = next.keys().copied().collect();
    keys.sort_by_key(|c| match *c {
        Crossing::H(i, j) => (i, j, 0),
        Crossing::V(i, j) => (i, j, 1),
    });
    let mut seen: HashMap<Crossing, bool> = HashMap::new();
    let mut loops = Vec::new();
    for start in keys {
        if seen.contains_key(&start) {
            continue;
        }
        let mut ring = vec![start];
        seen.insert(start, true);
        let mut prev = start;
        let mut cur = next[&start][0];
        while cur != start {
            ring.push(cur);
            seen.insert(cur, true);
            let n = &next[&cur];
            let step = if n[0] == prev { n[1] } else { n[0] };
            prev = cur;
            cur = step;
        }
        let mut pts: Vec<DVec2> = ring.into_iter().map(Crossing::position).collect();
        if signed_area_y_up(&pts) < 0.0 {
            pts.reverse();
        }
        loops.push(pts);
    }
    loops
}

/// Signed area of a closed polygon given in pixel coordinates (u, v), with
/// y = -v up: positive when counter-clockwise in that frame.
pub fn signed_area_y_up(p: &[DVec2]) -> f64 {
    let n = p.len();
    let mut s = 0.0;
    for k in 0..n {
        let (a, b) = (p[k], p[(k + 1) % n]);
        s += a.x * (-b.y) - b.x * (-a.y);
    }
    0.5 * s
}

/// Douglas-Peucker simplification of a closed loop with `tolerance` pixels;
/// halves the tolerance until the result is a simple polygon (the input,
/// a marching-squares loop, is one), so thin parts never collapse into a
/// crossing outline.
pub fn simplify_loop(points: &[DVec2], tolerance: f64) -> Vec<DVec2> {
    let mut tol = tolerance;
    while tol > 1e-3 {
        let s = douglas_peucker_closed(points, tol);
        if s.len() >= 3 && is_simple(&s) {
            return s;
        }
        tol *= 0.5;
    }
    points.to_vec()
}

fn douglas_peucker_closed(p: &[DVec2], tol: f64) -> Vec<DVec2> {
    let n = p.len();
    if n < 4 {
        return p.to_vec();
    }
    // Split at vertex 0 and the vertex farthest from it.
    let far = (1..n).max_by(|&a, &b| p[a].distance_squared(p[0]).total_cmp(&p[b].distance_squared(p[0]))).unwrap();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    dp(p, 0, far, tol, &mut keep);
    // Second half: indices far..n, then back to 0 (as index n).
    let ext: Vec<DVec2> = p.iter().copied().chain(std::iter::once(p[0])).collect();
    let mut keep2 = vec![false; n + 1];
    dp(&ext, far, n, tol, &mut keep2);
    for k in far..n {
        keep[k] |= keep2[k];
    }
    (0..n).filter(|&k| keep[k]).map(|k| p[k]).collect()
}

fn dp(p: &[DVec2], i: usize, j: usize, tol: f64, keep: &mut [bool]) {
    if j <= i + 1 {
        return;
    }
    let (a, b) = (p[i], p[j]);
    let ab = b - a;
    let len = ab.length();
    let (mut best, mut dmax) = (i, -1.0);
    for (k, &q) in p.iter().enumerate().take(j).skip(i + 1) {
        let d = if len > 0.0 { (ab.perp_dot(q - a) / len).abs() } else { q.distance(a) };
        if d > dmax {
            dmax = d;
            best = k;
        }
    }
    if dmax > tol {
        keep[best] = true;
        dp(p, i, best, tol, keep);
        dp(p, best, j, tol, keep);
    }
}

/// Whether a closed polygon has no two non-adjacent edges that touch or
/// cross, and no repeated vertex.
pub fn is_simple(p: &[DVec2]) -> bool {
    let n = p.len();
    for a in 0..n {
        for b in a + 1..n {
            if p[a] == p[b] {
                return false;
            }
            let adjacent = b == a + 1 || (a == 0 && b == n - 1);
            if !adjacent && segments_touch(p[a], p[(a + 1) % n], p[b], p[(b + 1) % n]) {
                return false;
            }
        }
    }
    true
}

fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

fn on_segment(a: DVec2, b: DVec2, p: DVec2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Closed-segment intersection (touching counts).
fn segments_touch(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let (o1, o2, o3, o4) = (orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b));
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0)) && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0)) {
        return true;
    }
    (o1 == 0.0 && on_segment(a, b, c))
        || (o2 == 0.0 && on_segment(a, b, d))
        || (o3 == 0.0 && on_segment(c, d, a))
        || (o4 == 0.0 && on_segment(c, d, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loops_of(rows: &[&str]) -> Vec<Vec<DVec2>> {
        let grid: Vec<Vec<bool>> = rows.iter().map(|r| r.chars().map(|c| c == '#').collect()).collect();
        let f = |i: usize, j: usize| grid[i][j];
        outline_loops(&Region { width: grid[0].len(), height: grid.len(), inside: &f })
    }

    #[test]
    fn single_pixel_is_a_diamond_of_area_half() {
        let l = loops_of(&["...", ".#.", "..."]);
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].len(), 4);
        assert!((signed_area_y_up(&l[0]) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn diagonal_pixels_are_one_simple_loop() {
        let l = loops_of(&["#..", ".#.", "..#"]);
        assert_eq!(l.len(), 1);
        assert!(is_simple(&l[0]));
        assert!(signed_area_y_up(&l[0]) > 0.0);
    }

    #[test]
    fn square_area_and_simplification() {
        // A 6x6 block: the loop encloses 6*6 minus the four cut corners (4 * 1/8).
        let rows =
            vec!["........"; 1].into_iter().chain(vec![".######."; 6]).chain(vec!["........"; 1]).collect::<Vec<_>>();
        let l = loops_of(&rows);
        assert_eq!(l.len(), 1);
        assert!((signed_area_y_up(&l[0]) - (36.0 - 0.5)).abs() < 1e-12);
        let s = simplify_loop(&l[0], 0.5);
        assert!(s.len() <= 8 && is_simple(&s), "{s:?}");
    }

    #[test]
    fn one_pixel_wide_line_stays_simple() {
        let l = loops_of(&["..........", ".########.", ".........."]);
        let s = simplify_loop(&l[0], 1.0);
        assert!(s.len() >= 3 && is_simple(&s));
        assert!(signed_area_y_up(&s) > 0.0);
    }
}
