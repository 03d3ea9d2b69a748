//! Occluding contours (DeCarlo et al. 2003 Sec. 2): the zero set of n.v
//! inside each face, trimmed to where the radial curvature is positive
//! (where kr < 0 the contour is hidden by the surface itself).

use crate::perview::ViewFields;
use crate::segment::{zero_segment, LineKind, Segment};
use rayon::prelude::*;
use rdsr_formats::Mesh;

/// The contour segments of every face, in face order.
pub fn occluding_contours(mesh: &Mesh, fields: &ViewFields) -> Vec<Segment> {
    (0..mesh.faces.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter_map(|f| zero_segment(mesh, LineKind::Contour, f, &fields.ndotv, &[&fields.kr]))
        .collect()
}
