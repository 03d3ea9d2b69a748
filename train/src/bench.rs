//! `rdsr-train sr bench`: the figures of `tests/bench/results/train.md` on
//! the Burn side (the Python script runs the same network in PyTorch):
//! SR-Net training step time (forward, backward, Adam) with the L1 terms
//! alone and with the whole loss of Eq. 4 (VGG16 perceptual term), the
//! inference time at batch 1, and the samples/s of the data pipeline alone.

use crate::backend::Backend;
use crate::batch::TensorBatch;
use crate::data::{Batches, EpochStream, HostBatch, Item, Sample, Split, StreamOptions};
use crate::engine::config::DataConfig;
use crate::losses::sr::SrLossConfig;
use crate::losses::sr::{channel, sr_loss};
use crate::nets::unet::{SrNet, SILHOUETTE, SKETCH};
use crate::nets::vgg::Vgg16Features;
use crate::tasks::sr::SrModelConfig;
use anyhow::Result;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Device;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub model: SrModelConfig,
    pub batch: usize,
    pub steps: usize,
    pub perceptual_steps: usize,
    pub inference_runs: usize,
    pub shards: Option<PathBuf>,
    pub backend: Backend,
}

/// Seconds of each timed repetition.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub seconds: Vec<f64>,
    pub median: f64,
}

fn timing(mut seconds: Vec<f64>) -> Timing {
    let mut s = seconds.clone();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = if s.is_empty() { f64::NAN } else { s[s.len() / 2] };
    seconds.shrink_to_fit();
    Timing { seconds, median }
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub backend: String,
    pub threads: usize,
    pub batch: usize,
    pub resolution: usize,
    pub parameters: usize,
    /// Training step with L1(sketch) + L1(silhouette).
    pub step_l1: Timing,
    /// Training step with the whole loss (Eq. 4, random frozen VGG16).
    pub step_full: Option<Timing>,
    pub inference_batch1: Timing,
    pub pipeline_samples_per_s: Option<f64>,
    pub pipeline_samples: Option<usize>,
}

fn synthetic(n: usize, r: usize) -> HostBatch {
    let rr = r * r;
    let items = (0..n)
        .map(|k| {
            let f = |c: usize, p: usize| (((k * 31 + c * 17 + p * 7919) % 1000) as f32) / 1000.0;
            Item {
                seq: k,
                sample: Sample {
                    key: format!("s{k}"),
                    shard: PathBuf::from("synthetic"),
                    normal: (0..3 * rr).map(|p| f(p / rr, p)).collect(),
                    sketch: Some((0..rr).map(|p| (f(3, p) > 0.9) as u8 as f32).collect()),
                    mask: (0..rr).map(|p| (f(4, p) > 0.5) as u8 as f32).collect(),
                    silhouettes: vec![0.0; 6 * rr],
                    depth: vec![0.0; rr],
                    meta: None,
                },
            }
        })
        .collect();
    HostBatch::new(items, r)
}

/// Samples per second of one shuffled epoch of the train split, decoded and batched on the host.
pub fn pipeline(shards: &Path, resolution: usize, batch: usize) -> Result<(usize, f64)> {
    let split = Split::open(shards, "train")?;
    let opts = StreamOptions::new(&DataConfig::default(), resolution, 1, false);
    let t = Instant::now();
    let mut n = 0;
    for b in Batches::new(EpochStream::start(&split, &opts, 0, 0), batch, resolution) {
        n += b?.len();
    }
    Ok((n, n as f64 / t.elapsed().as_secs_f64()))
}

pub fn run(o: &BenchOptions) -> Result<BenchResult> {
    let device: Device = o.backend.device();
    let ad = device.clone().autodiff();
    ad.seed(1);
    let r = o.model.resolution;
    let mut model = SrNet::new(&o.model, &ad);
    let parameters = model.num_params();
    let vgg = Vgg16Features::random(&ad);
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let hb = synthetic(o.batch, r);
    let mut step = |full: bool, model: SrNet| -> (SrNet, f64) {
        let t = Instant::now();
        let tb = TensorBatch::new(&hb, &ad);
        let out = model.forward(tb.normal.clone());
        let loss = if full {
            sr_loss(out, &tb, &vgg, &SrLossConfig::default()).total
        } else {
            (channel(&out, SKETCH) - tb.sketch.clone()).abs().mean()
                + (channel(&out, SILHOUETTE) - tb.mask.clone()).abs().mean()
        };
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let model = optim.step(1e-4, model, grads);
        // Wait for the new weights (a no-op on CPU backends, a sync on GPUs).
        let _ = model.head.bias.as_ref().map(|b| b.val().into_data());
        (model, t.elapsed().as_secs_f64())
    };
    let mut l1 = Vec::new();
    for k in 0..=o.steps {
        let (m, s) = step(false, model);
        model = m;
        if k > 0 {
            l1.push(s);
        }
    }
    let mut full = Vec::new();
    if o.perceptual_steps > 0 {
        for k in 0..=o.perceptual_steps {
            let (m, s) = step(true, model);
            model = m;
            if k > 0 {
                full.push(s);
            }
        }
    }
    let m = model.valid();
    let one = synthetic(1, r);
    let mut inf = Vec::new();
    for k in 0..=o.inference_runs {
        let t = Instant::now();
        let tb = TensorBatch::new(&one, &device);
        let _ = m.forward(tb.normal).into_data();
        if k > 0 {
            inf.push(t.elapsed().as_secs_f64());
        }
    }
    let pipe = match &o.shards {
        Some(s) => Some(pipeline(s, r, o.batch)?),
        None => None,
    };
    Ok(BenchResult {
        backend: o.backend.name().into(),
        threads: rayon::current_num_threads(),
        batch: o.batch,
        resolution: r,
        parameters,
        step_l1: timing(l1),
        step_full: (o.perceptual_steps > 0).then(|| timing(full)),
        inference_batch1: timing(inf),
        pipeline_samples_per_s: pipe.map(|p| p.1),
        pipeline_samples: pipe.map(|p| p.0),
    })
}

/// `rdsr-train sd bench`: the mesh generator's training step at a config's
/// sizes on synthetic inputs, split into the networks' forward (SD-Net,
/// DM-Net, confidence net), the renderer's forward (six soft silhouettes,
/// the front normal map), the frozen SR-Net and VGG16 with the losses,
/// the whole backward and Adam; and the networks alone, forward and
/// backward, the figure to compare with the same networks in PyTorch.
#[derive(Debug, Clone, Serialize)]
pub struct SdBenchResult {
    pub backend: String,
    pub threads: usize,
    pub batch: usize,
    pub resolution: usize,
    pub vertices: usize,
    pub parameters_sdnet: usize,
    pub parameters_dmnet: usize,
    pub parameters_confidence: usize,
    pub networks_forward: Timing,
    pub render_forward: Timing,
    pub frozen_and_losses_forward: Timing,
    pub backward: Timing,
    pub adam: Timing,
    pub step: Timing,
    /// The networks alone: forward, then backward of the sum of their outputs.
    pub networks_forward_backward: Timing,
    /// Peak resident memory of the process (VmHWM), MiB.
    pub peak_rss_mib: Option<f64>,
}

/// Peak resident set size of this process in MiB (Linux).
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn sd_run(
    cfg: &crate::tasks::sd::SdConfig,
    sr: &SrModelConfig,
    batch: usize,
    steps: usize,
    backend: Backend,
) -> Result<SdBenchResult> {
    use crate::losses::sd::{sd_loss, Predicted, Targets};
    use crate::tasks::sd::{Context, SdModel};
    let ad = backend.device().autodiff();
    ad.seed(1);
    let r = cfg.model.resolution;
    let ctx = Context::new(cfg, &ad)?;
    let mut model = SdModel::new(cfg, &ad);
    let srnet = SrNet::new(&SrModelConfig { resolution: r, ..sr.clone() }, &ad).freeze();
    let vgg = Vgg16Features::random(&ad).freeze();
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let mut hb = synthetic(batch, r);
    // Six silhouettes: the front mask in every view.
    hb.silhouettes = hb.mask.chunks(r * r).flat_map(|m| m.repeat(6)).collect();
    let tb = TensorBatch::new(&hb, &ad);
    let sync = |t: &burn::tensor::Tensor<1>| t.clone().into_scalar::<f32>();
    let mut times: [Vec<f64>; 7] = Default::default();
    for i in 0..=steps {
        let t0 = Instant::now();
        let p = ctx.predict(&model, tb.sketch.clone(), tb.mask.clone());
        sync(&p.verts.clone().sum());
        let t1 = Instant::now();
        let sil = ctx.renderer.silhouettes(p.verts.clone())?;
        let front = ctx.renderer.front(p.verts.clone())?;
        sync(&(sil.clone().sum() + front.normal.clone().sum()));
        let t2 = Instant::now();
        let sketch = channel(&srnet.forward(front.normal.clone()), SKETCH);
        let mut t = Targets::new(&hb, &tb);
        t.restrict_inner(&front.mask)?;
        let pred = Predicted {
            silhouettes: sil,
            confidence: p.confidence.clone(),
            sketch: Some(sketch),
            maps: Some((front.normal, front.depth, front.mask)),
            verts: p.verts,
        };
        let loss = sd_loss(&pred, &t, &ctx.topo, Some(&vgg), &cfg.loss);
        sync(&loss.total);
        let t3 = Instant::now();
        let grads = GradientsParams::from_grads(loss.total.backward(), &model);
        let t4 = Instant::now();
        model = optim.step(1e-4, model, grads);
        sync(&model.sd.head.weight.val().sum());
        let t5 = Instant::now();
        // The networks alone.
        let p = ctx.predict(&model, tb.sketch.clone(), tb.mask.clone());
        let mut total = p.verts.sum() + p.displacement.sum();
        if let Some(c) = p.confidence {
            total = total + c.sum();
        }
        let g = total.backward();
        drop(g);
        let t6 = Instant::now();
        if i > 0 {
            let spans = [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t0, t5), (t5, t6)];
            for (v, (a, b)) in times.iter_mut().zip(spans) {
                v.push((b - a).as_secs_f64());
            }
        }
    }
    Ok(SdBenchResult {
        backend: backend.name().into(),
        threads: rayon::current_num_threads(),
        batch,
        resolution: r,
        vertices: ctx.template.vertex_count(),
        parameters_sdnet: model.sd.num_params(),
        parameters_dmnet: model.dm.num_params(),
        parameters_confidence: model.conf.as_ref().map(|c| c.num_params()).unwrap_or(0),
        networks_forward: timing(std::mem::take(&mut times[0])),
        render_forward: timing(std::mem::take(&mut times[1])),
        frozen_and_losses_forward: timing(std::mem::take(&mut times[2])),
        backward: timing(std::mem::take(&mut times[3])),
        adam: timing(std::mem::take(&mut times[4])),
        step: timing(std::mem::take(&mut times[5])),
        networks_forward_backward: timing(std::mem::take(&mut times[6])),
        peak_rss_mib: peak_rss_mib(),
    })
}
