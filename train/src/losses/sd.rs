//! The mesh generator's loss (the paper's Eq. 6-11, DESIGN.md section 6)
//! and its ablation variants (Table 3). With `S^k` the ground-truth
//! silhouette of view k, `Ŝ^k` the soft silhouette of the predicted mesh and
//! `w^k` the confidence map:
//!
//! * Eq. 7: `L_w = mean(w (Ŝ - S)^2) + mean((1 - w)^2)`: confidence-weighted
//!   L2; the second term keeps the confidence from dropping to 0 (for one
//!   pixel of error e the optimum is `w = 1 - e / 2`);
//! * Eq. 8: `L_IoU,w = mean_{b,k} (1 - sum(w̄ Ŝ S) / sum(w̄ (Ŝ + S - Ŝ S)))`,
//!   `w̄` the confidence detached (it learns only through Eq. 7);
//! * plain six-view IoU (the baseline): Eq. 8 with `w̄ = 1`;
//! * Eq. 9: `L_sketch = mean(m' |SR(N̂) - s|)` over all pixels, the frozen SR-Net's
//!   sketch of the predicted normal map against the input sketch on the
//!   inner mask m' (inside both the true and the predicted occluding
//!   contours, [`inner_mask`]);
//! * Eq. 10-11: `L_perc = sum_l mean (phi_l(m SR(N̂)) - phi_l(m s))^2` on the
//!   four VGG16 levels, m the line mask ([`line_mask`]);
//! * `nd` (the ablation's ground-truth maps): `mean_{M} |N̂ - N|^2 +
//!   mean_{M ∩ M̂} (D̂ - D)^2`, normals in the shards' `(n + 1) / 2`
//!   encoding over the true mask M, depth over the pixels both masks cover;
//! * Eq. 6 (`full`): `L_w + L_IoU,w + 10 L_sketch + 0.1 L_perc + 5 L_lap +
//!   0.2 L_edge + 0.3 L_normal` (Eq. 12-14, [`super::regular`], in every variant).

use super::regular::{edge_length2, laplacian_l1, normal_consistency};
use super::sr::perceptual;
use crate::batch::TensorBatch;
use crate::data::HostBatch;
use crate::nets::vgg::Vgg16Features;
use crate::template::TemplateTensors;
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};

/// The ablation variants of the paper's Table 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Plain six-view IoU.
    Baseline,
    /// Eq. 7 + 8 (confidence maps).
    Conf,
    /// Baseline + Eq. 9-11 (the frozen SR-Net).
    Srnet,
    /// Baseline + L2 on the ground-truth normal and depth maps.
    Nd,
    /// Eq. 6.
    Full,
}

impl Variant {
    pub fn name(self) -> &'static str {
        match self {
            Variant::Baseline => "baseline",
            Variant::Conf => "conf",
            Variant::Srnet => "srnet",
            Variant::Nd => "nd",
            Variant::Full => "full",
        }
    }
    pub fn uses_confidence(self) -> bool {
        matches!(self, Variant::Conf | Variant::Full)
    }
    pub fn uses_srnet(self) -> bool {
        matches!(self, Variant::Srnet | Variant::Full)
    }
    pub fn uses_maps(self) -> bool {
        self == Variant::Nd
    }
}

/// The weights of Eq. 6 (the paper's lambdas).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdLossConfig {
    #[serde(default = "d_variant")]
    pub variant: Variant,
    /// lambda_L1 of Eq. 9.
    #[serde(default = "d_l1")]
    pub sketch_weight: f64,
    /// lambda_perc of Eq. 10-11.
    #[serde(default = "d_perc")]
    pub perceptual_weight: f64,
    /// lambda_lap of Eq. 12.
    #[serde(default = "d_lap")]
    pub laplacian_weight: f64,
    /// lambda_edge of Eq. 13.
    #[serde(default = "d_edge")]
    pub edge_weight: f64,
    /// lambda_m of Eq. 14 (normal consistency).
    #[serde(default = "d_normal")]
    pub normal_weight: f64,
    /// Weight of the `nd` variant's map term.
    #[serde(default = "d_one")]
    pub maps_weight: f64,
    /// Weight of the front depth's relative L1 against the true depth map
    /// ([`relative_depth_l1`]: the evaluation's depth error as a loss), in
    /// any variant; 0 (the paper's Eq. 6) leaves it out.
    #[serde(default)]
    pub relative_depth_weight: f64,
    /// torchvision `vgg16` weights of the perceptual term (see the SR config); empty = random.
    #[serde(default)]
    pub vgg_weights: String,
}

fn d_variant() -> Variant {
    Variant::Full
}
fn d_l1() -> f64 {
    10.0
}
fn d_perc() -> f64 {
    0.1
}
fn d_lap() -> f64 {
    5.0
}
fn d_edge() -> f64 {
    0.2
}
fn d_normal() -> f64 {
    0.3
}
fn d_one() -> f64 {
    1.0
}

impl Default for SdLossConfig {
    fn default() -> Self {
        Self {
            variant: d_variant(),
            sketch_weight: d_l1(),
            perceptual_weight: d_perc(),
            laplacian_weight: d_lap(),
            edge_weight: d_edge(),
            normal_weight: d_normal(),
            maps_weight: d_one(),
            relative_depth_weight: 0.0,
            vgg_weights: String::new(),
        }
    }
}

impl SdLossConfig {
    /// Whether a term reads the mesh's rendered front maps
    /// ([`Predicted::maps`], SR-Net's sketch of its normals).
    pub fn uses_front(&self) -> bool {
        self.variant.uses_srnet() || self.variant.uses_maps() || self.relative_depth_weight > 0.0
    }

    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let w = [
            self.sketch_weight,
            self.perceptual_weight,
            self.laplacian_weight,
            self.edge_weight,
            self.normal_weight,
            self.maps_weight,
            self.relative_depth_weight,
        ];
        if w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err("loss: weights must be finite and non-negative".into());
        }
        Ok(())
    }
}

/// The names of the loss terms, in `metrics.csv` order (`loss` = Eq. 6 of the variant).
pub const TERMS: [&str; 11] = [
    "loss",
    "iou",
    "conf_l2",
    "conf_iou",
    "sketch_l1",
    "perceptual",
    "maps",
    "laplacian",
    "edge",
    "normal_consistency",
    "relative_depth",
];

/// What the loss sees of a prediction.
pub struct Predicted {
    /// Soft silhouettes `[B, 6, r, r]`.
    pub silhouettes: Tensor<4>,
    /// Confidence maps `[B, 6, r, r]` (variants with confidence).
    pub confidence: Option<Tensor<4>>,
    /// SR-Net's sketch of the predicted normal map `[B, 1, r, r]` (variants with SR-Net).
    pub sketch: Option<Tensor<4>>,
    /// Front normal map `[B, 3, r, r]`, depth and mask `[B, 1, r, r]` (the
    /// `nd` variant, and the relative depth term).
    pub maps: Option<(Tensor<4>, Tensor<4>, Tensor<4>)>,
    /// The final vertices `[B, V, 3]`.
    pub verts: Tensor<3>,
}

/// The targets, from a batch.
pub struct Targets {
    pub silhouettes: Tensor<4>,
    pub sketch: Tensor<4>,
    /// Eq. 9's inner mask m' and Eq. 10-11's line mask m, `[B, 1, r, r]`.
    pub inner: Tensor<4>,
    pub lines: Tensor<4>,
    pub normal: Tensor<4>,
    pub depth: Tensor<4>,
    pub mask: Tensor<4>,
}

impl Targets {
    /// The targets of a host batch and its tensors `tb` (on `tb`'s device):
    /// the masks m' (the true part, see [`inner_mask`]) and m, and the true
    /// depth map.
    pub fn new(hb: &HostBatch, tb: &TensorBatch) -> Self {
        let (b, r) = (hb.len(), hb.resolution);
        let device = tb.mask.device();
        Self {
            silhouettes: tb.silhouettes.clone(),
            sketch: tb.sketch.clone(),
            inner: mask_tensor(inner_mask(&hb.mask, r), b, r, &device),
            lines: mask_tensor(line_mask(&hb.mask, &hb.sketch, r), b, r, &device),
            normal: tb.normal.clone(),
            depth: Tensor::from_data(TensorData::new(hb.depth.clone(), [b, 1, r, r]), &device),
            mask: tb.mask.clone(),
        }
    }

    /// Completes m' with the predicted mesh's front mask `[B, 1, r, r]`
    /// (no gradient): inside its occluding contour too ([`inner_mask`]).
    pub fn restrict_inner(&mut self, predicted: &Tensor<4>) -> anyhow::Result<()> {
        let [b, _, r, _] = predicted.dims();
        let pm = crate::host::to_host(predicted.clone())?;
        self.inner = self.inner.clone() * mask_tensor(inner_mask(&pm, r), b, r, &predicted.device());
        Ok(())
    }
}

/// Eq. 6 of the variant (what backward runs on) and every term as a
/// one-element tensor, in [`TERMS`] order (`None`: not in the variant).
pub struct SdLoss {
    pub total: Tensor<1>,
    pub terms: Vec<Option<Tensor<1>>>,
}

/// `1 - sum(w a b) / sum(w (a + b - a b))` per (sample, view), averaged.
pub fn weighted_iou_loss(pred: Tensor<4>, target: Tensor<4>, weight: Option<Tensor<4>>) -> Tensor<1> {
    let [b, k, h, w] = pred.dims();
    let inter = pred.clone() * target.clone();
    let union = pred + target - inter.clone();
    let (inter, union) = match weight {
        Some(wt) => (inter * wt.clone(), union * wt),
        None => (inter, union),
    };
    let i = inter.reshape([b * k, h * w]).sum_dim(1);
    let u = union.reshape([b * k, h * w]).sum_dim(1).add_scalar(1e-6);
    (i / u).neg().add_scalar(1.0).mean()
}

/// Eq. 7.
pub fn confidence_l2(pred: Tensor<4>, target: Tensor<4>, conf: Tensor<4>) -> Tensor<1> {
    let err = (pred - target).powi_scalar(2);
    (conf.clone() * err).mean() + conf.neg().add_scalar(1.0).powi_scalar(2).mean()
}

/// Eq. 9: the mean over all pixels of `mask |a - b|`. (Averaged over the
/// image, not over the mask: divided by the mask's area, the term grows
/// when the mask shrinks, and with weight 10 it outweighed the silhouette
/// terms and pushed the mesh out of the true mask in training.)
pub fn masked_l1_image_mean(a: Tensor<4>, b: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    ((a - b).abs() * mask).mean()
}

/// The mean of `|a - b|` over the pixels of `mask` (0 when it is empty): validation's sketch L1 on m'.
pub fn masked_l1(a: Tensor<4>, b: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let n = mask.clone().sum().add_scalar(1e-6);
    ((a - b).abs() * mask).sum() / n
}

/// The depth maps `[B, 1, r, r]` compared up to a shift along the view, as
/// the evaluation's depth error does: per sample, each map less its mean
/// over `mask`, then the mean of `|a - b|` over `mask`; averaged over the batch.
pub fn relative_depth_l1(a: Tensor<4>, b: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let [bsz, c, h, w] = a.dims();
    let flat = |t: Tensor<4>| t.reshape([bsz, c * h * w]);
    let per = |t: Tensor<4>| flat(t).sum_dim(1);
    let n = per(mask.clone()).add_scalar(1e-6);
    let ma = per(a.clone() * mask.clone()) / n.clone();
    let mb = per(b.clone() * mask.clone()) / n.clone();
    let diff = flat(a - b) - (ma - mb);
    ((diff.abs() * flat(mask)).sum_dim(1) / n).mean()
}

/// The loss of a prediction.
pub fn sd_loss(
    p: &Predicted,
    t: &Targets,
    topo: &TemplateTensors,
    vgg: Option<&Vgg16Features>,
    cfg: &SdLossConfig,
) -> SdLoss {
    let v = cfg.variant;
    let mut terms: Vec<Option<Tensor<1>>> = vec![None; TERMS.len()];
    let mut total: Option<Tensor<1>> = None;
    let mut add = |slot: usize, value: Tensor<1>, weight: f64, terms: &mut Vec<Option<Tensor<1>>>| {
        let w = value.clone().mul_scalar(weight);
        total = Some(match total.take() {
            Some(s) => s + w,
            None => w,
        });
        terms[slot] = Some(value);
    };
    if let (true, Some(conf)) = (v.uses_confidence(), &p.confidence) {
        add(2, confidence_l2(p.silhouettes.clone(), t.silhouettes.clone(), conf.clone()), 1.0, &mut terms);
        let iou = weighted_iou_loss(p.silhouettes.clone(), t.silhouettes.clone(), Some(conf.clone().detach()));
        add(3, iou, 1.0, &mut terms);
    } else {
        add(1, weighted_iou_loss(p.silhouettes.clone(), t.silhouettes.clone(), None), 1.0, &mut terms);
    }
    if let (true, Some(sk)) = (v.uses_srnet(), &p.sketch) {
        add(4, masked_l1_image_mean(sk.clone(), t.sketch.clone(), t.inner.clone()), cfg.sketch_weight, &mut terms);
        if let (Some(vgg), true) = (vgg, cfg.perceptual_weight > 0.0) {
            let perc = perceptual(vgg, sk.clone() * t.lines.clone(), t.sketch.clone() * t.lines.clone());
            add(5, perc, cfg.perceptual_weight, &mut terms);
        }
    }
    if let (true, Some((normal, depth, mask))) = (v.uses_maps(), &p.maps) {
        let m = t.mask.clone();
        let nm =
            ((normal.clone() - t.normal.clone()).powi_scalar(2) * m.clone()).sum() / m.clone().sum().add_scalar(1e-6);
        let both = m * mask.clone();
        let dm = ((depth.clone() - t.depth.clone()).powi_scalar(2) * both.clone()).sum() / both.sum().add_scalar(1e-6);
        add(6, nm + dm, cfg.maps_weight, &mut terms);
    }
    if let (true, Some((_, depth, mask))) = (cfg.relative_depth_weight > 0.0, &p.maps) {
        let both = t.mask.clone() * mask.clone().detach();
        add(10, relative_depth_l1(depth.clone(), t.depth.clone(), both), cfg.relative_depth_weight, &mut terms);
    }
    add(7, laplacian_l1(topo, p.verts.clone()), cfg.laplacian_weight, &mut terms);
    add(8, edge_length2(topo, p.verts.clone()), cfg.edge_weight, &mut terms);
    add(9, normal_consistency(topo, p.verts.clone()), cfg.normal_weight, &mut terms);
    let total = total.expect("the regularisers are always there");
    terms[0] = Some(total.clone());
    SdLoss { total, terms }
}

/// A 3x3 erosion (`erode`) or dilation of binary `r x r` masks, per sample
/// (outside the image counts as background).
fn morph(mask: &[f32], r: usize, erode: bool) -> Vec<f32> {
    let rr = r * r;
    let mut out = vec![0f32; mask.len()];
    for (b, o) in out.chunks_mut(rr).enumerate() {
        let m = &mask[b * rr..(b + 1) * rr];
        for i in 0..r {
            for j in 0..r {
                let mut all = true;
                let mut any = false;
                for di in -1i64..=1 {
                    for dj in -1i64..=1 {
                        let (y, x) = (i as i64 + di, j as i64 + dj);
                        let on =
                            y >= 0 && x >= 0 && y < r as i64 && x < r as i64 && m[y as usize * r + x as usize] > 0.5;
                        all &= on;
                        any |= on;
                    }
                }
                o[i * r + j] = if erode { all } else { any } as u8 as f32;
            }
        }
    }
    out
}

/// Eq. 9's inner mask m' is this of the true front mask times this of the
/// predicted one: each eroded by one pixel (3x3), which leaves out both
/// occluding contours and their strokes, so that Eq. 9 asks SR-Net's sketch
/// to match the inner lines where both shapes are (the outline is the
/// silhouette terms' job). Without the predicted mask's part, a mesh could
/// lower Eq. 9 by leaving the true mask (SR-Net draws nothing on
/// background, and the inner sketch is mostly empty): it did, in training.
pub fn inner_mask(mask: &[f32], r: usize) -> Vec<f32> {
    morph(mask, r, true)
}

/// Eq. 10-11's line mask m: the true front mask dilated by one pixel (3x3),
/// or any sketch pixel: it contains every line of the sketch (the outline
/// lies on the mask's border) and little of the background.
pub fn line_mask(mask: &[f32], sketch: &[f32], r: usize) -> Vec<f32> {
    let mut m = morph(mask, r, false);
    for (o, &s) in m.iter_mut().zip(sketch) {
        if s > 0.5 {
            *o = 1.0;
        }
    }
    m
}

/// `[B, 1, r, r]` tensor of a host mask.
pub fn mask_tensor(v: Vec<f32>, b: usize, r: usize, device: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(v, [b, 1, r, r]), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t4(v: Vec<f32>, shape: [usize; 4]) -> Tensor<4> {
        Tensor::from_data(TensorData::new(v, shape), &Device::flex())
    }

    fn val(t: Tensor<1>) -> f64 {
        t.into_scalar::<f32>() as f64
    }

    #[test]
    fn iou_and_confidence_terms_by_hand() {
        // One sample, one view, 2x2: prediction (1, 0.5, 0, 0), target (1, 1, 0, 1).
        let p = t4(vec![1.0, 0.5, 0.0, 0.0], [1, 1, 2, 2]);
        let s = t4(vec![1.0, 1.0, 0.0, 1.0], [1, 1, 2, 2]);
        // inter = 1 + 0.5 = 1.5; union = (1) + (1) + (0) + (1) = 3.
        assert!((val(weighted_iou_loss(p.clone(), s.clone(), None)) - 0.5).abs() < 1e-5);
        // Weights (1, 0, 1, 0.5): inter = 1, union = 1 + 0 + 0 + 0.5 = 1.5.
        let w = t4(vec![1.0, 0.0, 1.0, 0.5], [1, 1, 2, 2]);
        assert!((val(weighted_iou_loss(p.clone(), s.clone(), Some(w.clone()))) - (1.0 - 1.0 / 1.5)).abs() < 1e-5);
        // Eq. 7: errors^2 (0, 0.25, 0, 1) weighted (0, 0, 0, 0.5) -> mean 0.125; (1 - w)^2 = (0, 1, 0, 0.25) -> 0.3125.
        assert!((val(confidence_l2(p, s, w)) - (0.125 + 0.3125)).abs() < 1e-5);
    }

    #[test]
    fn the_nd_maps_term_and_the_total_by_hand() {
        use crate::template::Template;
        let d = Device::flex();
        let t = Template::icosphere(0, 1.0);
        let topo = t.topology(&d);
        // 1x2 images: true mask (1, 1), predicted mask (1, 0).
        let ones = t4(vec![1.0, 1.0], [1, 1, 1, 2]);
        let normal_pred = t4(vec![0.5, 0.0, 0.5, 0.0, 1.0, 0.0], [1, 3, 1, 2]);
        let normal_true = t4(vec![0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [1, 3, 1, 2]);
        let p = Predicted {
            silhouettes: t4(vec![1.0; 12], [1, 6, 1, 2]),
            confidence: None,
            sketch: None,
            maps: Some((normal_pred, t4(vec![3.0, 0.0], [1, 1, 1, 2]), t4(vec![1.0, 0.0], [1, 1, 1, 2]))),
            verts: t.tensor(&d),
        };
        let tg = Targets {
            silhouettes: t4(vec![1.0; 12], [1, 6, 1, 2]),
            sketch: ones.zeros_like(),
            inner: ones.clone(),
            lines: ones.clone(),
            normal: normal_true,
            depth: t4(vec![2.5, 2.0], [1, 1, 1, 2]),
            mask: ones,
        };
        let cfg = SdLossConfig { variant: Variant::Nd, ..SdLossConfig::default() };
        let l = sd_loss(&p, &tg, &topo, None, &cfg);
        // Normals over the true mask (2 pixels): squared errors (0 + 0.25) + (0 + 0.25) + (0.25 + 0.25)
        // over the channels = 1.0, / 2 pixels; depth where both masks are (1 pixel): 0.5^2 = 0.25.
        let maps = val(l.terms[6].clone().unwrap());
        assert!((maps - (0.5 + 0.25)).abs() < 1e-6, "{maps}");
        // Perfect silhouettes: the IoU term is 0; the total adds the weighted regularisers.
        assert!(val(l.terms[1].clone().unwrap()).abs() < 1e-5);
        let reg = 5.0 * val(l.terms[7].clone().unwrap())
            + 0.2 * val(l.terms[8].clone().unwrap())
            + 0.3 * val(l.terms[9].clone().unwrap());
        assert!((val(l.total) - (maps + reg)).abs() < 1e-5);
        assert!(l.terms[2].is_none() && l.terms[4].is_none(), "no confidence or sketch terms in nd");
        assert!(l.terms[10].is_none(), "the relative depth term is off by default");
        // With its weight, the relative depth joins any variant: where both masks are (1 pixel) it is 0.
        let cfg = SdLossConfig { variant: Variant::Baseline, relative_depth_weight: 2.0, ..SdLossConfig::default() };
        let l = sd_loss(&p, &tg, &topo, None, &cfg);
        assert!(val(l.terms[10].clone().unwrap()).abs() < 1e-6 && l.terms[6].is_none());
    }

    #[test]
    fn relative_depth_by_hand() {
        // Two samples of 1x3. The first is the truth shifted by 0.7 along the view: no error.
        // The second, over its mask (1, 1, 0): a - mean (-0.1, 0.1), b - mean (-0.5, 0.5): |0.4| + |0.4| over 2.
        let a = t4(vec![1.7, 2.7, 3.7, 0.2, 0.4, 9.0], [2, 1, 1, 3]);
        let b = t4(vec![1.0, 2.0, 3.0, 0.0, 1.0, 0.0], [2, 1, 1, 3]);
        let m = t4(vec![1.0, 1.0, 1.0, 1.0, 1.0, 0.0], [2, 1, 1, 3]);
        assert!((val(relative_depth_l1(a, b, m)) - (0.0 + 0.4) / 2.0).abs() < 1e-5);
    }

    #[test]
    fn masked_l1_and_masks_by_hand() {
        let a = t4(vec![0.2, 0.9, 0.4, 0.0], [1, 1, 2, 2]);
        let b = t4(vec![0.0, 1.0, 1.0, 0.0], [1, 1, 2, 2]);
        let m = t4(vec![1.0, 1.0, 0.0, 0.0], [1, 1, 2, 2]);
        assert!((val(masked_l1(a.clone(), b.clone(), m.clone())) - (0.2 + 0.1) / 2.0).abs() < 1e-5);
        assert!((val(masked_l1_image_mean(a, b, m)) - (0.2 + 0.1) / 4.0).abs() < 1e-5);
        // A 5x5 mask with a 3x3 square: erosion keeps its centre, dilation grows it to 5x5.
        let r = 5;
        let mut sq = vec![0f32; r * r];
        for i in 1..4 {
            for j in 1..4 {
                sq[i * r + j] = 1.0;
            }
        }
        let inner = inner_mask(&sq, r);
        assert_eq!(inner.iter().sum::<f32>(), 1.0);
        assert_eq!(inner[2 * r + 2], 1.0);
        let mut sketch = vec![0f32; r * r];
        sketch[0] = 1.0;
        let lines = line_mask(&sq, &sketch, r);
        assert_eq!(lines.iter().sum::<f32>(), 25.0);
        assert!(lines.iter().zip(&sketch).all(|(&m, &s)| m >= s), "m contains every sketch line");
    }
}
