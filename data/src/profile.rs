//! Meridian curves of surfaces of revolution: a uniform cubic B-spline of a
//! control polygon that runs from a point on the axis (top) to a point on
//! the axis (bottom), resampled by arc length so that the mesh's rings are
//! evenly spaced along the surface.

use glam::DVec2;

/// Samples of the meridian (x = distance from the axis, y = height) at equal arc-length steps.
#[derive(Debug, Clone)]
pub struct Profile {
    table: Vec<DVec2>,
}

/// Samples of the arc-length table; the mesh has at most ~100 rings, so linear
/// interpolation between 4096 samples is far below the output precision.
const TABLE: usize = 4096;

impl Profile {
    /// Meridian from `(radius, height)` control points, first and last on the
    /// axis (radius 0). Phantom points mirrored across the axis make the curve
    /// start and end on the axis at a right angle, so the poles are smooth.
    pub fn new(control: &[[f64; 2]]) -> Self {
        let n = control.len();
        assert!(n >= 3 && control[0][0] == 0.0 && control[n - 1][0] == 0.0, "meridian must start and end on the axis");
        let mut p: Vec<DVec2> = Vec::with_capacity(n + 2);
        p.push(DVec2::new(-control[1][0], control[1][1]));
        p.extend(control.iter().map(|&c| DVec2::from_array(c)));
        p.push(DVec2::new(-control[n - 2][0], control[n - 2][1]));
        // Dense samples of the spline, one segment per pair of consecutive control points.
        let per = 256;
        let mut dense = Vec::with_capacity((n - 1) * per + 1);
        for seg in 0..n - 1 {
            let [a, b, c, d] = [p[seg], p[seg + 1], p[seg + 2], p[seg + 3]];
            for k in 0..per + usize::from(seg == n - 2) {
                let t = k as f64 / per as f64;
                let (t2, t3) = (t * t, t * t * t);
                let w = [(1.0 - t).powi(3), 3.0 * t3 - 6.0 * t2 + 4.0, -3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0, t3];
                dense.push((a * w[0] + b * w[1] + c * w[2] + d * w[3]) / 6.0);
            }
        }
        // Resample at equal arc length.
        let mut cum = vec![0.0; dense.len()];
        for i in 1..dense.len() {
            cum[i] = cum[i - 1] + (dense[i] - dense[i - 1]).length();
        }
        let total = cum[dense.len() - 1];
        let mut table = Vec::with_capacity(TABLE + 1);
        let mut j = 0;
        for i in 0..=TABLE {
            let s = total * i as f64 / TABLE as f64;
            while j + 2 < dense.len() && cum[j + 1] < s {
                j += 1;
            }
            let f = ((s - cum[j]) / (cum[j + 1] - cum[j])).clamp(0.0, 1.0);
            table.push(dense[j].lerp(dense[j + 1], f));
        }
        table[0].x = 0.0;
        table[TABLE].x = 0.0;
        Self { table }
    }

    /// Point at arc-length fraction `s` in [0, 1] (0 = top pole, 1 = bottom pole).
    pub fn at(&self, s: f64) -> DVec2 {
        let x = s.clamp(0.0, 1.0) * TABLE as f64;
        let i = (x.floor() as usize).min(TABLE - 1);
        self.table[i].lerp(self.table[i + 1], x - i as f64)
    }
}

/// Whether an open polyline has positive x except at its ends and no two
/// non-adjacent segments intersect.
pub fn simple_polyline(pts: &[DVec2]) -> bool {
    let n = pts.len();
    if pts[1..n - 1].iter().any(|p| p.x <= 0.0) {
        return false;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let hit = |a: DVec2, b: DVec2, c: DVec2, d: DVec2| {
        let (d1, d2) = (cross(c, d, a), cross(c, d, b));
        let (d3, d4) = (cross(a, b, c), cross(a, b, d));
        d1 * d2 <= 0.0 && d3 * d4 <= 0.0
    };
    // Bounding-box sweep over segments sorted by min y keeps this near-linear.
    let mut segs: Vec<usize> = (0..n - 1).collect();
    let lo = |i: usize| pts[i].y.min(pts[i + 1].y);
    let hi = |i: usize| pts[i].y.max(pts[i + 1].y);
    segs.sort_by(|&a, &b| lo(a).total_cmp(&lo(b)));
    for (k, &i) in segs.iter().enumerate() {
        for &j in &segs[k + 1..] {
            if lo(j) > hi(i) {
                break;
            }
            if i.abs_diff(j) > 1 && hit(pts[i], pts[i + 1], pts[j], pts[j + 1]) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_on_axis_and_even_arc_length() {
        let p = Profile::new(&[[0.0, 1.0], [1.0, 1.0], [1.0, -1.0], [0.0, -1.0]]);
        assert_eq!(p.at(0.0).x, 0.0);
        assert_eq!(p.at(1.0).x, 0.0);
        assert!(simple_polyline(&(0..=100).map(|i| p.at(i as f64 / 100.0)).collect::<Vec<_>>()));
        let d: Vec<f64> = (0..100).map(|i| (p.at((i + 1) as f64 / 100.0) - p.at(i as f64 / 100.0)).length()).collect();
        let (mn, mx) = d.iter().fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(mx / mn < 1.01, "{mn} {mx}");
        // The pole is flat: the curve leaves the axis horizontally.
        let q = p.at(1e-3);
        assert!((q.y - p.at(0.0).y).abs() < 1e-2 * q.x);
    }

    #[test]
    fn detects_self_intersection() {
        let bow = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(0.5, 1.0),
            DVec2::new(0.0, 2.0),
        ];
        assert!(!simple_polyline(&bow));
        let ok = [DVec2::new(0.0, 0.0), DVec2::new(1.0, 1.0), DVec2::new(1.0, 2.0), DVec2::new(0.0, 3.0)];
        assert!(simple_polyline(&ok));
    }
}
