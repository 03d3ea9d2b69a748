//! SR-Net at inference: a trained run's newest checkpoint loaded (for the
//! mesh generator's frozen SR-Net, or on its own), and `rdsr-train sr
//! predict`: a sketch (and optionally the silhouette) from any normal map.
//! The normal map (RGB, `(n + 1) / 2` as in the shards, background black)
//! is brought to the model's resolution (area average for an integer
//! factor, else a triangle filter); the outputs are L8 PNGs at that
//! resolution, 255 = line (or object), the sigmoid probability scaled to
//! 0..255, or thresholded at 0.5 with `binary`.

use super::config::SrConfig;
use crate::backend::Backend;
use crate::engine::checkpoint;
use crate::nets::unet::{SrNet, SILHOUETTE, SKETCH};
use anyhow::{anyhow, bail, Result};
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_formats::atomic::write_atomic;
use rdsr_formats::png::encode_l8;
use std::path::Path;

/// The normal map at `r x r`, channels first in [0, 1].
pub fn read_normal(path: &Path, r: usize) -> Result<Vec<f32>> {
    let img = image::open(path).map_err(|e| anyhow!("{}: {e}", path.display()))?.to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let img = if w == h && w % r == 0 {
        img
    } else {
        image::imageops::resize(&img, r as u32, r as u32, image::imageops::FilterType::Triangle)
    };
    let w = img.width() as usize;
    Ok(crate::data::reduce_rgb8(&img.into_raw(), w, r))
}

fn to_l8(p: &[f32], binary: bool) -> Vec<u8> {
    p.iter()
        .map(|&v| {
            if binary {
                if v > 0.5 {
                    255
                } else {
                    0
                }
            } else {
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            }
        })
        .collect()
}

/// Renders `normal` with the run's newest checkpoint into `out` (sketch) and `silhouette`.
pub fn predict(
    run: &Path,
    normal: &Path,
    out: &Path,
    silhouette: Option<&Path>,
    binary: bool,
    backend: Backend,
) -> Result<()> {
    let (cfg, model) = load_run(run, backend)?;
    let r = cfg.model.resolution;
    let x = read_normal(normal, r)?;
    let device = model.head.weight.device();
    let y = model.forward(Tensor::<4>::from_data(TensorData::new(x, [1, 3, r, r]), &device));
    let v = crate::host::to_host(y)?;
    let rr = r * r;
    write_atomic(out, &encode_l8(&to_l8(&v[SKETCH * rr..(SKETCH + 1) * rr], binary), r as u32, r as u32))?;
    if let Some(s) = silhouette {
        write_atomic(s, &encode_l8(&to_l8(&v[SILHOUETTE * rr..(SILHOUETTE + 1) * rr], binary), r as u32, r as u32))?;
    }
    Ok(())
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
