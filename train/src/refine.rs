//! Test-time refinement (DESIGN.md section 6): a
//! predicted mesh's vertices moved by Adam against what is known at
//! inference, the front view alone. The terms are those of training
//! (Eq. 6-14) restricted to that view:
//! * the IoU loss of the antialiased front silhouette against the
//!   drawing's mask (no size bias: `npr/src/render/antialias.rs`);
//! * Eq. 9: the frozen SR-Net's sketch of the mesh's front normal map
//!   against the drawing, on the inner mask m' (the drawing's mask and the
//!   mesh's own, each eroded by a pixel), when an SR-Net is given;
//! * Eq. 12-14 on the mesh's own topology;
//! * a normal prior: the front normal map of the silhouette's inflation
//!   (the caller's prior mesh), where both meshes cover the drawing;
//! * the five unseen views: the IoU loss of the antialiased silhouettes in
//!   the other five training views against a guide mesh's hard ones (the
//!   network's prediction), when refinement starts from the inflation
//!   ([`Start::Inflation`]) or keeps a prediction's unseen views;
//! * the guide's front depth, each map less its mean, where the drawing and
//!   both meshes cover a pixel (the parts' relative depth).
//!
//! With a learned model `rdsr-infer` refines the drawing's inflation with
//! the network's mesh as the guide: on the four-legs test split 39.9
//! degrees of normal distance, against 41.0 for the inflation and 43.9 for
//! the network's mesh refined through the front view alone
//! (`tests/bench/results/learning.md` section 10).
//!
//! Eq. 10-11 (the perceptual term on the line mask m) are left out: the CPU
//! presets have no VGG16 weights (`vgg_weights = ""`), and random frozen
//! features would pull the mesh towards an arbitrary image statistic.
//! Sketch2Mesh (Guillard et al. 2021) refines against silhouettes alone;
//! the learned sketch renderer is what adds the inner strokes.

use crate::fit::Offsets;
use crate::host::{points, positions_tensor, to_host, xyz};
use crate::losses::regular::{edge_length2, laplacian_l1, normal_consistency};
use crate::losses::sd::{
    inner_mask, mask_tensor, masked_l1, masked_l1_image_mean, relative_depth_l1, weighted_iou_loss,
};
use crate::losses::sr::channel;
use crate::nets::unet::{SrNet, SKETCH};
use crate::render::{vertex_normals, Renderer};
use crate::template::{Template, TemplateTensors};
use anyhow::{anyhow, bail, Result};
use burn::module::{Module, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use glam::DVec3;
use rdsr_formats::frame::frame_cameras;
use rdsr_npr::render::silhouette::SilhouetteConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What refinement does. The weights are the paper's (DESIGN.md section 6:
/// the sketch term x 10, Laplacian x 5, edge length x 0.2, normal
/// consistency x 0.3) against the silhouette's IoU loss x 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineConfig {
    /// Adam steps (0: no refinement).
    pub steps: usize,
    pub learning_rate: f64,
    /// Pixels of the front silhouette (square); the input's size must be a multiple.
    pub silhouette_resolution: usize,
    pub silhouette_weight: f64,
    pub sketch_weight: f64,
    pub laplacian_weight: f64,
    pub edge_weight: f64,
    pub normal_weight: f64,
    /// The front normal map of a prior mesh for the same drawing (the
    /// silhouette's inflation, `infer::inflate`) as a target: masked L1 of
    /// the two normal maps at `normal_prior_resolution`, where both
    /// meshes and the drawing cover a pixel. Shape from silhouette's
    /// roundness prior (Igarashi et al. 1999's Teddy; Monster Mash): a rim's
    /// normal is perpendicular to the view, and a thin part is round, not a
    /// fin. 0 turns it off. x 0.1 at 32x32 lowered every error on the
    /// four-legs validation split (normal distance 46.7 to 46.1 degrees,
    /// Chamfer-L2 8.03e-3 to 7.89e-3); x 0.3 and x 1 were worse on the
    /// normals (`tests/bench/results/learning.md` section 9).
    pub normal_prior_weight: f64,
    /// Pixels of the normal prior's maps (square; the input's size must be
    /// a multiple). At SR-Net's resolution (32 for the CPU presets) the
    /// sketch term's front render serves it too, at no extra cost; 64 and
    /// 128 gained 0.5 and 0.8 degrees more on validation for 40% more time a
    /// drawing (a second front render and its backward each step).
    pub normal_prior_resolution: usize,
    /// Eq. 12-13 on the displacement from the starting mesh (a smooth
    /// deformation that keeps the prediction's own detail) instead of on
    /// the mesh (which also smooths and shrinks what it was given).
    pub regularise_displacement: bool,
    /// Which mesh refinement moves when the reconstruction is a learned
    /// model's: its own ([`Start::Prediction`]) or the drawing's inflation,
    /// guided in the unseen views by it ([`Start::Inflation`]). The
    /// baselines (inflation, sphere) are refined from themselves.
    pub start: Start,
    /// Weight of the five unseen views' IoU loss against the guide mesh's
    /// hard silhouettes (0: off); the term is on when the caller gives a
    /// guide ([`Run::guide`]: `rdsr-infer` gives a learned model's mesh).
    /// On the four-legs validation split, from the inflation: x 0 scored
    /// 40.7 degrees of normal distance (the inflation 40.5), x 0.1-0.5
    /// 39.5-39.9, x 1 40.4 and x 2 41.2; x 0.25 had the best Chamfer-L2 and
    /// F-scores too (`tests/bench/results/learning.md` section 10).
    pub views_weight: f64,
    /// Pixels of the unseen views' silhouettes (square).
    pub views_resolution: usize,
    /// Weight of the guide mesh's front depth as a target: the masked L1
    /// of the two front depth maps, each less its mean, where the drawing
    /// and both meshes cover a pixel, at `normal_prior_resolution` (the
    /// relative depth of the parts, which the inflation puts in one plane).
    /// 0 turns it off; on when the caller gives a guide. On the four-legs
    /// validation split x 1 lowered the normal distance by 0.24 degrees
    /// and the depth error by 1.4%; x 3 and x 10 did not help, nor did
    /// 64x64 maps or masks eroded by a pixel (`tests/bench/results/learning.md`
    /// section 10).
    pub depth_weight: f64,
}

/// The mesh test-time refinement starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// The reconstruction (SD-Net's mesh, the inflation, the sphere).
    Prediction,
    /// The Poisson inflation of the drawing's silhouette, with the
    /// reconstruction as the guide of the five unseen views: the
    /// inflation's round cross-sections (Teddy's prior: a rim's normal is
    /// perpendicular to the view) and the network's depth extent.
    #[default]
    Inflation,
}

/// The default number of steps of `--refine` with `--method sdnet`: on the
/// four-legs validation split 100 beat 50 on every metric but the depth
/// error, 80 came within 0.004 of 100 on every metric, and 200 add
/// nothing; 80 keeps a drawing under 2 s on 2 cores, where 100 did not
/// always (`tests/bench/results/refine.md` has the metrics against N on
/// the test split and the times).
pub const DEFAULT_STEPS: usize = 80;

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            steps: DEFAULT_STEPS,
            learning_rate: 5e-3,
            silhouette_resolution: 128,
            silhouette_weight: 1.0,
            sketch_weight: 10.0,
            laplacian_weight: 5.0,
            edge_weight: 0.2,
            normal_weight: 0.3,
            normal_prior_weight: 0.1,
            normal_prior_resolution: 32,
            regularise_displacement: true,
            start: Start::Inflation,
            views_weight: 0.25,
            views_resolution: 64,
            depth_weight: 1.0,
        }
    }
}

impl RefineConfig {
    /// The config of a TOML file (`--refine-config`): any of the fields,
    /// the others at their defaults; an unknown key is an error.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))
    }
}

/// A refined mesh: the new positions (same faces), their unit vertex
/// normals, and the loss before each step and after the last.
pub struct Refined {
    pub positions: Vec<DVec3>,
    pub normals: Vec<DVec3>,
    pub losses: Vec<f64>,
}

/// What one refinement does beyond the refiner's config.
#[derive(Default)]
pub struct Run<'a> {
    /// Steps instead of the config's.
    pub steps: Option<usize>,
    /// The normal prior's mesh (positions, faces), when the prior is on.
    pub prior: Option<(&'a [DVec3], &'a [[u32; 3]])>,
    /// The guide mesh of the unseen views (positions, faces); none: the term is off.
    pub guide: Option<(&'a [DVec3], &'a [[u32; 3]])>,
    /// Called with (step, steps) before each step and after the last; false
    /// stops the refinement with [`Cancelled`] (a superseded request).
    pub progress: Option<&'a (dyn Fn(usize, usize) -> bool + Sync)>,
}

/// SR-Net's sketch of a mesh's front normal map: `resolution x resolution`
/// values in [0, 1], row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct SrSketch {
    pub values: Vec<f32>,
    pub resolution: usize,
}

/// Why there is no SR-Net sketch of a mesh, in words (the preview's and
/// the page's note beside the mesh).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct NoSketch(pub String);

/// A refinement stopped by its progress callback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled")]
pub struct Cancelled;

/// The frozen SR-Net of the sketch term, on the refiner's autodiff device.
struct Sketcher {
    net: SrNet,
    resolution: usize,
}

/// A refiner: its config, the autodiff device and the optional SR-Net.
pub struct Refiner {
    pub config: RefineConfig,
    device: Device,
    sketcher: Option<Sketcher>,
    /// The SR-Net run folder of the sketch term.
    pub sr_run: Option<PathBuf>,
}

impl Refiner {
    /// A refiner on Burn's CPU backend with autodiff; `sr_run` (an
    /// `rdsr-train sr` run folder) adds the sketch term.
    pub fn new(config: RefineConfig, sr_run: Option<&Path>) -> Result<Self> {
        if config.silhouette_resolution == 0 || !(config.learning_rate > 0.0) {
            bail!("refinement needs a silhouette resolution > 0 and a learning rate > 0");
        }
        let device = crate::backend::Backend::Flex.device().autodiff();
        let sketcher = match sr_run {
            Some(run) => {
                let (cfg, net) = crate::tasks::sr::load_run_on(run, &device)
                    .map_err(|e| anyhow!("the SR-Net of --refine ({}): {e:#}", run.display()))?;
                // Frozen: BatchNorm uses its running statistics, and no
                // parameter takes a gradient; the activations still carry one.
                Some(Sketcher { net: net.freeze(), resolution: cfg.model.resolution })
            }
            None => None,
        };
        Ok(Self { config, device, sketcher, sr_run: sr_run.map(Path::to_path_buf) })
    }

    /// Whether the sketch term is on (the drawing's strokes are read).
    pub fn uses_sketch(&self) -> bool {
        self.sketcher.is_some()
    }

    /// The frozen SR-Net's sketch (`r x r` in [0, 1], SR-Net's resolution)
    /// of any mesh's front normal map (in the front frame), or why there is none.
    pub fn sketch_of(&self, positions: &[DVec3], faces: &[[u32; 3]]) -> std::result::Result<SrSketch, NoSketch> {
        let s = self.sketcher.as_ref().ok_or_else(|| NoSketch("refinement has no SR-Net (--sr RUN)".into()))?;
        let front = front_camera(s.resolution);
        let err = |e: anyhow::Error| NoSketch(e.to_string());
        let renderer = Renderer::new(
            positions.len(),
            faces.to_vec(),
            &[front.clone()],
            &front,
            SilhouetteConfig::default(),
            &self.device,
        )
        .map_err(err)?;
        let f = renderer.front(positions_tensor(positions, &self.device)).map_err(err)?;
        let values = to_host(channel(&s.net.forward(f.normal), SKETCH)).map_err(err)?;
        Ok(SrSketch { values, resolution: s.resolution })
    }

    /// Whether the normal prior is on (a prior mesh is wanted).
    pub fn uses_normal_prior(&self) -> bool {
        self.config.normal_prior_weight > 0.0
    }

    /// Refines a mesh in the front camera's frame against a drawing's
    /// sketch and mask (`size x size` L8, 255 = line / object), as `run`
    /// says (steps, the normal prior's mesh, progress).
    pub fn refine(
        &self,
        positions: &[DVec3],
        faces: &[[u32; 3]],
        sketch: &[u8],
        mask: &[u8],
        size: usize,
        run: &Run<'_>,
    ) -> Result<Refined> {
        let c = &RefineConfig { steps: run.steps.unwrap_or(self.config.steps), ..self.config.clone() };
        let (rs, rk) =
            (c.silhouette_resolution, self.sketcher.as_ref().map_or(c.silhouette_resolution, |s| s.resolution));
        if sketch.len() != size * size || mask.len() != size * size {
            bail!("the sketch and mask must be {size}x{size}");
        }
        if !size.is_multiple_of(rs) || !size.is_multiple_of(rk) {
            bail!("the input's {size}x{size} is not a multiple of the refinement's {rs}x{rs} or SR-Net's {rk}x{rk}");
        }
        let template = Template::from_mesh(positions, faces).map_err(|e| anyhow!("refinement: {e}"))?;
        let t = self.targets(c, &template, Drawing { sketch, mask, size }, run)?;
        let ad = &self.device;
        let mut model = Offsets { delta: Param::from_tensor(Tensor::zeros([1, template.vertex_count(), 3], ad)) };
        let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
        let mut losses = Vec::with_capacity(c.steps + 1);
        for step in 0..=c.steps {
            let loss = self.loss(c, &t, &model)?;
            let value = loss.clone().into_scalar::<f32>() as f64;
            if !value.is_finite() {
                bail!("refinement: the loss is {value} at step {step}");
            }
            losses.push(value);
            if let Some(progress) = run.progress {
                if !progress(step, c.steps) {
                    return Err(Cancelled.into());
                }
            }
            if step == c.steps {
                break;
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(c.learning_rate, model, grads);
        }
        let verts = t.base + model.delta.val();
        let normals = vertex_normals(verts.clone(), &t.topo.corners);
        Ok(Refined { positions: points(&to_host(verts)?), normals: points(&to_host(normals)?), losses })
    }

    /// Everything a refinement compares the mesh with, rendered once before
    /// its steps: the drawing's mask and sketch at the renderers'
    /// resolutions, the normal prior's and the guide's front maps, and the
    /// guide's hard silhouettes in the five unseen views (the drawing's
    /// size was checked by [`Self::refine`]).
    fn targets(&self, c: &RefineConfig, template: &Template, drawing: Drawing<'_>, run: &Run<'_>) -> Result<Targets> {
        let Drawing { sketch, mask, size } = drawing;
        let prior = run.prior;
        let rs = c.silhouette_resolution;
        let rk = self.sketcher.as_ref().map_or(rs, |s| s.resolution);
        let ad = &self.device;
        let nv = template.vertex_count();
        let soft = SilhouetteConfig::default();
        let renderer = Renderer::new(nv, template.faces.clone(), &[front_camera(rs)], &front_camera(rk), soft, ad)?;
        let topo = template.topology(ad);
        let base = template.tensor(ad);
        let target_mask = mask_tensor(crate::data::reduce_l8(mask, size, rs, false), 1, rs, ad);
        let sketch_target = self.sketcher.as_ref().map(|s| {
            let r = s.resolution;
            let m = crate::data::reduce_l8(mask, size, r, false);
            let inner = inner_mask(&m, r);
            (mask_tensor(crate::data::reduce_l8(sketch, size, r, true), 1, r, ad), inner)
        });
        let rp = c.normal_prior_resolution;
        // The front maps at rp: the normal prior's and the guide's depth.
        let depth_on = c.depth_weight > 0.0 && run.guide.is_some();
        if (self.uses_normal_prior() || depth_on) && (rp == 0 || !size.is_multiple_of(rp)) {
            bail!("the input's {size}x{size} is not a multiple of the front maps' {rp}x{rp} (normal_prior_resolution)");
        }
        let drawn_at_rp = crate::data::reduce_l8(mask, size, rp, false);
        let normal_prior = match prior.filter(|_| self.uses_normal_prior()) {
            Some((p, f)) => {
                let front = front_camera(rp);
                let r = Renderer::new(p.len(), f.to_vec(), &[front.clone()], &front, soft, ad)?;
                let target = r.front(positions_tensor(p, ad))?;
                let both: Vec<f32> = drawn_at_rp.iter().zip(to_host(target.mask)?).map(|(a, b)| a * b).collect();
                Some((target.normal.detach(), both))
            }
            None if self.uses_normal_prior() => bail!("the normal prior is on but no prior mesh was given"),
            None => None,
        };
        let unseen = match run.guide.filter(|_| c.views_weight > 0.0) {
            Some((gp, gf)) => {
                let rv = c.views_resolution;
                if rv == 0 {
                    bail!("views_resolution must be > 0");
                }
                let cams = frame_cameras(rv as u32)[1..].to_vec();
                let guide = Renderer::new(gp.len(), gf.to_vec(), &cams, &cams[0], soft, ad)?;
                let hard: Vec<f32> = guide.hard_silhouettes(&xyz(gp), 1)?.iter().map(|&h| h as u8 as f32).collect();
                let target = Tensor::from_data(TensorData::new(hard, [1, cams.len(), rv, rv]), ad);
                Some((Renderer::new(nv, template.faces.clone(), &cams, &cams[0], soft, ad)?, target))
            }
            None => None,
        };
        let depth_guide = match run.guide.filter(|_| depth_on) {
            Some((gp, gf)) => {
                let front = front_camera(rp);
                let g = Renderer::new(gp.len(), gf.to_vec(), &[front.clone()], &front, soft, ad)?
                    .front(positions_tensor(gp, ad))?;
                let both: Vec<f32> = drawn_at_rp.iter().zip(to_host(g.mask)?).map(|(a, b)| a * b).collect();
                Some((g.depth.detach(), both))
            }
            None => None,
        };
        // The front render at rp: the sketch term's when rp is SR-Net's resolution, else its own.
        let at_rp = normal_prior.is_some() || depth_guide.is_some();
        let own_front = match at_rp && rp != rk {
            true => Some(Renderer::new(nv, template.faces.clone(), &[front_camera(rp)], &front_camera(rp), soft, ad)?),
            false => None,
        };
        Ok(Targets {
            renderer,
            topo,
            base,
            mask: target_mask,
            sketch: sketch_target,
            normal_prior,
            depth_guide,
            unseen,
            own_front,
            at_rp,
            rp,
            rk,
        })
    }

    /// The loss of the mesh `model` moves the start to, against `t`: the
    /// front silhouette, the sketch term, the normal prior, the guide's
    /// depth and unseen views, and Eq. 12-14, in that order.
    fn loss(&self, c: &RefineConfig, t: &Targets, model: &Offsets) -> Result<Tensor<1>> {
        let (ad, rp) = (&self.device, t.rp);
        let verts = t.base.clone() + model.delta.val();
        let sil = t.renderer.silhouettes(verts.clone())?;
        let mut loss = weighted_iou_loss(sil, t.mask.clone(), None).mul_scalar(c.silhouette_weight);
        // One front render serves the sketch term and a prior at SR-Net's resolution.
        let shared = self.sketcher.is_some() || (t.at_rp && rp == t.rk);
        let front = if shared { Some(t.renderer.front(verts.clone())?) } else { None };
        if let (Some(s), Some((target, inner)), Some(f)) = (&self.sketcher, &t.sketch, &front) {
            let r = s.resolution;
            // m': both masks eroded by a pixel (Eq. 9), as in training.
            let own = inner_mask(&to_host(f.mask.clone())?, r);
            let m: Vec<f32> = inner.iter().zip(&own).map(|(a, b)| a * b).collect();
            let drawn = channel(&s.net.forward(f.normal.clone()), SKETCH);
            let term = masked_l1_image_mean(drawn, target.clone(), mask_tensor(m, 1, r, ad));
            loss = loss + term.mul_scalar(c.sketch_weight);
        }
        let fp = match (&t.own_front, &front) {
            (Some(own), _) => Some(own.front(verts.clone())?),
            (None, Some(f)) if t.at_rp => Some(f.clone()),
            _ => None,
        };
        let own_mask = match &fp {
            Some(f) => to_host(f.mask.clone())?,
            None => Vec::new(),
        };
        if let (Some((target, both)), Some(f)) = (&t.normal_prior, &fp) {
            let m: Vec<f32> = both.iter().zip(&own_mask).map(|(a, b)| a * b).collect();
            let term = masked_l1(f.normal.clone(), target.clone(), mask_tensor(m, 1, rp, ad));
            loss = loss + term.mul_scalar(c.normal_prior_weight);
        }
        if let (Some((target, both)), Some(f)) = (&t.depth_guide, &fp) {
            let m = mask_tensor(both.iter().zip(&own_mask).map(|(a, b)| a * b).collect(), 1, rp, ad);
            let term = relative_depth_l1(f.depth.clone(), target.clone(), m);
            loss = loss + term.mul_scalar(c.depth_weight);
        }
        if let Some((own, target)) = &t.unseen {
            let term = weighted_iou_loss(own.silhouettes(verts.clone())?, target.clone(), None);
            loss = loss + term.mul_scalar(c.views_weight);
        }
        let smooth = if c.regularise_displacement { model.delta.val() } else { verts.clone() };
        Ok(loss
            + laplacian_l1(&t.topo, smooth.clone()).mul_scalar(c.laplacian_weight)
            + edge_length2(&t.topo, smooth).mul_scalar(c.edge_weight)
            + normal_consistency(&t.topo, verts).mul_scalar(c.normal_weight))
    }
}

/// A drawing as refinement reads it: `size x size` L8 sketch and mask.
#[derive(Clone, Copy)]
struct Drawing<'a> {
    sketch: &'a [u8],
    mask: &'a [u8],
    size: usize,
}

/// What [`Refiner::targets`] builds for the steps of one refinement.
struct Targets {
    /// The front silhouette at the refinement's resolution, and the front maps at SR-Net's.
    renderer: Renderer,
    topo: TemplateTensors,
    /// The starting positions `[1, V, 3]`.
    base: Tensor<3>,
    /// The drawing's mask at the silhouette's resolution.
    mask: Tensor<4>,
    /// The drawing's sketch at SR-Net's resolution and its inner mask m' (the sketch term).
    sketch: Option<(Tensor<4>, Vec<f32>)>,
    /// The prior mesh's front normal map, and where it and the drawing cover.
    normal_prior: Option<(Tensor<4>, Vec<f32>)>,
    /// The guide's front depth, and where it and the drawing cover.
    depth_guide: Option<(Tensor<4>, Vec<f32>)>,
    /// The mesh's renderer of the five unseen views and the guide's hard silhouettes there.
    unseen: Option<(Renderer, Tensor<4>)>,
    /// The mesh's own front render at the front maps' resolution, when it is not SR-Net's.
    own_front: Option<Renderer>,
    /// Whether a term needs the front maps at `rp`.
    at_rp: bool,
    /// The front maps' resolution (`normal_prior_resolution`) and SR-Net's.
    rp: usize,
    rk: usize,
}

/// The training data's front camera (the first of the six) at `r x r` pixels.
fn front_camera(r: usize) -> rdsr_formats::Camera {
    rdsr_formats::frame::front_camera(r as u32)
}
