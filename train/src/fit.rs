//! `rdsr-train fit`: deforms the template icosphere to one shard sample's
//! six silhouettes by gradient descent through the soft renderer (as
//! PyTorch3D's "fit a mesh via silhouette rendering" tutorial): Adam on the
//! vertex offsets, the mean squared silhouette error plus a uniform
//! Laplacian and an edge-length term. A check that the renderer's gradients
//! move a mesh where the dataset's cameras say it is, and that it has the
//! size they say: the IoU and the pixel count of `fit.csv` are those of the
//! mesh's hard silhouettes (the z-buffer of the geometry), never of the
//! differentiable image.

use crate::backend::Backend;
use crate::host::{points, to_host};
use crate::render::Renderer;
use crate::template::Template;
use anyhow::{anyhow, bail, Context, Result};
use burn::module::{Module, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use indicatif::{ProgressBar, ProgressStyle};
use rdsr_formats::frame::FrontFrame;
use rdsr_formats::measure::metrics::mask_iou;
use rdsr_formats::shard::DecodedSample;
use rdsr_npr::render::silhouette::SilhouetteConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `rdsr-train fit` does.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FitOptions {
    pub shards: PathBuf,
    pub key: String,
    pub out: PathBuf,
    pub steps: usize,
    pub learning_rate: f64,
    /// Icosphere subdivision level (4: 2562 vertices) and radius.
    pub level: u32,
    pub radius: f64,
    pub laplacian_weight: f64,
    pub edge_weight: f64,
    pub soft: SilhouetteConfig,
    #[serde(skip)]
    pub backend: Backend,
    #[serde(skip)]
    pub quiet: bool,
}

impl FitOptions {
    pub fn new(shards: PathBuf, key: String, out: PathBuf) -> Self {
        Self {
            shards,
            key,
            out,
            steps: 300,
            learning_rate: 0.01,
            level: 4,
            radius: 0.5,
            laplacian_weight: 1.0,
            edge_weight: 1.0,
            soft: SilhouetteConfig::default(),
            backend: Backend::Flex,
            quiet: false,
        }
    }
}

/// How a fit went.
#[derive(Debug, Clone, Serialize)]
pub struct FitSummary {
    pub steps: usize,
    /// Six-view IoU of the hard silhouettes at the start and at the end.
    pub first_iou: f64,
    pub final_iou: f64,
    /// Pixels of the fitted mesh's hard silhouettes over the target's, six views.
    pub pixel_ratio: f64,
    pub final_loss: f64,
    /// Median wall time of a step (forward, backward and Adam), ms.
    pub median_step_ms: f64,
}

/// The vertex offsets being optimised (here and by [`crate::refine`]).
#[derive(Module, Debug)]
pub(crate) struct Offsets {
    pub(crate) delta: Param<Tensor<3>>,
}

/// The decoded sample of `key` from the shards listed in `manifest.json`.
pub fn find_sample(shards: &Path, key: &str) -> Result<DecodedSample> {
    let object = key
        .rfind("_l")
        .map(|i| &key[..i])
        .ok_or_else(|| anyhow!("{key}: not a sample key (<object>_l<level>_v<view>)"))?;
    let root = crate::location::Location::of_path(shards)?;
    let mloc = root.join("manifest.json");
    let mpath = mloc.name();
    let manifest: rdsr_formats::meta::Manifest = serde_json::from_slice(&mloc.read_all()?)
        .with_context(|| format!("{}: not a shard manifest", mpath.display()))?;
    let entry = manifest
        .shards
        .iter()
        .find(|s| s.object == object)
        .ok_or_else(|| anyhow!("{}: no shard of object {object} (from key {key})", mpath.display()))?;
    let at = root.join(&entry.path);
    let path = at.name();
    let raw = at.read_with(|r| rdsr_formats::shard::read_shard_from(r, &path))?;
    let sample = raw.iter().find(|s| s.key == key).ok_or_else(|| anyhow!("{}: no sample {key}", path.display()))?;
    Ok(sample.decode(&path)?)
}

/// The mean IoU over `views` of hard silhouettes `pred` (the z-buffer's
/// coverage) against the target's `> 0.5`, and the ratio of their pixel counts.
pub fn six_view_iou(pred: &[bool], target: &[f32], views: usize) -> (f64, f64) {
    let n = pred.len() / views;
    let truth: Vec<bool> = target.iter().map(|&t| t > 0.5).collect();
    let iou = (0..views).map(|k| mask_iou(&pred[k * n..(k + 1) * n], &truth[k * n..(k + 1) * n])).sum::<f64>();
    let count = |m: &[bool]| m.iter().filter(|&&x| x).count() as f64;
    (iou / views as f64, count(pred) / count(&truth).max(1.0))
}

/// Fits, writes `fit.obj`, `fit.csv` and `fit.png` into `o.out`.
pub fn fit(o: &FitOptions) -> Result<FitSummary> {
    let sample = find_sample(&o.shards, &o.key)?;
    let frame = FrontFrame::of_view(&sample.meta.view);
    let cams = frame.cameras();
    let (w, h) = (frame.width as usize, frame.height as usize);
    let device: Device = o.backend.device();
    let ad = device.clone().autodiff();
    let template = Template::icosphere(o.level, o.radius);
    let renderer = Renderer::new(template.vertex_count(), template.faces.clone(), &cams, &cams[0], o.soft, &ad)?;
    let topo = template.topology(&ad);
    let target_host: Vec<f32> = sample.silhouettes.iter().flatten().map(|&v| v as f32 / 255.0).collect();
    let target = Tensor::<4>::from_data(TensorData::new(target_host.clone(), [1, 6, h, w]), &ad);
    let base = template.tensor(&ad);
    let mut model = Offsets { delta: Param::from_tensor(Tensor::zeros([1, template.vertex_count(), 3], &ad)) };
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    std::fs::create_dir_all(&o.out).with_context(|| format!("{}: cannot create", o.out.display()))?;

    let bar = if o.quiet { ProgressBar::hidden() } else { ProgressBar::new(o.steps as u64) };
    bar.set_style(ProgressStyle::with_template("fit {bar:30} {pos}/{len} {msg}").unwrap());
    let mut rows: Vec<(usize, f64, f64, f64)> = Vec::new();
    let mut times = Vec::new();
    let mut last_hard = vec![false; 6 * w * h];
    let mut last_sil = vec![0f32; 6 * w * h];
    for step in 0..=o.steps {
        let t0 = Instant::now();
        let verts = base.clone() + model.delta.val();
        let host_verts = to_host(verts.clone())?;
        let sil = renderer.silhouettes(verts.clone())?;
        let sil_loss = (sil.clone() - target.clone()).powi_scalar(2).mean();
        let lap = topo.laplacian(verts.clone());
        let lap_loss = (lap.clone() * lap).sum_dim(2).add_scalar(1e-12).sqrt().mean();
        let edge_loss = topo.edge_lengths2(verts).mean();
        let loss = sil_loss + lap_loss.mul_scalar(o.laplacian_weight) + edge_loss.mul_scalar(o.edge_weight);
        let value = loss.clone().into_scalar::<f32>() as f64;
        if !value.is_finite() {
            bail!("the loss is {value} at step {step} (lower the learning rate?)");
        }
        last_hard = renderer.hard_silhouettes(&host_verts, 1)?;
        let (iou, ratio) = six_view_iou(&last_hard, &target_host, 6);
        rows.push((step, value, iou, ratio));
        if step == o.steps {
            // The rendered silhouettes are only drawn in fit.png: copied once, at the end.
            last_sil = to_host(sil)?;
            break;
        }
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(o.learning_rate, model, grads);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        bar.set_message(format!("loss {value:.4} iou {iou:.3} {:.0} ms/step", times[times.len() - 1]));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let verts = to_host(base + model.delta.val())?;
    write_outputs(o, &template, &verts, &rows, &target_host, (&last_sil, &last_hard), (w, h))?;
    times.sort_by(f64::total_cmp);
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    Ok(FitSummary {
        steps: o.steps,
        first_iou: first.2,
        final_iou: last.2,
        pixel_ratio: last.3,
        final_loss: last.1,
        median_step_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
    })
}

fn write_outputs(
    o: &FitOptions,
    template: &Template,
    verts: &[f32],
    rows: &[(usize, f64, f64, f64)],
    target: &[f32],
    (fitted, hard): (&[f32], &[bool]),
    (w, h): (usize, usize),
) -> Result<()> {
    use rdsr_formats::atomic::write_atomic;
    let mesh = rdsr_formats::Mesh::new(points(verts), template.faces.clone());
    let mut obj = Vec::new();
    rdsr_formats::obj::write_obj(&mesh, &mut obj)?;
    let path = o.out.join("fit.obj");
    write_atomic(&path, &obj).with_context(|| format!("{}: cannot write", path.display()))?;
    let mut csv = String::from("step,loss,iou,pixel_ratio\n");
    for (s, l, i, r) in rows {
        csv.push_str(&format!("{s},{l:.6},{i:.5},{r:.5}\n"));
    }
    let path = o.out.join("fit.csv");
    write_atomic(&path, csv.as_bytes()).with_context(|| format!("{}: cannot write", path.display()))?;
    let png = crate::plot::fit_sheet(&o.key, target, fitted, hard, (w, h), rows).map_err(|e| anyhow::anyhow!(e))?;
    let path = o.out.join("fit.png");
    write_atomic(&path, &png).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}
