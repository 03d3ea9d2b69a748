//! Suggestive contours (DeCarlo et al. 2003 Sec. 4): the zero set of the
//! radial curvature kr on front faces, kept where D_w kr tan(theta) exceeds
//! the threshold, each segment clipped to the part that passes.

use crate::lines::perview::ViewFields;
use crate::lines::segment::{corner_values, zero_segment, Corners, LineKind, Segment};
use rayon::prelude::*;
use rdsr_formats::Mesh;

/// The suggestive-contour segments of every face, in face order.
pub fn suggestive_contours(mesh: &Mesh, fields: &ViewFields) -> Vec<Segment> {
    (0..mesh.faces.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter_map(|f| {
            let keep = [corner_values(mesh, &fields.ndotv, f), corner_values(mesh, &fields.sc_test, f)];
            zero_segment(mesh, LineKind::Suggestive, f, &Corners::of_vertices(mesh, &fields.kr, f), &keep)
        })
        .collect()
}
