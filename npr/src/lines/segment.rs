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
/// segments join there), a mesh vertex, or a point inside the face where a
/// clip cut the segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct End {
    pub p: DVec3,
    /// Where segments of the same kind join: `(lo, hi)` nodes of the edge
    /// the point lies on, `(vertex, VERTEX)` for a vertex; `None` for a clipped end.
    pub key: Option<(u32, u32)>,
}

/// Second half of the key of an end at a vertex.
pub const VERTEX: u32 = u32::MAX;

/// A straight piece of line inside one face (or along one of its edges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub kind: LineKind,
    pub face: u32,
    pub ends: [End; 2],
}

/// A field's values at the three corners of a face and the node each value
/// belongs to: the vertex, or for crease-split normals the corner's group.
/// Two faces compute the same crossing on an edge exactly when their nodes
/// (and so their values) at its ends agree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corners {
    pub nodes: [u32; 3],
    pub values: [f64; 3],
}

impl Corners {
    /// The corners of face `f` of a per-vertex field.
    pub fn of_vertices(mesh: &Mesh, field: &[f64], f: usize) -> Self {
        let c = mesh.faces[f];
        Self { nodes: c, values: c.map(|v| field[v as usize]) }
    }
}

/// The values of a per-vertex field at the corners of face `f`.
#[inline]
pub fn corner_values(mesh: &Mesh, field: &[f64], f: usize) -> [f64; 3] {
    mesh.faces[f].map(|v| field[v as usize])
}

/// The value of a per-vertex field at a point of an edge.
#[inline]
pub fn on_edge(field: &[f64], edge: (u32, u32), t: f64) -> f64 {
    field[edge.0 as usize] * (1.0 - t) + field[edge.1 as usize] * t
}

/// The segment of face `f` along the zero set of `zero` (interpolated
/// linearly along the edges; a value of exactly 0 counts as positive),
/// clipped to where every corner field of `keep` (interpolated the same
/// way, then linearly along the segment) is positive. Crossings are
/// measured from the corner with the lower node, so both faces of an edge
/// compute the same point bit for bit. `None` when nothing is left.
pub fn zero_segment(mesh: &Mesh, kind: LineKind, f: usize, zero: &Corners, keep: &[[f64; 3]]) -> Option<Segment> {
    debug_assert!(keep.len() <= 4, "at most 4 clipping fields");
    let pos = zero.values.map(|x| x >= 0.0);
    if pos[0] == pos[1] && pos[1] == pos[2] {
        return None;
    }
    let c = mesh.faces[f];
    // (key, point, values of the keep fields) at the two crossings.
    let mut x: [((u32, u32), DVec3, [f64; 4]); 2] = [((0, 0), DVec3::ZERO, [0.0; 4]); 2];
    let mut k = 0;
    for i in 0..3 {
        let j = (i + 1) % 3;
        if pos[i] == pos[j] {
            continue;
        }
        let (a, b) = if zero.nodes[i] <= zero.nodes[j] { (i, j) } else { (j, i) };
        let (za, zb) = (zero.values[a], zero.values[b]);
        let t = za / (za - zb);
        if !t.is_finite() || k == 2 {
            return None;
        }
        let mut g = [0.0; 4];
        for (n, field) in keep.iter().take(4).enumerate() {
            g[n] = field[a] * (1.0 - t) + field[b] * t;
        }
        let p = mesh.positions[c[a] as usize].lerp(mesh.positions[c[b] as usize], t);
        x[k] = ((zero.nodes[a], zero.nodes[b]), p, g);
        k += 1;
    }
    if k != 2 {
        return None;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for n in 0..keep.len().min(4) {
        let (ga, gb) = (x[0].2[n], x[1].2[n]);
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
    let end = |s: f64, i: usize| {
        if s == 0.0 || s == 1.0 {
            End { p: x[i].1, key: Some(x[i].0) }
        } else {
            End { p: x[0].1.lerp(x[1].1, s), key: None }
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
        let f = Corners::of_vertices(&m, &[-0.5, 0.5, -0.5], 0);
        let s = zero_segment(&m, LineKind::Contour, 0, &f, &[]).unwrap();
        let ps: Vec<DVec3> = s.ends.iter().map(|e| e.p).collect();
        assert!(ps.contains(&DVec3::new(0.5, 0.0, 0.0)) && ps.contains(&DVec3::new(0.5, 0.5, 0.0)), "{ps:?}");
        assert!(s.ends.iter().all(|e| e.key.is_some()));
        // Keep only y < 0.25: g = 0.25 - y, linear.
        let g = [0.25, 0.25, -0.75];
        let s = zero_segment(&m, LineKind::Contour, 0, &f, &[g]).unwrap();
        let ys: Vec<f64> = s.ends.iter().map(|e| e.p.y).collect();
        assert!(ys.iter().any(|&y| y == 0.0) && ys.iter().any(|&y| (y - 0.25).abs() < 1e-12), "{ys:?}");
        assert_eq!(s.ends.iter().filter(|e| e.key.is_none()).count(), 1);
        assert!(zero_segment(&m, LineKind::Contour, 0, &f, &[[-1.0, -1.0, -1.0]]).is_none());
        assert!(zero_segment(&m, LineKind::Contour, 0, &Corners::of_vertices(&m, &[1.0, 2.0, 3.0], 0), &[]).is_none());
    }

    #[test]
    fn both_faces_of_an_edge_agree_bitwise() {
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.3)], vec![[0, 1, 2], [1, 3, 2]]);
        let f = [-0.3, 0.7, -0.1, 0.2];
        let a = zero_segment(&m, LineKind::Contour, 0, &Corners::of_vertices(&m, &f, 0), &[]).unwrap();
        let b = zero_segment(&m, LineKind::Contour, 1, &Corners::of_vertices(&m, &f, 1), &[]).unwrap();
        let shared: Vec<_> = a.ends.iter().filter(|e| b.ends.iter().any(|x| x.key == e.key && x.p == e.p)).collect();
        assert_eq!(shared.len(), 1);
        assert_eq!(shared[0].key, Some((1, 2)));
    }
}
