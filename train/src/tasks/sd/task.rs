//! `rdsr-train sd`: the mesh generator (the paper's Sec. 3.2-3.4, DESIGN.md
//! section 6) as a [`Task`] of the engine. One composite model, one
//! optimiser: SD-Net deforms the template sphere, DM-Net adds detail along
//! the normals of the front-facing vertices, and the confidence net weighs
//! the silhouette loss. The frozen SR-Net (from an `rdsr-train sr` run)
//! and VGG16 turn the predicted normal map into the sketch terms. The loss
//! is Eq. 6-14 of the chosen ablation variant ([`crate::losses::sd`]).
//!
//! This file is the training task; the config, the model and the inference
//! are beside it ([`super::config`], [`super::model`], [`super::infer`]).

use super::config::SdConfig;
use super::model::{Context, Prediction, SdModel};
use crate::batch::TensorBatch;
use crate::data::{HostBatch, Split};

use crate::engine::run::{self, validation_batches, RunOptions, RunSummary};
use crate::engine::{checkpoint, draw_device, on_device, Init, Metrics, Task, Terms};
use crate::host::{points, scalar, to_host};
use crate::location::{level_meshes, Location};
use crate::losses::sd::{masked_l1, sd_loss, Predicted, Targets, TERMS};
use crate::losses::sr::channel;
use crate::nets::resnet::ResNet;
use crate::nets::sdnet::SdNet;
use crate::nets::unet::{SrNet, SKETCH};
use crate::nets::vgg::Vgg16Features;
use crate::nets::weights::WeightsProvenance;
use anyhow::{anyhow, bail, Context as _, Result};
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use rdsr_formats::measure::mask_extent::{mask_extent, median};
use rdsr_formats::measure::metrics::{compare_meshes, depth_error, mask_iou, CompareConfig, DepthMap};
use rdsr_formats::measure::truth::{ground_truth, LevelMeshes};
use rdsr_formats::Mesh;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// What the loss needs beside the model, built by [`Task::init`]: the
/// template with its renderer, and the frozen networks of the variant
/// (`None` where it needs none).
pub struct SdFrozen {
    pub ctx: Context,
    pub sr: Option<SrNet>,
    pub vgg: Option<Vgg16Features>,
}

/// The mesh generator's task.
pub struct SdTask {
    pub config: SdConfig,
    /// The `rdsr-train sr` run of the frozen SR-Net (needed by the variants
    /// with SR-Net; used for validation's sketch L1 when given).
    pub sr_run: Option<PathBuf>,
    /// OUT of the shards (the level meshes of the normal distance).
    pub root: Location,
    /// The median extent of the train masks (pixels at 128x128) and the
    /// samples it was measured on, recorded in `run.json` (measured when the
    /// loop checks the splits, on the train split it opened).
    pub median_extent: std::sync::OnceLock<(f64, usize)>,
    /// Level meshes for validation, loaded once.
    level_meshes: Mutex<Option<LevelMeshes>>,
    /// Whether validation has said that it cannot read the level meshes.
    no_truth_warned: std::sync::atomic::AtomicBool,
}

/// Validation metric names, in `metrics.csv` order.
pub const METRICS: [&str; 7] =
    ["loss", "silhouette_iou", "depth_error", "mask_iou", "normal_distance_deg", "sketch_l1_inner", "depth_pixels"];

/// Surface points per mesh for the validation's normal distance.
const VAL_POINTS: usize = 2000;

impl SdTask {
    pub fn new(config: SdConfig, sr_run: Option<PathBuf>, root: Location) -> Self {
        Self {
            config,
            sr_run,
            root,
            median_extent: std::sync::OnceLock::new(),
            level_meshes: Mutex::new(None),
            no_truth_warned: Default::default(),
        }
    }

    /// The prediction of a batch and its loss, on the model's device.
    fn forward(
        &self,
        model: &SdModel,
        frozen: &SdFrozen,
        hb: &HostBatch,
        want_front: bool,
    ) -> Result<(Prediction, crate::losses::sd::SdLoss, Option<crate::render::FrontRender>, Option<Tensor<4>>)> {
        let ctx = &frozen.ctx;
        let device = model.sd.head.weight.device();
        let tb = TensorBatch::new(hb, &device);
        let mut targets = Targets::new(hb, &tb);
        // Validation's sketch L1 is on the true inner mask alone.
        let true_inner = targets.inner.clone();
        let p = ctx.predict(model, tb.sketch.clone(), tb.mask.clone());
        let silhouettes = ctx.renderer.silhouettes(p.verts.clone())?;
        let front =
            if want_front || self.config.loss.uses_front() { Some(ctx.renderer.front(p.verts.clone())?) } else { None };
        let sketch = match (&front, &frozen.sr) {
            (Some(f), Some(sr)) => Some(channel(&sr.forward(f.normal.clone()), SKETCH)),
            _ => None,
        };
        if let Some(f) = &front {
            targets.restrict_inner(&f.mask)?;
        }
        let pred = Predicted {
            silhouettes,
            confidence: p.confidence.clone(),
            sketch: sketch.clone(),
            maps: front.as_ref().map(|f| (f.normal.clone(), f.depth.clone(), f.mask.clone())),
            verts: p.verts.clone(),
        };
        let loss = sd_loss(&pred, &targets, &ctx.topo, frozen.vgg.as_ref(), &self.config.loss);
        let sketch_inner = sketch.map(|s| masked_l1(s, targets.sketch, true_inner));
        Ok((p, loss, front, sketch_inner.map(|t| t.reshape([1, 1, 1, 1]))))
    }

    /// The loss of a batch with every term as a tensor.
    pub fn loss(&self, model: &SdModel, frozen: &SdFrozen, hb: &HostBatch) -> Result<crate::losses::sd::SdLoss> {
        Ok(self.forward(model, frozen, hb, false)?.1)
    }

    /// The ground-truth meshes of these samples in their front frames, from
    /// the level meshes under `root` (each read once, then kept).
    fn ground_truths(&self, metas: &[&rdsr_formats::meta::SampleMeta]) -> Vec<Result<Mesh>> {
        let mut cache = self.level_meshes.lock().unwrap();
        let have = cache.get_or_insert_with(BTreeMap::new);
        let wanted: BTreeMap<String, String> = metas
            .iter()
            .filter(|m| !have.contains_key(&m.level_mesh))
            .map(|m| (m.level_mesh.clone(), m.level_sha256.clone()))
            .collect();
        if !wanted.is_empty() {
            have.extend(level_meshes(&self.root, &wanted));
        }
        metas.iter().map(|m| ground_truth(m, have)).collect()
    }
}

/// The median front-mask extent (pixels at the shards' size) over a split's samples.
pub fn split_median_extent(split: &Split) -> Result<(f64, usize)> {
    let mut extents = Vec::new();
    for s in &split.shards {
        let raw = crate::data::open_shard(s, false)?;
        for r in raw {
            let d = r.decode(&s.path)?;
            if let Some(e) = mask_extent(&d.mask, d.width as usize) {
                extents.push(e as f64);
            }
        }
    }
    let n = extents.len();
    let m = median(&mut extents).ok_or_else(|| anyhow!("the train split has no sample with a mask"))?;
    Ok((m, n))
}

/// The SR-Net run's identity, recorded in `run.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SrRunInfo {
    pub run: String,
    pub resolution: usize,
    pub checkpoint: String,
    pub model_sha256: String,
}

impl Task for SdTask {
    type Model = SdModel;
    type Frozen = SdFrozen;
    type Config = SdConfig;

    fn name(&self) -> &'static str {
        "sd"
    }
    fn title(&self) -> String {
        let r = self.config.model.resolution;
        format!("SD-Net {r}x{r}, {}", self.config.loss.variant.name())
    }
    fn config(&self) -> &Self::Config {
        &self.config
    }
    fn terms(&self) -> Vec<&'static str> {
        TERMS.to_vec()
    }
    fn metrics(&self) -> Vec<&'static str> {
        METRICS.to_vec()
    }
    fn headline(&self) -> Vec<&'static str> {
        vec!["silhouette_iou", "depth_error", "normal_distance_deg", "sketch_l1_inner"]
    }
    fn check_splits(&self, train: &Split, _val: &Split, _warnings: &mut Vec<String>) -> Result<()> {
        if !train.has_sketches {
            bail!("the train shards have no sketches (run the NPR stage, `make sketches`, then `make render`): SD-Net learns from sketches");
        }
        if train.samples() == 0 {
            bail!("no train samples (check --categories)");
        }
        if self.median_extent.get().is_none() {
            let _ = self.median_extent.set(split_median_extent(train)?);
        }
        Ok(())
    }
    fn init(&self, device: &Device) -> Result<Init<SdModel, SdFrozen>> {
        let cfg = self.config.clone();
        cfg.validate().map_err(|e| anyhow!("config: {e}"))?;
        let mut warnings = Vec::new();
        // Weights in a fixed order: the model, then the frozen VGG16 (random
        // without a file), then the SR-Net checkpoint (loaded).
        // Drawn on the host (seeded by the session) and moved: the same
        // weights on every backend.
        let host = draw_device(device);
        let (trunk, resnet_prov) = ResNet::from_config(&cfg.model.sdnet.resnet, &host)?;
        let mut model = SdModel::new(&cfg, &host);
        model.sd = SdNet::with_trunk(&cfg.model.sdnet, trunk, &host);
        let model = on_device(model, device);
        if let Some(w) = &resnet_prov.warning {
            warnings.push(w.clone());
        }
        let v = cfg.loss.variant;
        let (vgg, vgg_prov): (Option<Vgg16Features>, Option<WeightsProvenance>) = if v.uses_srnet() {
            let (vgg, prov) = Vgg16Features::from_config(&cfg.loss.vgg_weights, &host)?;
            if let Some(w) = &prov.warning {
                warnings.push(w.clone());
            }
            (Some(on_device(vgg, device).freeze()), Some(prov))
        } else {
            (None, None)
        };
        let (sr, sr_info) = match &self.sr_run {
            Some(run) => {
                let (sr_cfg, sr) = crate::tasks::sr::load_run_on(run, device)
                    .with_context(|| format!("loading the frozen SR-Net from {}", run.display()))?;
                if sr_cfg.model.resolution != cfg.model.resolution {
                    bail!(
                        "{}: SR-Net was trained at {r}x{r}, but SD-Net renders at {s}x{s}: train SR-Net with \
                         model.resolution = {s} (or set the SD config's model.resolution = {r})",
                        run.display(),
                        r = sr_cfg.model.resolution,
                        s = cfg.model.resolution
                    );
                }
                let dir = checkpoint::latest(run)?.ok_or_else(|| anyhow!("{}: no checkpoint", run.display()))?;
                let bytes = std::fs::read(dir.join("model.bpk")).with_context(|| format!("{}", dir.display()))?;
                let info = SrRunInfo {
                    run: run.display().to_string(),
                    resolution: sr_cfg.model.resolution,
                    checkpoint: dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                    model_sha256: rdsr_formats::hash::sha256_hex(&bytes),
                };
                (Some(sr.freeze()), Some(info))
            }
            None if v.uses_srnet() => {
                bail!("the {} variant needs the frozen SR-Net: pass --sr <an rdsr-train sr run>", v.name())
            }
            None => (None, None),
        };
        let ctx = Context::new(&cfg, device)?;
        let provenance = serde_json::json!({
            "variant": v.name(),
            "resnet": resnet_prov,
            "vgg": vgg_prov,
            "sr": sr_info,
            "median_mask_extent_px": self.median_extent.get().map(|m| m.0),
            "median_mask_extent_samples": self.median_extent.get().map(|m| m.1),
            "template": { "level": cfg.model.template_level, "radius": cfg.model.template_radius,
                          "vertices": ctx.template.vertex_count(), "faces": ctx.template.faces.len() },
        });
        Ok(Init { model, frozen: SdFrozen { ctx, sr, vgg }, provenance, warnings })
    }
    fn step(&self, model: &SdModel, frozen: &SdFrozen, hb: &HostBatch) -> Result<(Tensor<1>, Terms)> {
        let (_, loss, _, _) = self.forward(model, frozen, hb, false)?;
        let n = hb.len();
        let terms = Terms(loss.terms.iter().map(|t| t.as_ref().map(|t| (scalar(t), n)).unwrap_or((0.0, 0))).collect());
        Ok((loss.total, terms))
    }
    fn validate(&self, model: &SdModel, fr: &SdFrozen, split: &Split, skip_corrupt: bool) -> Result<Metrics> {
        let m = model.valid();
        let device = m.sd.head.weight.device();
        let frozen = SdFrozen {
            ctx: Context::new(&self.config, &device)?,
            sr: fr.sr.as_ref().map(|s| s.valid()),
            vgg: fr.vgg.as_ref().map(|v| v.valid()),
        };
        let ctx = &frozen.ctx;
        let r = self.config.model.resolution;
        let rr = r * r;
        let mut sums: BTreeMap<&'static str, (f64, usize)> = BTreeMap::new();
        let mut add = |k: &'static str, v: f64, n: usize| {
            if v.is_finite() && n > 0 {
                let e = sums.entry(k).or_insert((0.0, 0));
                e.0 += v * n as f64;
                e.1 += n;
            }
        };
        let compare = CompareConfig { samples: VAL_POINTS, seed: 0, thresholds: vec![0.01, 0.02] };
        validation_batches(self, split, skip_corrupt, |hb| {
            let b = hb.len();
            let (p, loss, front, sketch_inner) = self.forward(&m, &frozen, &hb, true)?;
            add("loss", scalar(&loss.total), b);
            if let Some(s) = sketch_inner {
                add("sketch_l1_inner", scalar(&s.reshape([1])), b);
            }
            let verts = to_host(p.verts)?;
            let hard = ctx.renderer.hard_silhouettes(&verts, b)?;
            let front = front.expect("validation renders the front");
            let depth = to_host(front.depth)?;
            let pmask = to_host(front.mask)?;
            let metas: Vec<&rdsr_formats::meta::SampleMeta> = hb.meta.iter().flatten().map(|m| m.as_ref()).collect();
            let truths = if metas.len() == b { self.ground_truths(&metas) } else { Vec::new() };
            for k in 0..b {
                let iou: f64 = (0..6)
                    .map(|view| {
                        let at = (k * 6 + view) * rr;
                        let truth: Vec<bool> = hb.silhouettes[at..at + rr].iter().map(|&x| x > 0.5).collect();
                        mask_iou(&hard[at..at + rr], &truth)
                    })
                    .sum::<f64>()
                    / 6.0;
                add("silhouette_iou", iou, 1);
                let dm = |d: &[f32], m: &[f32]| DepthMap {
                    width: r,
                    height: r,
                    depth: d.iter().map(|&x| x as f64).collect(),
                    mask: m.iter().map(|&x| x > 0.5).collect(),
                };
                let de = depth_error(
                    &dm(&depth[k * rr..(k + 1) * rr], &pmask[k * rr..(k + 1) * rr]),
                    &dm(&hb.depth[k * rr..(k + 1) * rr], &hb.mask[k * rr..(k + 1) * rr]),
                );
                add("depth_error", de.mean_abs, 1);
                add("mask_iou", de.mask_iou, 1);
                add("depth_pixels", de.pixels as f64, 1);
                match truths.get(k) {
                    Some(Ok(gt)) => {
                        let nv = ctx.template.vertex_count();
                        let pred = Mesh::new(points(&verts[k * nv * 3..(k + 1) * nv * 3]), ctx.template.faces.clone());
                        add("normal_distance_deg", compare_meshes(&pred, gt, &compare).normal_distance_deg, 1);
                    }
                    Some(Err(e)) => {
                        if !self.no_truth_warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                            eprintln!("warning: validation without the normal distance: {e}");
                        }
                    }
                    None => {}
                }
            }
            Ok(())
        })?;
        Ok(sums.into_iter().map(|(k, (s, n))| (k.to_string(), s / n as f64)).collect())
    }
}

/// What `rdsr-train sd` was asked to do.
#[derive(Debug, Clone)]
pub struct SdOptions {
    pub config: SdConfig,
    pub sr_run: Option<PathBuf>,
    pub run: RunOptions,
}

/// Trains (or resumes) an SD run.
pub fn train(o: &SdOptions) -> Result<RunSummary> {
    o.config.validate().map_err(|e| anyhow!("config: {e}"))?;
    let root = Location::of_path(&o.run.shards)?.parent();
    let task = SdTask::new(o.config.clone(), o.sr_run.clone(), root);
    run::train(task, &o.run)
}
