//! `rdsr-train sr`: SR-Net (a normal map to a sketch and a silhouette) with
//! the loss of Eq. 1-4 and its frozen VGG16, as a [`Task`] of the engine.

use crate::backend::Backend;
use crate::batch::TensorBatch;
use crate::config::{DataConfig, MissingSketch, SrConfig, TrainConfig};
use crate::data::{Batches, EpochStream, HostBatch, Split};
use crate::engine::run::{self, validation_options, RunOptions, RunSummary};
use crate::engine::{checkpoint, materialize, Metrics, Task, Terms};
use crate::losses::sr::sr_loss;
use crate::metrics::{Accumulator, SR_METRICS};
use crate::nets::unet::SrNet;
use crate::nets::vgg::Vgg16Features;
use crate::nets::weights::WeightsProvenance;
use anyhow::{anyhow, bail, Result};
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use std::path::Path;

/// What `rdsr-train sr` was asked to do.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub config: SrConfig,
    pub run: RunOptions,
}

/// SR-Net's task: the config and, after `init`, the frozen VGG16.
pub struct SrTask {
    pub config: SrConfig,
    vgg: Option<(Vgg16Features, WeightsProvenance)>,
}

impl SrTask {
    pub fn new(config: SrConfig) -> Self {
        Self { config, vgg: None }
    }

    fn vgg(&self) -> &Vgg16Features {
        &self.vgg.as_ref().expect("SrTask::init ran").0
    }
}

/// The network, the frozen VGG16 and its provenance on `device` (autodiff
/// or not), initialised from the seed: the same calls in the same order
/// give the same weights.
pub fn build(cfg: &SrConfig, device: &Device) -> Result<(SrNet, Vgg16Features, WeightsProvenance)> {
    device.seed(cfg.train.seed);
    // Burn initialises parameters lazily, at their first use: draw every
    // weight now, in a fixed order, so that the random VGG16 of a resumed run
    // (whose SR-Net weights are loaded, never drawn) is the same as the first.
    let model = materialize(SrNet::new(&cfg.model, device));
    let (vgg, prov) = Vgg16Features::from_config(&cfg.loss.vgg_weights, device)?;
    Ok((model, materialize(vgg), prov))
}

/// Validation of `model` on (up to `val_max_samples` of) `split`, in manifest order.
pub fn validate(
    model: &SrNet,
    vgg: &Vgg16Features,
    split: &Split,
    cfg: &SrConfig,
    skip_corrupt: bool,
) -> Result<Metrics> {
    let task = SrTask { config: cfg.clone(), vgg: None };
    let m = model.valid();
    let vgg = vgg.valid();
    let device = m.head.weight.device();
    let r = cfg.model.resolution;
    let mut acc = Accumulator::default();
    for hb in
        Batches::new(EpochStream::start(split, &validation_options(&task, skip_corrupt), 0, 0), cfg.train.batch_size, r)
    {
        let hb = hb.map_err(|e| anyhow!("{e}"))?;
        let tb = TensorBatch::new(&hb, &device);
        let out = m.forward(tb.normal.clone());
        let v = sr_loss(out.clone(), &tb, &vgg, &cfg.loss).values();
        let o = crate::engine::to_host(out)?;
        acc.add(&v, &o, &hb.sketch, &hb.has_sketch, &hb.mask, r);
    }
    Ok(acc.finish().named())
}

impl Task for SrTask {
    type Model = SrNet;
    type Config = SrConfig;

    fn name(&self) -> &'static str {
        "sr"
    }
    fn title(&self) -> String {
        let r = self.config.model.resolution;
        format!("SR-Net {r}x{r}")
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
        vec!["loss", "sketch_l1", "silhouette_l1", "perceptual"]
    }
    fn metrics(&self) -> Vec<&'static str> {
        SR_METRICS.to_vec()
    }
    fn headline(&self) -> Vec<&'static str> {
        vec!["silhouette_iou", "line_f1", "line_f1_silhouette_baseline"]
    }
    fn check_splits(&self, train: &Split, _val: &Split, warnings: &mut Vec<String>) -> Result<()> {
        if !train.has_sketches {
            match self.config.data.missing_sketch {
                MissingSketch::Error => bail!(
                    "the train shards have no sketches (run the NPR stage, `make sketches`, then `make render`), \
                     or set data.missing_sketch = \"mask\" to train the silhouette alone"
                ),
                MissingSketch::Mask => warnings.push(
                    "some train shards have no sketches: their samples train the silhouette only (data.missing_sketch = \"mask\")"
                        .to_string(),
                ),
            }
        }
        Ok(())
    }
    fn init(&mut self, device: &Device) -> Result<SrNet> {
        let (model, vgg, prov) = build(&self.config, device)?;
        self.vgg = Some((vgg, prov));
        Ok(model)
    }
    fn provenance(&self) -> serde_json::Value {
        serde_json::json!({ "vgg": self.vgg.as_ref().map(|v| &v.1) })
    }
    fn warnings(&self) -> Vec<String> {
        self.vgg.as_ref().and_then(|v| v.1.warning.clone()).into_iter().collect()
    }
    fn step(&self, model: &SrNet, hb: &HostBatch) -> Result<(Tensor<1>, Terms)> {
        let tb = TensorBatch::new(hb, &model.head.weight.device());
        let out = model.forward(tb.normal.clone());
        let loss = sr_loss(out, &tb, self.vgg(), &self.config.loss);
        let v = loss.values();
        let (n, s) = (hb.len(), tb.sketches);
        let terms = Terms(vec![
            (v.total, n),
            (v.sketch.unwrap_or(0.0), if v.sketch.is_some() { s } else { 0 }),
            (v.silhouette, n),
            (v.perceptual.unwrap_or(0.0), if v.perceptual.is_some() { s } else { 0 }),
        ]);
        Ok((loss.total, terms))
    }
    fn validate(&self, model: &SrNet, split: &Split, skip_corrupt: bool) -> Result<Metrics> {
        validate(model, self.vgg(), split, &self.config, skip_corrupt)
    }
}

/// Trains (or resumes) an SR-Net run.
pub fn train(o: &TrainOptions) -> Result<RunSummary> {
    o.config.validate().map_err(|e| anyhow!("config: {e}"))?;
    run::train(SrTask::new(o.config.clone()), &o.run)
}

/// Loads the newest checkpoint of an SR-Net run on `device`.
pub fn load_run_on(run: &Path, device: &Device) -> Result<(SrConfig, SrNet)> {
    let path = run.join("config.toml");
    if !path.exists() {
        bail!("{}: not an `rdsr-train sr` run folder (no config.toml)", run.display());
    }
    let cfg = SrConfig::read(&path)?;
    let dir =
        checkpoint::latest(run)?.ok_or_else(|| anyhow!("{}: no checkpoint (checkpoints/latest)", run.display()))?;
    device.seed(cfg.train.seed);
    let model = checkpoint::load_model(&dir, SrNet::new(&cfg.model, device))?;
    Ok((cfg, model))
}

/// Loads the newest checkpoint of a run for inference (on a plain device).
pub fn load_run(run: &Path, backend: Backend) -> Result<(SrConfig, SrNet)> {
    load_run_on(run, &backend.device())
}
