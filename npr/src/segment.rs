//! Line segments inside faces: zero crossings of a per-vertex field,
//! interpolated linearly along the edges (DeCarlo et al. 2003 Sec. 4), and
//! clipping of a segment to where other linear fields are positive.

use glam::DVec3;
use rdsr_formats::Mesh;
use serde::{Deserialize, Serialize};

/// Which kind of line a segment belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LineKind {
    Contour,
    Suggestive,
}

/// One end of a segment: a point on a mesh edge (so neighbouring faces'
/// segments join there) or inside the face where a clip cut the segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct End {
    pub p: DVec3,
    /// The edge `(lo, hi)` the point lies on; `None` for a clipped end.
    pub edge: Option<(u32, u32)>,
}

/// A straight piece of line inside one face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub kind: LineKind,
    pub face: u32,
    pub ends: [End; 2],
}

/// Where the zero set of `field` crosses the edges of face `f`: the two
/// crossing edges and the parameter along each, measured from the lower
/// vertex index, so both faces of an edge compute the same point. A vertex
/// value of exactly 0 counts as positive.
pub fn zero_crossing(mesh: &Mesh, field: &[f64], f: usize) -> Option<[((u32, u32), f64); 2]> {
    let c = mesh.faces[f];
    let pos = c.map(|v| field[v as usize] >= 0.0);
    if pos[0] == pos[1] && pos[1] == pos[2] {
        return None;
    }
    let mut out = [((0, 0), 0.0); 2];
    let mut k = 0;
    for i in 0..3 {
        let (a, b) = (c[i], c[(i + 1) % 3]);
        if pos[i] != pos[(i + 1) % 3] {
            let (lo, hi) = (a.min(b), a.max(b));
            let (fl, fh) = (field[lo as usize], field[hi as usize]);
            out[k] = ((lo, hi), fl / (fl - fh));
            k += 1;
        }
    }
    (k == 2 && out.iter().all(|(_, t)| t.is_finite())).then_some(out)
}

/// The value of a per-vertex field at a point of an edge.
#[inline]
pub fn on_edge(field: &[f64], edge: (u32, u32), t: f64) -> f64 {
    field[edge.0 as usize] * (1.0 - t) + field[edge.1 as usize] * t
}

/// The point of an edge at parameter `t`.
#[inline]
pub fn edge_point(mesh: &Mesh, edge: (u32, u32), t: f64) -> DVec3 {
    mesh.positions[edge.0 as usize].lerp(mesh.positions[edge.1 as usize], t)
}

/// The segment of face `f` along the zero set of `field`, clipped to where
/// every field of `keep` (interpolated linearly along the segment) is
/// positive. `None` when nothing is left.
pub fn zero_segment(mesh: &Mesh, kind: LineKind, f: usize, field: &[f64], keep: &[&[f64]]) -> Option<Segment> {
    let x = zero_crossing(mesh, field, f)?;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for g in keep {
        let (ga, gb) = (on_edge(g, x[0].0, x[0].1), on_edge(g, x[1].0, x[1].1));
        match (ga > 0.0, gb > 0.0) {
            (true, true) => {}
            (false, false) => return None,
            // The root of the linear interpolation, s = ga / (ga - gb).
            (true, false) => hi = hi.min(ga / (ga - gb)),
            (false, true) => lo = lo.max(ga / (ga - gb)),
        }
        if !(lo < hi) {
            return None;
        }
    }
    let (pa, pb) = (edge_point(mesh, x[0].0, x[0].1), edge_point(mesh, x[1].0, x[1].1));
    let end = |s: f64, i: usize| {
        if s == 0.0 || s == 1.0 {
            End { p: if i == 0 { pa } else { pb }, edge: Some(x[i].0) }
        } else {
            End { p: pa.lerp(pb, s), edge: None }
        }
    };
    Some(Segment { kind, face: f as u32, ends: [end(lo, 0), end(hi, 1)] })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Mesh {
        Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]])
    }

    #[test]
    fn crossing_points_and_clipping() {
        let m = tri();
        // Zero set of x - 0.5 crosses edges (0,1) at x = 0.5 and (1,2) at (0.5, 0.5).
        let f = [-0.5, 0.5, -0.5];
        let s = zero_segment(&m, LineKind::Contour, 0, &f, &[]).unwrap();
        let ps: Vec<DVec3> = s.ends.iter().map(|e| e.p).collect();
        assert!(ps.contains(&DVec3::new(0.5, 0.0, 0.0)) && ps.contains(&DVec3::new(0.5, 0.5, 0.0)), "{ps:?}");
        assert!(s.ends.iter().all(|e| e.edge.is_some()));
        // Keep only y < 0.25: g = 0.25 - y, linear.
        let g = [0.25, 0.25, -0.75];
        let s = zero_segment(&m, LineKind::Contour, 0, &f, &[&g]).unwrap();
        let ys: Vec<f64> = s.ends.iter().map(|e| e.p.y).collect();
        assert!(ys.iter().any(|&y| y == 0.0) && ys.iter().any(|&y| (y - 0.25).abs() < 1e-12), "{ys:?}");
        assert_eq!(s.ends.iter().filter(|e| e.edge.is_none()).count(), 1);
        assert!(zero_segment(&m, LineKind::Contour, 0, &f, &[&[-1.0, -1.0, -1.0]]).is_none());
        assert!(zero_segment(&m, LineKind::Contour, 0, &[1.0, 2.0, 3.0], &[]).is_none());
    }

    #[test]
    fn both_faces_of_an_edge_agree_bitwise() {
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.3)], vec![[0, 1, 2], [1, 3, 2]]);
        let f = [-0.3, 0.7, -0.1, 0.2];
        let a = zero_segment(&m, LineKind::Contour, 0, &f, &[]).unwrap();
        let b = zero_segment(&m, LineKind::Contour, 1, &f, &[]).unwrap();
        let shared: Vec<_> = a.ends.iter().filter(|e| b.ends.iter().any(|x| x.edge == e.edge && x.p == e.p)).collect();
        assert_eq!(shared.len(), 1);
        assert_eq!(shared[0].edge, Some((1, 2)));
    }
}
