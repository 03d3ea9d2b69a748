//! `--method sdnet`: the mesh generator of an `rdsr-train sd` run folder
//! (SD-Net + DM-Net, its newest checkpoint) on a sketch in the dataset's
//! form, on the CPU. Its run folder also says how large the training masks
//! were (their median extent), which the sketch preprocessing scales to.

use anyhow::{bail, Context as _, Result};
use glam::DVec3;
use rdsr_formats::Mesh;
use rdsr_train::tasks::sd::{load_run, SdRun};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// SR-Net's sketch of a reconstruction (`resolution x resolution` in [0, 1]), or why there is none.
pub type SrSketch = std::result::Result<Vec<f32>, String>;

/// A loaded model. The networks run one sketch at a time (behind a lock,
/// so that evaluation threads can share one model).
pub struct Learned {
    run: Mutex<SdRun>,
    pub dir: PathBuf,
    /// The median front-mask extent of the training masks, pixels at 128x128.
    pub median_extent: Option<f64>,
    pub resolution: usize,
}

/// The model a method needs: `model` loaded for `--method sdnet` (`sdnet`),
/// none for the others. `--method sdnet` without `--model`, and `--model`
/// with another method, are refused (`rdsr-infer` and `rdsr-eval` alike).
pub fn for_method(sdnet: bool, model: Option<&Path>) -> Result<Option<Box<Learned>>> {
    match (sdnet, model) {
        (true, Some(m)) => Ok(Some(Box::new(Learned::load(m)?))),
        (true, None) => bail!("--method sdnet needs --model <an rdsr-train sd run folder>"),
        (false, Some(_)) => bail!("--model is only used with --method sdnet"),
        (false, None) => Ok(None),
    }
}

impl Learned {
    /// Loads `dir`; a missing folder, a folder that is not an `rdsr-train sd`
    /// run, or one made by another version is an error naming it.
    pub fn load(dir: &Path) -> Result<Self> {
        let device = rdsr_train::backend::Backend::Flex.device();
        let run = load_run(dir, &device).with_context(|| format!("--model {}", dir.display()))?;
        Ok(Self {
            median_extent: run.median_extent,
            resolution: run.config.model.resolution,
            run: Mutex::new(run),
            dir: dir.into(),
        })
    }

    /// The mesh (in the front camera's frame and the dataset's scale) and
    /// its vertex normals for a `size x size` sketch and mask (L8, 255 = set).
    pub fn reconstruct(&self, sketch: &[u8], mask: &[u8], size: usize) -> Result<(Mesh, Vec<DVec3>)> {
        let r = self.run.lock().unwrap().reconstruct(sketch, mask, size, false)?;
        Ok((Mesh::new(r.positions, r.faces), r.normals))
    }

    /// [`Learned::reconstruct`], with the frozen SR-Net's sketch of the
    /// mesh's normal map (`resolution x resolution` in [0, 1]) or why there is none.
    pub fn reconstruct_with_sketch(
        &self,
        sketch: &[u8],
        mask: &[u8],
        size: usize,
    ) -> Result<(Mesh, Vec<DVec3>, SrSketch)> {
        let r = self.run.lock().unwrap().reconstruct(sketch, mask, size, true)?;
        Ok((Mesh::new(r.positions, r.faces), r.normals, r.sr_sketch))
    }
}
