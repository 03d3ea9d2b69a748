//! `rdsr-train sd`: the mesh generator (the paper's Sec. 3.2-3.4, DESIGN.md
//! section 6) as a [`Task`] of the engine. One composite model, one
//! optimiser: SD-Net deforms the template sphere, DM-Net adds detail along
//! the normals of the front-facing vertices, and the confidence net weighs
//! the silhouette loss. The frozen SR-Net (from an `rdsr-train sr` run)
//! and VGG16 turn the predicted normal map into the sketch terms. The loss
//! is Eq. 6-14 of the chosen ablation variant ([`crate::losses::sd`]).

use crate::batch::TensorBatch;
use crate::config::{DataConfig, TrainConfig};
use crate::data::{Batches, EpochStream, HostBatch, Split};
use crate::engine::run::{self, validation_options, RunOptions, RunSummary};
use crate::engine::{checkpoint, materialize, points, scalar, to_host, Metrics, Task, Terms};
use crate::losses::sd::{masked_l1, sd_loss, Predicted, SdLossConfig, Targets, TERMS};
use crate::losses::sr::channel;
use crate::nets::confidence::{ConfidenceConfig, ConfidenceNet};
use crate::nets::pool::{self, FrontProjection};
use crate::nets::resnet::ResNet;
use crate::nets::sdnet::{SdNet, SdNetConfig};
use crate::nets::unet::{SrNet, UNet, UNetConfig, SKETCH};
use crate::nets::vgg::Vgg16Features;
use crate::nets::weights::WeightsProvenance;
use crate::render::{vertex_normals, Renderer};
use crate::template::{Template, TemplateTensors};
use anyhow::{anyhow, bail, Context as _, Result};
use burn::module::Module;
use burn::tensor::activation::tanh;
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_formats::frame::six_cameras;
use rdsr_formats::Mesh;
use rdsr_npr::measure::mask_extent::{mask_extent, median};
use rdsr_npr::measure::metrics::{compare_meshes, depth_error, mask_iou, CompareConfig, DepthMap};
use rdsr_npr::measure::truth::{ground_truth, load_level_meshes, LevelMeshes};
use rdsr_npr::render::soft::{Silhouette, SoftConfig};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The whole configuration file (`configs/sd-*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdConfig {
    pub model: SdModelConfig,
    #[serde(default)]
    pub loss: SdLossConfig,
    #[serde(default)]
    pub render: RenderConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub data: DataConfig,
}

/// The networks and the template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SdModelConfig {
    /// Side of the images streamed and rendered (the shards' 128 reduced by
    /// an integer factor); the frozen SR-Net must have been trained at it.
    #[serde(default = "d_resolution")]
    pub resolution: usize,
    /// Icosphere subdivision level of the template (4: 2562 vertices, 5120 faces).
    #[serde(default = "d_level")]
    pub template_level: u32,
    /// The template's radius in frame units. The dataset's objects fit the
    /// unit sphere; 0.5 starts the sphere inside most silhouettes (the
    /// `fit` experiments converge from it).
    #[serde(default = "d_radius")]
    pub template_radius: f64,
    pub sdnet: SdNetConfig,
    /// DM-Net: the U-Net from (sketch, mask) to one displacement channel.
    pub dm: UNetConfig,
    /// The tanh displacement is multiplied by this (frame units).
    #[serde(default = "d_disp")]
    pub displacement_scale: f64,
    pub confidence: ConfidenceConfig,
}

/// The silhouette renderer's settings (see `rdsr_npr::render::soft::SoftConfig`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Sharpness in NDC units squared: 1e-4 is 0.41 px^2 at 128x128; scale
    /// it by (128 / resolution)^2 to keep the same blur in pixels.
    #[serde(default = "d_sigma")]
    pub sigma: f64,
    #[serde(default = "d_eps")]
    pub eps: f64,
    #[serde(default = "d_near")]
    pub near: f64,
    /// `antialias` (the hard outline, antialiased: no size bias; the
    /// default) or `soft_union` (SoftRas' union of the paper, which makes
    /// the learnt meshes too small); `sigma` and `eps` are the union's.
    #[serde(default)]
    pub silhouette: Silhouette,
}

fn d_resolution() -> usize {
    128
}
fn d_level() -> u32 {
    4
}
fn d_radius() -> f64 {
    0.5
}
fn d_disp() -> f64 {
    0.05
}
fn d_sigma() -> f64 {
    1e-4
}
fn d_eps() -> f64 {
    1e-4
}
fn d_near() -> f64 {
    0.1
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self { sigma: d_sigma(), eps: d_eps(), near: d_near(), silhouette: Silhouette::default() }
    }
}

impl RenderConfig {
    pub fn soft(&self) -> SoftConfig {
        SoftConfig {
            sigma: self.sigma,
            eps: self.eps,
            near: self.near,
            silhouette: self.silhouette,
            ..SoftConfig::default()
        }
    }
}

/// The distance of the frame's cameras from the origin (DESIGN.md section 6).
pub const CAMERA_DISTANCE: f64 = 3.0;
/// Their vertical field of view.
pub const FOV_Y_DEG: f64 = 50.0;

impl SdConfig {
    /// Reads and checks a TOML file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let cfg: SdConfig = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        cfg.validate().map_err(|e| anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    /// The values a run cannot work with, as one message.
    pub fn validate(&self) -> Result<(), String> {
        let m = &self.model;
        if m.resolution == 0 || 128 % m.resolution != 0 {
            return Err(format!("model: resolution {} must divide the shards' 128", m.resolution));
        }
        if m.template_level > 6 || !(m.template_radius > 0.0 && m.template_radius < CAMERA_DISTANCE - self.render.near)
        {
            return Err("model: template_level must be at most 6 and template_radius inside the cameras".into());
        }
        m.sdnet.validate()?;
        m.dm.validate().map_err(|e| format!("model.dm: {e}"))?;
        if !m.resolution.is_multiple_of(1 << m.dm.decoder_widths.len()) {
            return Err(format!("model.dm: resolution {} must divide by 2^levels", m.resolution));
        }
        m.confidence.validate(m.resolution)?;
        if !(m.displacement_scale >= 0.0 && m.displacement_scale.is_finite()) {
            return Err("model: displacement_scale must be finite and non-negative".into());
        }
        self.loss.validate()?;
        self.render.soft().validate().map_err(|e| format!("render: {e}"))?;
        let t = &self.train;
        if t.batch_size == 0 || (t.epochs == 0 && t.steps == 0) || !(t.learning_rate > 0.0) {
            return Err("train: batch_size, epochs or steps, and learning_rate must be positive".into());
        }
        t.validate_schedule()?;
        Ok(())
    }

    /// The six cameras of the frame at the model's resolution (front first).
    pub fn cameras(&self) -> [rdsr_formats::Camera; 6] {
        let r = self.model.resolution as u32;
        six_cameras(CAMERA_DISTANCE, FOV_Y_DEG, r, r)
    }
}

/// The trained networks: one module, one optimiser.
#[derive(Module, Debug)]
pub struct SdModel {
    pub sd: SdNet,
    pub dm: UNet,
    /// Present in the variants that use confidence maps.
    pub conf: Option<ConfidenceNet>,
}

impl SdModel {
    /// Fresh networks (seed the device first).
    pub fn new(cfg: &SdConfig, device: &Device) -> Self {
        let m = &cfg.model;
        Self {
            sd: SdNet::new(&m.sdnet, device),
            dm: UNet::with_channels(&m.dm, 2, 1, device),
            conf: cfg.loss.variant.uses_confidence().then(|| ConfidenceNet::new(&m.confidence, device)),
        }
    }
}

/// What the model predicts for a batch.
pub struct Prediction {
    /// SD-Net's mesh `[B, V, 3]` (before DM-Net).
    pub coarse: Tensor<3>,
    /// The final mesh `[B, V, 3]`.
    pub verts: Tensor<3>,
    /// DM-Net's displacement map `[B, 1, r, r]`.
    pub displacement: Tensor<4>,
    pub confidence: Option<Tensor<4>>,
}

/// The template, its topology, the front projection and the renderer on one device.
pub struct Context {
    pub template: Template,
    pub positions: Tensor<3>,
    pub topo: TemplateTensors,
    pub proj: FrontProjection,
    /// SD-Net's pooling at the template's vertices.
    pub align: pool::VertexAlign,
    pub renderer: Renderer,
    pub resolution: usize,
    pub displacement_scale: f64,
}

impl Context {
    pub fn new(cfg: &SdConfig, device: &Device) -> Result<Self> {
        let m = &cfg.model;
        let template = Template::icosphere(m.template_level, m.template_radius);
        let cams = cfg.cameras();
        let renderer =
            Renderer::new(template.vertex_count(), template.faces.clone(), &cams, &cams[0], cfg.render.soft(), device)?;
        let proj = FrontProjection::new(&cams[0])?;
        Ok(Self {
            positions: template.tensor(device),
            topo: template.topology(device),
            align: pool::VertexAlign::new(&template.positions, &proj, device),
            proj,
            template,
            renderer,
            resolution: m.resolution,
            displacement_scale: m.displacement_scale,
        })
    }

    /// The model's prediction from sketches and masks `[B, 1, r, r]`.
    pub fn predict(&self, model: &SdModel, sketch: Tensor<4>, mask: Tensor<4>) -> Prediction {
        let confidence = model.conf.as_ref().map(|c| c.forward(sketch.clone()));
        Prediction { confidence, ..self.predict_mesh(model, sketch, mask) }
    }

    /// [`Context::predict`] without the confidence maps (only the loss uses them).
    pub fn predict_mesh(&self, model: &SdModel, sketch: Tensor<4>, mask: Tensor<4>) -> Prediction {
        let [b, _, r, _] = sketch.dims();
        let device = sketch.device();
        let v = self.template.vertex_count();
        let blank = Tensor::zeros([b, 1, r, r], &device);
        let input = Tensor::cat(vec![sketch.clone(), mask.clone(), blank], 1);
        let template = self.positions.clone().expand([b, v, 3]);
        let coarse = template + model.sd.forward(input, &self.align, &self.topo.neighbours);
        // DM-Net: a displacement map, sampled under each front-facing vertex
        // of SD-Net's mesh and applied along its (detached) normal.
        let displacement =
            tanh(model.dm.logits(Tensor::cat(vec![sketch.clone(), mask], 1))).mul_scalar(self.displacement_scale);
        let normals = vertex_normals(coarse.clone(), &self.topo.corners).detach();
        let eye = Tensor::<1>::from_data(TensorData::new(vec![0.0f32, 0.0, CAMERA_DISTANCE as f32], [3]), &device)
            .reshape([1, 1, 3]);
        let facing = (normals.clone() * (eye - coarse.clone().detach())).sum_dim(2).greater_elem(0.0).float();
        let d = pool::sample(displacement.clone(), self.proj.grid(coarse.clone()));
        let verts = coarse.clone() + normals * (d * facing);
        Prediction { coarse, verts, displacement, confidence: None }
    }
}

/// The frozen networks of the loss.
struct Frozen {
    sr: Option<SrNet>,
    vgg: Option<Vgg16Features>,
}

/// The mesh generator's task.
pub struct SdTask {
    pub config: SdConfig,
    /// The `rdsr-train sr` run of the frozen SR-Net (needed by the variants
    /// with SR-Net; used for validation's sketch L1 when given).
    pub sr_run: Option<PathBuf>,
    /// OUT of the shards (the level meshes of the normal distance).
    pub root: PathBuf,
    /// The median extent of the train masks (pixels at 128x128), measured by `check_splits`.
    median_extent: Option<(f64, usize)>,
    ctx: Option<Context>,
    frozen: Option<Frozen>,
    provenance: serde_json::Value,
    warnings: Vec<String>,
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
    pub fn new(config: SdConfig, sr_run: Option<PathBuf>, root: PathBuf) -> Self {
        Self {
            config,
            sr_run,
            root,
            median_extent: None,
            ctx: None,
            frozen: None,
            provenance: serde_json::Value::Null,
            warnings: Vec::new(),
            level_meshes: Mutex::new(None),
            no_truth_warned: Default::default(),
        }
    }

    fn ctx(&self) -> &Context {
        self.ctx.as_ref().expect("SdTask::init ran")
    }

    fn frozen(&self) -> &Frozen {
        self.frozen.as_ref().expect("SdTask::init ran")
    }

    /// The prediction of a batch and its loss, on the model's device.
    fn forward(
        &self,
        model: &SdModel,
        ctx: &Context,
        frozen: &Frozen,
        hb: &HostBatch,
        want_front: bool,
    ) -> Result<(Prediction, crate::losses::sd::SdLoss, Option<crate::render::FrontRender>, Option<Tensor<4>>)> {
        let device = model.sd.head.weight.device();
        let tb = TensorBatch::new(hb, &device);
        let mut targets = Targets::new(hb, &tb);
        // Validation's sketch L1 is on the true inner mask alone.
        let true_inner = targets.inner.clone();
        let p = ctx.predict(model, tb.sketch.clone(), tb.mask.clone());
        let v = self.config.loss.variant;
        let silhouettes = ctx.renderer.silhouettes(p.verts.clone())?;
        let need_front = want_front || v.uses_srnet() || v.uses_maps();
        let front = if need_front { Some(ctx.renderer.front(p.verts.clone())?) } else { None };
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

    /// The loss of a batch with every term as a tensor (after `init`).
    pub fn loss(&self, model: &SdModel, hb: &HostBatch) -> Result<crate::losses::sd::SdLoss> {
        Ok(self.forward(model, self.ctx(), self.frozen(), hb, false)?.1)
    }

    /// The frozen SR-Net and VGG16 (after `init`; `None` where the variant needs none).
    pub fn frozen_networks(&self) -> (Option<&SrNet>, Option<&Vgg16Features>) {
        let f = self.frozen();
        (f.sr.as_ref(), f.vgg.as_ref())
    }

    /// The context of the training device (after `init`).
    pub fn context(&self) -> &Context {
        self.ctx()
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
            have.extend(load_level_meshes(&self.root, &wanted));
        }
        metas.iter().map(|m| ground_truth(m, have)).collect()
    }
}

/// The median front-mask extent (pixels at the shards' size) over a split's samples.
pub fn split_median_extent(split: &Split) -> Result<(f64, usize)> {
    let mut extents = Vec::new();
    for s in &split.shards {
        let raw = rdsr_formats::shard::read_shard(&s.path)?;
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
    type Config = SdConfig;

    fn name(&self) -> &'static str {
        "sd"
    }
    fn title(&self) -> String {
        let r = self.config.model.resolution;
        format!("SD-Net {r}x{r}, {}", self.config.loss.variant.name())
    }
    fn train_config(&self) -> &TrainConfig {
        &self.config.train
    }
    fn data_config(&self) -> &DataConfig {
        &self.config.data
    }
    fn resolution(&self) -> usize {
        self.config.model.resolution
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
    fn check_splits(&self, train: &Split, _val: &Split, warnings: &mut Vec<String>) -> Result<()> {
        if !train.has_sketches {
            bail!("the train shards have no sketches (run the NPR stage, `make sketches`, then `make render`): SD-Net learns from sketches");
        }
        if train.samples() == 0 {
            bail!("no train samples (check --categories)");
        }
        let _ = warnings;
        Ok(())
    }
    fn init(&mut self, device: &Device) -> Result<SdModel> {
        let cfg = self.config.clone();
        cfg.validate().map_err(|e| anyhow!("config: {e}"))?;
        let mut warnings = Vec::new();
        // Weights in a fixed order: the model, then the frozen VGG16 (random
        // without a file), then the SR-Net checkpoint (loaded).
        let (trunk, resnet_prov) = ResNet::from_config(&cfg.model.sdnet.resnet, device)?;
        let mut model = SdModel::new(&cfg, device);
        model.sd = SdNet::with_trunk(&cfg.model.sdnet, trunk, device);
        let model = materialize(model);
        if let Some(w) = &resnet_prov.warning {
            warnings.push(w.clone());
        }
        let v = cfg.loss.variant;
        let (vgg, vgg_prov): (Option<Vgg16Features>, Option<WeightsProvenance>) = if v.uses_srnet() {
            let (vgg, prov) = Vgg16Features::from_config(&cfg.loss.vgg_weights, device)?;
            if let Some(w) = &prov.warning {
                warnings.push(w.clone());
            }
            (Some(materialize(vgg).freeze()), Some(prov))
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
        self.ctx = Some(Context::new(&cfg, device)?);
        self.frozen = Some(Frozen { sr, vgg });
        self.provenance = serde_json::json!({
            "variant": v.name(),
            "resnet": resnet_prov,
            "vgg": vgg_prov,
            "sr": sr_info,
            "median_mask_extent_px": self.median_extent.map(|m| m.0),
            "median_mask_extent_samples": self.median_extent.map(|m| m.1),
            "template": { "level": cfg.model.template_level, "radius": cfg.model.template_radius,
                          "vertices": self.ctx().template.vertex_count(), "faces": self.ctx().template.faces.len() },
        });
        self.warnings = warnings;
        Ok(model)
    }
    fn provenance(&self) -> serde_json::Value {
        self.provenance.clone()
    }
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }
    fn step(&self, model: &SdModel, hb: &HostBatch) -> Result<(Tensor<1>, Terms)> {
        let (_, loss, _, _) = self.forward(model, self.ctx(), self.frozen(), hb, false)?;
        let n = hb.len();
        let terms = Terms(loss.terms.iter().map(|t| t.as_ref().map(|t| (scalar(t), n)).unwrap_or((0.0, 0))).collect());
        Ok((loss.total, terms))
    }
    fn validate(&self, model: &SdModel, split: &Split, skip_corrupt: bool) -> Result<Metrics> {
        let m = model.valid();
        let device = m.sd.head.weight.device();
        let ctx = Context::new(&self.config, &device)?;
        let fr = self.frozen();
        let frozen = Frozen { sr: fr.sr.as_ref().map(|s| s.valid()), vgg: fr.vgg.as_ref().map(|v| v.valid()) };
        let r = self.config.model.resolution;
        let rr = r * r;
        let opts = validation_options(self, skip_corrupt);
        let mut sums: BTreeMap<&'static str, (f64, usize)> = BTreeMap::new();
        let mut add = |k: &'static str, v: f64, n: usize| {
            if v.is_finite() && n > 0 {
                let e = sums.entry(k).or_insert((0.0, 0));
                e.0 += v * n as f64;
                e.1 += n;
            }
        };
        let compare = CompareConfig { samples: VAL_POINTS, seed: 0, thresholds: vec![0.01, 0.02] };
        for hb in Batches::new(EpochStream::start(split, &opts, 0, 0), self.config.train.batch_size, r) {
            let hb = hb.map_err(|e| anyhow!("{e}"))?;
            let b = hb.len();
            let (p, loss, front, sketch_inner) = self.forward(&m, &ctx, &frozen, &hb, true)?;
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
        }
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
    let root = o.run.shards.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let mut task = SdTask::new(o.config.clone(), o.sr_run.clone(), root);
    let split = Split::open(&o.run.shards, "train").map_err(|e| anyhow!("{e}"))?.only_categories(&o.run.categories);
    task.median_extent = Some(split_median_extent(&split)?);
    run::train(task, &o.run)
}

/// A trained SD run loaded for inference: its config, networks and context.
pub struct SdRun {
    pub config: SdConfig,
    pub model: SdModel,
    pub ctx: Context,
    /// The median mask extent of its training masks (pixels at 128x128).
    pub median_extent: Option<f64>,
    pub info: serde_json::Value,
    /// The frozen SR-Net it was trained with (its run folder as `run.json`
    /// records it), or why it could not be loaded.
    pub sr: std::result::Result<SrNet, String>,
}

/// A mesh in the front camera's frame with its unit vertex normals.
pub struct Reconstruction {
    pub positions: Vec<glam::DVec3>,
    pub faces: Vec<[u32; 3]>,
    pub normals: Vec<glam::DVec3>,
    /// SR-Net's sketch (r x r, in [0, 1]) of the mesh's front normal map,
    /// or why there is none.
    pub sr_sketch: std::result::Result<Vec<f32>, String>,
}

impl SdRun {
    /// The mesh of one sketch and its mask (`size x size` L8, 255 = line /
    /// object; `size` a multiple of the model's resolution, e.g. the
    /// shards' 128), reduced as the trainer streams them. SR-Net's sketch of
    /// it is drawn only `with_sr_sketch` (a render and an SR-Net forward).
    pub fn reconstruct(&self, sketch: &[u8], mask: &[u8], size: usize, with_sr_sketch: bool) -> Result<Reconstruction> {
        let r = self.config.model.resolution;
        if !size.is_multiple_of(r) || sketch.len() != size * size || mask.len() != size * size {
            bail!("the sketch and mask must be {size}x{size}, a multiple of the model's {r}x{r}");
        }
        let device = self.model.sd.head.weight.device();
        let t = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, [1, 1, r, r]), &device);
        let s = t(crate::data::reduce_l8(sketch, size, r, true));
        let m = t(crate::data::reduce_l8(mask, size, r, false));
        let p = self.ctx.predict_mesh(&self.model, s, m);
        let normals = vertex_normals(p.verts.clone(), &self.ctx.topo.corners);
        let sr_sketch = match &self.sr {
            _ if !with_sr_sketch => Err("not asked for".to_string()),
            Ok(sr) => {
                let front = self.ctx.renderer.front(p.verts.clone())?;
                let sk = channel(&sr.forward(front.normal), SKETCH);
                to_host(sk).map_err(|e| e.to_string())
            }
            Err(e) => Err(e.clone()),
        };
        Ok(Reconstruction {
            positions: points(&to_host(p.verts)?),
            faces: self.ctx.template.faces.clone(),
            normals: points(&to_host(normals)?),
            sr_sketch,
        })
    }
}

/// Loads the newest checkpoint of an `rdsr-train sd` run on `device` (in
/// validation mode: BatchNorm uses its running statistics).
pub fn load_run(run: &Path, device: &Device) -> Result<SdRun> {
    if !run.is_dir() {
        bail!("{}: no such run folder (train one with `rdsr-train sd`, e.g. `make train-sd`)", run.display());
    }
    let info_path = run.join("run.json");
    let info: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&info_path)
            .map_err(|e| anyhow!("{}: {e} (not an rdsr-train sd run folder?)", info_path.display()))?,
    )
    .map_err(|e| anyhow!("{}: {e}", info_path.display()))?;
    if info["task"] != "sd" {
        bail!("{}: not an `rdsr-train sd` run (task {})", run.display(), info["task"]);
    }
    let made_by = info["generator"]["version"].as_str().unwrap_or("unknown");
    if made_by != env!("CARGO_PKG_VERSION") {
        bail!(
            "{}: made by rdsr-train {made_by}, which this version ({}) cannot read; retrain it or use that version",
            run.display(),
            env!("CARGO_PKG_VERSION")
        );
    }
    let config = SdConfig::read(&run.join("config.toml"))?;
    let dir =
        checkpoint::latest(run)?.ok_or_else(|| anyhow!("{}: no checkpoint (checkpoints/latest)", run.display()))?;
    device.seed(config.train.seed);
    let model = checkpoint::load_model(&dir, SdModel::new(&config, device))?.valid();
    let ctx = Context::new(&config, device)?;
    let median_extent = info["provenance"]["median_mask_extent_px"].as_f64();
    // A shipped model carries its SR-Net beside it (`<run>/sr`); a training
    // run names the SR-Net run it was trained with.
    let shipped = run.join("sr");
    let sr_run = if shipped.join("config.toml").is_file() {
        Some(shipped.display().to_string())
    } else {
        info["provenance"]["sr"]["run"].as_str().map(str::to_string)
    };
    let sr = match sr_run {
        Some(p) => crate::tasks::sr::load_run_on(Path::new(&p), device)
            .map(|(_, m)| m.valid())
            .map_err(|e| format!("the SR-Net run {p} of run.json: {e}")),
        None => Err("the run has no SR-Net".to_string()),
    };
    Ok(SdRun { config, model, ctx, median_extent, info, sr })
}
