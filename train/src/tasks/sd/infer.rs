//! The mesh generator at inference: a trained `rdsr-train sd` run (or a
//! shipped model) loaded on a device with the frozen SR-Net it was trained
//! with, and one sketch and mask turned into a mesh ([`SdRun::reconstruct`])
//! or a mesh into SR-Net's sketch of it ([`SdRun::sketch_of`]).

use super::config::SdConfig;
use super::model::{Context, SdModel};
use crate::engine::checkpoint;
use crate::host::{points, positions_tensor, to_host};
use crate::losses::sr::channel;
use crate::nets::unet::{SrNet, SKETCH};
use crate::render::vertex_normals;
use anyhow::{anyhow, bail, Result};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use std::path::Path;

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
    /// The folder of that SR-Net run (`<run>/sr` in a shipped model).
    pub sr_run: Option<std::path::PathBuf>,
}

/// A mesh in the front camera's frame with its unit vertex normals.
pub struct Reconstruction {
    pub positions: Vec<glam::DVec3>,
    pub faces: Vec<[u32; 3]>,
    pub normals: Vec<glam::DVec3>,
}

impl SdRun {
    /// The mesh of one sketch and its mask (`size x size` L8, 255 = line /
    /// object; `size` a multiple of the model's resolution, e.g. the
    /// shards' 128), reduced as the trainer streams them.
    pub fn reconstruct(&self, sketch: &[u8], mask: &[u8], size: usize) -> Result<Reconstruction> {
        let r = self.config.model.resolution;
        if !size.is_multiple_of(r) || sketch.len() != size * size || mask.len() != size * size {
            bail!("the sketch and mask must be {size}x{size}, a multiple of the model's {r}x{r}");
        }
        let device = self.device();
        let t = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, [1, 1, r, r]), &device);
        let s = t(crate::data::reduce_l8(sketch, size, r, true));
        let m = t(crate::data::reduce_l8(mask, size, r, false));
        let p = self.ctx.predict_mesh(&self.model, s, m);
        let normals = vertex_normals(p.verts.clone(), &self.ctx.topo.corners);
        Ok(Reconstruction {
            positions: points(&to_host(p.verts)?),
            faces: self.ctx.template.faces.clone(),
            normals: points(&to_host(normals)?),
        })
    }

    /// The frozen SR-Net's sketch (`r x r` in [0, 1]) of the front normal
    /// map of a mesh on the template (its vertex positions, in the front
    /// frame), or why there is none.
    pub fn sketch_of(&self, positions: &[glam::DVec3]) -> std::result::Result<Vec<f32>, String> {
        let sr = self.sr.as_ref().map_err(|e| e.clone())?;
        let nv = self.ctx.template.vertex_count();
        if positions.len() != nv {
            return Err(format!("the mesh has {} vertices, the template {nv}", positions.len()));
        }
        let verts = positions_tensor(positions, &self.device());
        let front = self.ctx.renderer.front(verts).map_err(|e| e.to_string())?;
        to_host(channel(&sr.forward(front.normal), SKETCH)).map_err(|e| e.to_string())
    }

    fn device(&self) -> Device {
        self.model.sd.head.weight.device()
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
    let sr = match &sr_run {
        Some(p) => crate::tasks::sr::load_run_on(Path::new(p), device)
            .map(|(_, m)| m.valid())
            .map_err(|e| format!("the SR-Net run {p} of run.json: {e}")),
        None => Err("the run has no SR-Net".to_string()),
    };
    let sr_run = sr_run.map(std::path::PathBuf::from);
    Ok(SdRun { config, model, ctx, median_extent, info, sr, sr_run })
}
