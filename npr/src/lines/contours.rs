//! Occluding contours (DeCarlo et al. 2003 Sec. 2): the zero set of n.v
//! inside each face, trimmed to where the radial curvature is positive
//! (where kr < 0 the contour is hidden by the surface itself), with n taken
//! per smooth fan so that sharp creases do not smear it ([`crate::lines::creases`]);
//! plus the crease edges between a face that looks towards the eye and one
//! that looks away.

use crate::lines::creases::Creases;
use crate::lines::perview::ViewFields;
use crate::lines::segment::{corner_values, zero_segment, Corners, End, LineKind, Segment, VERTEX};
use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::Mesh;

/// The contour segments of every face in face order, then those along crease edges.
pub fn occluding_contours(mesh: &Mesh, creases: &Creases, eye: DVec3, fields: &ViewFields) -> Vec<Segment> {
    let ndotv: Vec<f64> = creases
        .group_normal
        .par_iter()
        .zip(&creases.group_vertex)
        .with_min_len(4096)
        .map(|(n, &v)| n.dot((eye - mesh.positions[v as usize]).normalize_or_zero()))
        .collect();
    let mut out: Vec<Segment> = (0..mesh.faces.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter_map(|f| {
            let g = &creases.corner_group[3 * f..3 * f + 3];
            let zero = Corners { nodes: [g[0], g[1], g[2]], values: [g[0], g[1], g[2]].map(|x| ndotv[x as usize]) };
            zero_segment(mesh, LineKind::Contour, f, &zero, &[corner_values(mesh, &fields.kr, f)])
        })
        .collect();
    for e in &creases.edges {
        let (pa, pb) = (mesh.positions[e.a as usize], mesh.positions[e.b as usize]);
        let v = eye - (pa + pb) * 0.5;
        let facing = e.faces.map(|f| creases.face_normal[f as usize].dot(v) > 0.0);
        if facing[0] != facing[1] {
            let front = if facing[0] { e.faces[0] } else { e.faces[1] };
            out.push(Segment {
                kind: LineKind::Contour,
                face: front,
                ends: [End { p: pa, key: Some((e.a, VERTEX)) }, End { p: pb, key: Some((e.b, VERTEX)) }],
            });
        }
    }
    out
}
