//! Chaining segments into polylines: two segments of the same kind join
//! where their ends have the same key (the same mesh edge, whose two faces
//! compute the same crossing point, or the same vertex), so a contour becomes one polyline instead of
//! hundreds of pieces and is rasterised with clean joints.

use crate::lines::segment::{LineKind, Segment};
use glam::DVec3;
use std::collections::HashMap;

/// A chain of segments: `points[k]..points[k + 1]` lies in face `faces[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    pub kind: LineKind,
    pub points: Vec<DVec3>,
    pub faces: Vec<u32>,
    /// Whether the last point joins the first.
    pub closed: bool,
}

/// Chains `segments` (deterministically: in segment order, open chains
/// first from their free ends, then closed loops). An edge with more than
/// two segment ends (a non-manifold edge) ends the chains there.
pub fn chain(segments: &[Segment]) -> Vec<Chain> {
    let mut at: HashMap<(LineKind, (u32, u32)), Vec<(usize, usize)>> = HashMap::new();
    for (i, s) in segments.iter().enumerate() {
        for (e, end) in s.ends.iter().enumerate() {
            if let Some(edge) = end.key {
                at.entry((s.kind, edge)).or_default().push((i, e));
            }
        }
    }
    // The other segment end joined to end `e` of segment `i`.
    let next = |i: usize, e: usize| -> Option<(usize, usize)> {
        let s = &segments[i];
        let list = at.get(&(s.kind, s.ends[e].key?))?;
        match list.as_slice() {
            [a, b] if *a == (i, e) => Some(*b),
            [a, b] if *b == (i, e) => Some(*a),
            _ => None,
        }
    };
    let mut used = vec![false; segments.len()];
    let mut out = Vec::new();
    let walk = |start: usize, from_end: usize, used: &mut Vec<bool>| {
        let s = &segments[start];
        let mut c = Chain { kind: s.kind, points: vec![s.ends[from_end].p], faces: Vec::new(), closed: false };
        let (mut i, mut e) = (start, from_end);
        loop {
            used[i] = true;
            let seg = &segments[i];
            c.points.push(seg.ends[1 - e].p);
            c.faces.push(seg.face);
            match next(i, 1 - e) {
                Some((j, _)) if j == start => {
                    c.closed = true;
                    break;
                }
                Some((j, ej)) if !used[j] => (i, e) = (j, ej),
                _ => break,
            }
        }
        c
    };
    for i in 0..segments.len() {
        if used[i] {
            continue;
        }
        if let Some(e) = (0..2).find(|&e| next(i, e).is_none()) {
            out.push(walk(i, e, &mut used));
        }
    }
    for i in 0..segments.len() {
        if !used[i] {
            out.push(walk(i, 0, &mut used));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::segment::End;

    fn seg(face: u32, a: (f64, Option<(u32, u32)>), b: (f64, Option<(u32, u32)>)) -> Segment {
        Segment {
            kind: LineKind::Contour,
            face,
            ends: [End { p: DVec3::new(a.0, 0.0, 0.0), key: a.1 }, End { p: DVec3::new(b.0, 0.0, 0.0), key: b.1 }],
        }
    }

    #[test]
    fn open_chain_closed_loop_and_kinds() {
        // Open chain 0 - 1 - 2 given out of order and with flipped ends.
        let mut segs = vec![
            seg(1, (2.0, Some((1, 2))), (1.0, Some((0, 1)))),
            seg(0, (0.0, None), (1.0, Some((0, 1)))),
            seg(2, (2.0, Some((1, 2))), (3.0, None)),
        ];
        // A triangle loop on edges 10, 11, 12.
        segs.push(seg(3, (10.0, Some((10, 11))), (11.0, Some((11, 12)))));
        segs.push(seg(4, (11.0, Some((11, 12))), (12.0, Some((12, 10)))));
        segs.push(seg(5, (12.0, Some((12, 10))), (10.0, Some((10, 11)))));
        // A suggestive segment on a shared edge does not join the contour.
        let mut s = seg(6, (1.0, Some((0, 1))), (5.0, None));
        s.kind = LineKind::Suggestive;
        segs.push(s);
        let chains = chain(&segs);
        assert_eq!(chains.len(), 3, "{chains:?}");
        let xs: Vec<f64> = chains[0].points.iter().map(|p| p.x).collect();
        assert!(xs == [0.0, 1.0, 2.0, 3.0] || xs == [3.0, 2.0, 1.0, 0.0], "{xs:?}");
        assert_eq!(chains[0].faces.len(), 3);
        assert!(!chains[0].closed);
        assert!(chains[2].closed && chains[2].points.len() == 4, "{:?}", chains[2]);
        assert!(chains.iter().any(|c| c.kind == LineKind::Suggestive));
    }
}
