//! SR-Net's training: the loss of Eq. 1-4 with its frozen VGG16, as a
//! [`Task`] of the engine, and its validation.

use super::config::SrConfig;
use super::metrics::{Accumulator, SR_METRICS};
use crate::batch::TensorBatch;
use crate::data::{HostBatch, Split};
use crate::engine::config::MissingSketch;
use crate::engine::run::{self, validation_batches, RunOptions, RunSummary};
use crate::engine::{draw_device, on_device, Init, Metrics, Task, Terms};
use crate::losses::sr::sr_loss;
use crate::nets::unet::SrNet;
use crate::nets::vgg::Vgg16Features;
use crate::nets::weights::WeightsProvenance;
use anyhow::{anyhow, bail, Result};
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// What `rdsr-train sr` was asked to do.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub config: SrConfig,
    pub run: RunOptions,
}

/// SR-Net's task: its config (the frozen VGG16 comes from [`Task::init`]).
pub struct SrTask {
    pub config: SrConfig,
}

impl SrTask {
    pub fn new(config: SrConfig) -> Self {
        Self { config }
    }
}

/// The network, the frozen VGG16 and its provenance on `device` (autodiff
/// or not), initialised from the seed: the same calls in the same order
/// give the same weights.
pub fn build(cfg: &SrConfig, device: &Device) -> Result<(SrNet, Vgg16Features, WeightsProvenance)> {
    // Drawn on the host and moved: the same weights on every backend.
    let host = draw_device(device);
    host.seed(cfg.train.seed);
    // Burn initialises parameters lazily, at their first use: draw every
    // weight now, in a fixed order, so that the random VGG16 of a resumed run
    // (whose SR-Net weights are loaded, never drawn) is the same as the first.
    let model = on_device(SrNet::new(&cfg.model, &host), device);
    let (vgg, prov) = Vgg16Features::from_config(&cfg.loss.vgg_weights, &host)?;
    Ok((model, on_device(vgg, device), prov))
}

/// Validation of `model` on (up to `val_max_samples` of) `split`, in manifest order.
pub fn validate(
    model: &SrNet,
    vgg: &Vgg16Features,
    split: &Split,
    cfg: &SrConfig,
    skip_corrupt: bool,
) -> Result<Metrics> {
    let task = SrTask::new(cfg.clone());
    let m = model.valid();
    let vgg = vgg.valid();
    let device = m.head.weight.device();
    let r = cfg.model.resolution;
    let mut acc = Accumulator::default();
    validation_batches(&task, split, skip_corrupt, |hb| {
        let tb = TensorBatch::new(&hb, &device);
        let out = m.forward(tb.normal.clone());
        let v = sr_loss(out.clone(), &tb, &vgg, &cfg.loss).values();
        let o = crate::host::to_host(out)?;
        acc.add(&v, &o, &hb.sketch, &hb.has_sketch, &hb.mask, r);
        Ok(())
    })?;
    Ok(acc.finish().named())
}

impl Task for SrTask {
    type Model = SrNet;
    type Frozen = Vgg16Features;
    type Config = SrConfig;

    fn name(&self) -> &'static str {
        "sr"
    }
    fn title(&self) -> String {
        let r = self.config.model.resolution;
        format!("SR-Net {r}x{r}")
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
    fn init(&self, device: &Device) -> Result<Init<SrNet, Vgg16Features>> {
        let (model, vgg, prov) = build(&self.config, device)?;
        Ok(Init {
            model,
            frozen: vgg,
            provenance: serde_json::json!({ "vgg": &prov }),
            warnings: prov.warning.clone().into_iter().collect(),
        })
    }
    fn step(&self, model: &SrNet, vgg: &Vgg16Features, hb: &HostBatch) -> Result<(Tensor<1>, Terms)> {
        let tb = TensorBatch::new(hb, &model.head.weight.device());
        let out = model.forward(tb.normal.clone());
        let loss = sr_loss(out, &tb, vgg, &self.config.loss);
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
    fn validate(&self, model: &SrNet, vgg: &Vgg16Features, split: &Split, skip_corrupt: bool) -> Result<Metrics> {
        validate(model, vgg, split, &self.config, skip_corrupt)
    }
}

/// Trains (or resumes) an SR-Net run.
pub fn train(o: &TrainOptions) -> Result<RunSummary> {
    o.config.validate().map_err(|e| anyhow!("config: {e}"))?;
    run::train(SrTask::new(o.config.clone()), &o.run)
}
