//! The per-view fields at every vertex (DeCarlo et al. 2003 Sec. 3-4 and
//! 2004 Sec. 3): n.v, the radial curvature kr and the suggestive-contour
//! test D_w kr tan(theta), for a perspective eye. The curvature work is
//! done once per mesh ([`crate::lines::curvature`]); this is the cheap per-view part.

use crate::lines::curvature::Curvature;
use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::Mesh;

/// Fields of one view, one value per vertex.
#[derive(Debug, Clone)]
pub struct ViewFields {
    /// n.v = cos(theta), v the unit vector from the vertex to the eye.
    pub ndotv: Vec<f64>,
    /// kr sin^2(theta) = II(w, w) for the unnormalised projection w of v
    /// into the tangent plane: the sign and zero set of kr, defined (as 0)
    /// where v is along the normal.
    pub kr: Vec<f64>,
    /// D_w kr for the unit w (DeCarlo 2004 Eq. 7: C(w,w,w) - 2 tau_r^2 cot(theta),
    /// tau_r the geodesic torsion along w); 0 where w is undefined.
    pub dwkr: Vec<f64>,
    /// sin(theta) D_w kr - T cos(theta): positive exactly where
    /// D_w kr tan(theta) > T on front faces (no division at the contour).
    pub sc_test: Vec<f64>,
}

/// The fields for the eye at `eye` (object coordinates) and suggestive threshold `t`.
pub fn view_fields(mesh: &Mesh, curv: &Curvature, eye: DVec3, t: f64) -> ViewFields {
    let per: Vec<[f64; 4]> = (0..mesh.positions.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let n = curv.normals[i];
            let v = (eye - mesh.positions[i]).normalize_or_zero();
            let ndotv = n.dot(v);
            let (u, w) = (v.dot(curv.pdir1[i]), v.dot(curv.pdir2[i]));
            let (k1, k2) = (curv.k1[i], curv.k2[i]);
            let sin2 = u * u + w * w;
            let kr = k1 * u * u + k2 * w * w;
            if !(sin2 > 1e-12) || n == DVec3::ZERO {
                return [ndotv, 0.0, 0.0, -t * ndotv.abs().max(1e-12)];
            }
            let [a, b, c, d] = curv.dcurv[i];
            // C(w,w,w) for the unnormalised w has |w|^3 = sin^3(theta).
            let cw = u * u * u * a + 3.0 * u * u * w * b + 3.0 * u * w * w * c + w * w * w * d;
            let sin = sin2.sqrt();
            let c_unit = cw / (sin2 * sin);
            let tau = (k2 - k1) * u * w / sin2;
            let dwkr = c_unit - 2.0 * tau * tau * ndotv / sin;
            let test = sin * c_unit - 2.0 * tau * tau * ndotv - t * ndotv;
            [ndotv, kr, dwkr, test]
        })
        .collect();
    ViewFields {
        ndotv: per.iter().map(|p| p[0]).collect(),
        kr: per.iter().map(|p| p[1]).collect(),
        dwkr: per.iter().map(|p| p[2]).collect(),
        sc_test: per.iter().map(|p| p[3]).collect(),
    }
}
