//! The paper's reconstruction metrics between a predicted and a
//! ground-truth mesh in the same frame, and between front depth maps and
//! masks.
//!
//! * **Samples.** `samples` points per surface, area-uniform (face by
//!   cumulative area, corner weights by the square-root rule), from a
//!   seeded generator: the same meshes and seed give the same points.
//! * **Normals** are shading normals: the angle-weighted vertex normals
//!   ([`Mesh::vertex_normals`]) interpolated with the barycentric weights and
//!   normalised, as in the dataset's normal maps. They are defined at every
//!   point, also on edges and corners, where a face normal would depend on
//!   which face a closest point is assigned to.
//! * **Surface normal distance:** for each sample of one surface, the angle
//!   in [0, 180] degrees between its normal and the normal at the closest
//!   point of the other surface (oriented normals: an inside-out prediction
//!   is penalised); the mean over the samples of each direction, and the
//!   mean of the two directions.
//! * **Chamfer-L2:** mean squared closest-point distance from the
//!   prediction's samples to the ground-truth surface plus the same the
//!   other way (the sum of the two means, as Pixel2Mesh).
//! * **F-score** at each threshold tau (Tatarchenko et al. 2019): precision
//!   = share of predicted samples with distance < tau to the ground-truth
//!   surface, recall = share of ground-truth samples within tau of the
//!   prediction, F = 2PR / (P + R) (0 when both are 0).
//! * **Depth map error** (the paper; Li et al. 2018): over the pixels in
//!   both masks, each map minus its own mean there, then the mean absolute
//!   difference; reported with the IoU of the two masks.

use super::closest::ClosestPoints;
pub use crate::rng::SplitMix64;
use crate::Mesh;
use glam::DVec3;
use serde::Serialize;

/// Settings of [`compare_meshes`].
#[derive(Debug, Clone, PartialEq)]
pub struct CompareConfig {
    /// Points sampled on each surface.
    pub samples: usize,
    pub seed: u64,
    /// F-score thresholds (1% and 2% of the unit radius by default).
    pub thresholds: Vec<f64>,
}

impl Default for CompareConfig {
    fn default() -> Self {
        Self { samples: 10_000, seed: 0, thresholds: vec![0.01, 0.02] }
    }
}

/// A point sampled on a surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    pub face: u32,
    pub bary: [f64; 3],
    pub point: DVec3,
    pub normal: DVec3,
}

/// One sample with what it found on the other surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Match {
    pub sample: Sample,
    pub closest_face: u32,
    pub closest_point: DVec3,
    pub closest_normal: DVec3,
    pub distance: f64,
    pub angle_deg: f64,
}

/// Means over the samples of one surface against the other.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Direction {
    pub mean_distance: f64,
    pub mean_squared_distance: f64,
    pub mean_angle_deg: f64,
    /// Share of samples with distance below each threshold.
    pub within: Vec<f64>,
}

/// F-score at one threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FScore {
    pub tau: f64,
    pub precision: f64,
    pub recall: f64,
    pub f: f64,
}

/// All mesh metrics of a prediction against its ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshMetrics {
    /// Mean of the two directions' mean angles, degrees.
    pub normal_distance_deg: f64,
    /// Sum of the two directions' mean squared distances.
    pub chamfer_l2: f64,
    pub fscore: Vec<FScore>,
    pub pred_to_gt: Direction,
    pub gt_to_pred: Direction,
    pub samples: usize,
    pub seed: u64,
}

/// The per-sample matches of both directions, for checking against other code.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Matches {
    pub pred_to_gt: Vec<Match>,
    pub gt_to_pred: Vec<Match>,
}

/// The shading normal at barycentric `bary` of face `f`.
fn shading_normal(mesh: &Mesh, vn: &[DVec3], f: u32, bary: [f64; 3]) -> DVec3 {
    let [a, b, c] = mesh.faces[f as usize];
    let n = bary[0] * vn[a as usize] + bary[1] * vn[b as usize] + bary[2] * vn[c as usize];
    let n = n.normalize_or_zero();
    if n == DVec3::ZERO {
        mesh.face_cross(f as usize).normalize_or_zero()
    } else {
        n
    }
}

/// `n` area-uniform samples of the surface (none for a mesh without area).
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Vec<Sample> {
    let areas = mesh.face_areas();
    let mut cum = Vec::with_capacity(areas.len());
    let mut total = 0.0;
    for a in &areas {
        total += a;
        cum.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    let vn = mesh.vertex_normals();
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let r = rng.next_f64() * total;
            let mut f = cum.partition_point(|&c| c <= r).min(areas.len() - 1);
            while areas[f] == 0.0 && f > 0 {
                f -= 1;
            }
            let (r1, r2) = (rng.next_f64(), rng.next_f64());
            let s = r1.sqrt();
            let bary = [1.0 - s, s * (1.0 - r2), s * r2];
            let [a, b, c] = mesh.corners(f);
            let point = bary[0] * a + bary[1] * b + bary[2] * c;
            Sample { face: f as u32, bary, point, normal: shading_normal(mesh, &vn, f as u32, bary) }
        })
        .collect()
}

/// Matches `samples` against the surface of `other`.
pub fn match_samples(samples: &[Sample], other: &Mesh) -> Vec<Match> {
    let cp = ClosestPoints::new(other);
    let vn = other.vertex_normals();
    samples
        .iter()
        .filter_map(|s| {
            let c = cp.query(s.point)?;
            let n = shading_normal(other, &vn, c.face, c.bary);
            let angle_deg = s.normal.dot(n).clamp(-1.0, 1.0).acos().to_degrees();
            Some(Match {
                sample: *s,
                closest_face: c.face,
                closest_point: c.point,
                closest_normal: n,
                distance: c.distance,
                angle_deg,
            })
        })
        .collect()
}

fn direction(m: &[Match], thresholds: &[f64]) -> Direction {
    let n = m.len().max(1) as f64;
    Direction {
        mean_distance: m.iter().map(|x| x.distance).sum::<f64>() / n,
        mean_squared_distance: m.iter().map(|x| x.distance * x.distance).sum::<f64>() / n,
        mean_angle_deg: m.iter().map(|x| x.angle_deg).sum::<f64>() / n,
        within: thresholds.iter().map(|&t| m.iter().filter(|x| x.distance < t).count() as f64 / n).collect(),
    }
}

/// Metrics and per-sample matches of `pred` against `gt`.
pub fn compare_meshes_detailed(pred: &Mesh, gt: &Mesh, cfg: &CompareConfig) -> (MeshMetrics, Matches) {
    let ps = sample_surface(pred, cfg.samples, cfg.seed);
    // A different stream for the second surface, so equal meshes are not sampled at equal points.
    let gs = sample_surface(gt, cfg.samples, cfg.seed ^ 0x5DEE_CE66_D1CE_5EED);
    let p2g = match_samples(&ps, gt);
    let g2p = match_samples(&gs, pred);
    let (a, b) = (direction(&p2g, &cfg.thresholds), direction(&g2p, &cfg.thresholds));
    let fscore = cfg
        .thresholds
        .iter()
        .enumerate()
        .map(|(k, &tau)| {
            let (p, r) = (a.within[k], b.within[k]);
            let f = if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 };
            FScore { tau, precision: p, recall: r, f }
        })
        .collect();
    let metrics = MeshMetrics {
        normal_distance_deg: 0.5 * (a.mean_angle_deg + b.mean_angle_deg),
        chamfer_l2: a.mean_squared_distance + b.mean_squared_distance,
        fscore,
        pred_to_gt: a,
        gt_to_pred: b,
        samples: cfg.samples,
        seed: cfg.seed,
    };
    (metrics, Matches { pred_to_gt: p2g, gt_to_pred: g2p })
}

/// Metrics of `pred` against `gt` (see the module notes).
pub fn compare_meshes(pred: &Mesh, gt: &Mesh, cfg: &CompareConfig) -> MeshMetrics {
    compare_meshes_detailed(pred, gt, cfg).0
}

/// A front depth map: per pixel (row-major) the camera-space depth along
/// -z, meaningful where `mask` is set.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMap {
    pub width: usize,
    pub height: usize,
    pub depth: Vec<f64>,
    pub mask: Vec<bool>,
}

/// Depth map error with the pixels it counted and the masks' IoU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DepthError {
    /// Mean absolute difference after both maps are shifted to mean 0 over
    /// the pixels in both masks; NaN when the masks do not overlap.
    pub mean_abs: f64,
    /// Pixels in both masks.
    pub pixels: usize,
    pub mask_iou: f64,
}

/// The depth map error of `pred` against `gt` (same size).
pub fn depth_error(pred: &DepthMap, gt: &DepthMap) -> DepthError {
    assert_eq!((pred.width, pred.height), (gt.width, gt.height), "depth maps of different sizes");
    let both: Vec<usize> = (0..pred.mask.len()).filter(|&i| pred.mask[i] && gt.mask[i]).collect();
    let mask_iou = mask_iou(&pred.mask, &gt.mask);
    if both.is_empty() {
        return DepthError { mean_abs: f64::NAN, pixels: 0, mask_iou };
    }
    let n = both.len() as f64;
    let mp = both.iter().map(|&i| pred.depth[i]).sum::<f64>() / n;
    let mg = both.iter().map(|&i| gt.depth[i]).sum::<f64>() / n;
    let mean_abs = both.iter().map(|&i| ((pred.depth[i] - mp) - (gt.depth[i] - mg)).abs()).sum::<f64>() / n;
    DepthError { mean_abs, pixels: both.len(), mask_iou }
}

/// Intersection over union of two binary masks of the same size (1 when both are empty).
pub fn mask_iou(a: &[bool], b: &[bool]) -> f64 {
    assert_eq!(a.len(), b.len(), "masks of different sizes");
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_and_depth_error() {
        let a = [true, true, false, false];
        let b = [true, false, true, false];
        assert!((mask_iou(&a, &b) - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(mask_iou(&[false; 3], &[false; 3]), 1.0);
        // A constant offset is removed by the normalisation; the rest counts.
        let gt = DepthMap { width: 2, height: 2, depth: vec![1.0, 2.0, 3.0, 9.0], mask: vec![true, true, true, false] };
        let mut pred = gt.clone();
        pred.depth = vec![11.0, 12.0, 13.0, 0.0];
        let e = depth_error(&pred, &gt);
        assert_eq!((e.pixels, e.mean_abs, e.mask_iou), (3, 0.0, 1.0));
        pred.depth = vec![1.0, 2.0, 6.0, 0.0]; // diffs 0, 0, 3; mean 1: |-1|, |-1|, |2|
        let e = depth_error(&pred, &gt);
        assert!((e.mean_abs - 4.0 / 3.0).abs() < 1e-12);
        pred.mask = vec![false, false, false, true];
        let e = depth_error(&pred, &gt);
        assert!(e.mean_abs.is_nan() && e.pixels == 0 && e.mask_iou == 0.0);
    }

    #[test]
    fn samples_are_area_uniform_and_seeded() {
        // Two triangles, areas 1 and 3 (unit square's half and a 3x-stretched one).
        let m = Mesh::new(
            vec![
                DVec3::ZERO,
                DVec3::new(2.0, 0.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 0.0, 5.0),
                DVec3::new(2.0, 0.0, 5.0),
                DVec3::new(0.0, 3.0, 5.0),
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let s = sample_surface(&m, 20_000, 7);
        let share = s.iter().filter(|x| x.face == 1).count() as f64 / s.len() as f64;
        assert!((share - 0.75).abs() < 0.01, "{share}");
        assert_eq!(s, sample_surface(&m, 20_000, 7));
        assert_ne!(s, sample_surface(&m, 20_000, 8));
    }
}
