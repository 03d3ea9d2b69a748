//! `--method sdnet`: the mesh generator of an `rdsr-train sd` run folder
//! or a shipped model (SD-Net + DM-Net, its newest checkpoint) on a sketch
//! in the dataset's form, on the backend its loader names (`rdsr-infer
//! --backend`: the CPU or a GPU). Its
//! run folder also says how large the training masks were (their median
//! extent), which the sketch preprocessing scales to.

use crate::reconstruct::{Method, Prediction, Reconstruct};
use crate::sketch_input::Prepared;
use anyhow::{Context as _, Result};
use rdsr_formats::Mesh;
use rdsr_train::backend::Backend;
use rdsr_train::refine::{NoSketch, SrSketch};
use rdsr_train::tasks::sd::infer::{load_run, SdRun};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// A loaded model. The networks run one sketch at a time (behind a lock,
/// so that evaluation threads can share one model).
pub struct Learned {
    run: Mutex<SdRun>,
    pub dir: PathBuf,
    /// The median front-mask extent of the training masks, pixels at 128x128.
    pub median_extent: Option<f64>,
    pub resolution: usize,
}

impl Learned {
    /// Loads `dir` with its networks on `backend` (refinement stays on the
    /// CPU); a missing folder, a folder that is not an `rdsr-train sd` run,
    /// or one made by another version is an error naming it.
    pub fn load(dir: &Path, backend: Backend) -> Result<Self> {
        let device = backend.device();
        let run = load_run(dir, &device).with_context(|| format!("--model {}", dir.display()))?;
        Ok(Self {
            median_extent: run.median_extent,
            resolution: run.config.model.resolution,
            run: Mutex::new(run),
            dir: dir.into(),
        })
    }

    /// The run, also after a panic in another thread (`rdsr-infer serve`
    /// answers that request 500 and goes on): the networks hold no state
    /// that a panic halfway through a forward pass could leave wrong.
    fn run(&self) -> std::sync::MutexGuard<'_, SdRun> {
        self.run.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl Reconstruct for Learned {
    fn method(&self) -> Method {
        Method::Sdnet
    }
    fn label(&self) -> &'static str {
        "SD-Net"
    }
    fn guides_refinement(&self) -> bool {
        true
    }
    fn reconstruct(&self, input: &Prepared) -> Result<Prediction> {
        let size = input.sketch.width() as usize;
        let r = self.run().reconstruct(input.sketch.as_raw(), input.mask.as_raw(), size)?;
        Ok(Prediction {
            mesh: Mesh::new(r.positions, r.faces),
            normals: r.normals,
            regions: 1,
            unrefined: None,
            refine_losses: Vec::new(),
        })
    }
    fn needs_sketch(&self) -> bool {
        true
    }
    fn target_extent(&self) -> Option<f64> {
        self.median_extent
    }
    fn sr_run(&self) -> Option<PathBuf> {
        self.run().sr_run.clone()
    }
    fn sketch_of(&self, mesh: &Mesh) -> std::result::Result<SrSketch, NoSketch> {
        let values = self.run().sketch_of(&mesh.positions).map_err(NoSketch)?;
        Ok(SrSketch { values, resolution: self.resolution })
    }
}
