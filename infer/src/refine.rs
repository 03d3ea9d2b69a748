//! `--refine N`: any [`Reconstruct`] followed by N steps of test-time
//! refinement through the front view ([`rdsr_train::refine`]): the
//! antialiased front silhouette against the drawing's mask, the frozen
//! SR-Net's sketch of the mesh against the drawing (Eq. 9) when there is an
//! SR-Net (a learned model's own, or `--sr RUN`), and Eq. 12-14.

use crate::reconstruct::{Method, Options, Prediction, Reconstruct};
use crate::sketch_input::Prepared;
use anyhow::{Context as _, Result};
use rdsr_formats::Mesh;
use rdsr_train::refine::{NoSketch, RefineConfig, Refiner, Run, SrSketch, Start};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A reconstruction refined by a [`Refiner`].
pub struct Refined {
    inner: Box<dyn Reconstruct>,
    refiner: Arc<Refiner>,
    /// The inflation whose front normals are the normal prior's target.
    inflation: crate::inflate::InflateConfig,
}

/// The refinement options of `rdsr-infer` (flattened into its arguments).
/// `rdsr-eval` repeats the three fields: it flattens its own arguments as
/// an `Option`, which clap (4.6) then no longer finds when they hold a
/// nested flattened struct.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RefineArgs {
    /// Steps of test-time refinement through the front view (default:
    /// 80 with --method sdnet, 0 otherwise; 0 turns it off).
    #[arg(long)]
    pub refine: Option<usize>,
    /// Refinement's learning rate, resolution and weights (TOML; the keys of
    /// `rdsr_train::refine::RefineConfig`, the others at their defaults).
    #[arg(long)]
    pub refine_config: Option<PathBuf>,
    /// The SR-Net run of refinement's sketch term (default: the model's own;
    /// e.g. `--method inflate --refine 50 --sr models/fourleg-cpu/sr`).
    #[arg(long)]
    pub sr: Option<PathBuf>,
}

/// The reconstructor of `method` ([`crate::load::load`], a model on
/// `backend`) refined as `args` say (by default
/// [`Method::default_refine_steps`]).
pub fn load(
    method: Method,
    model: Option<&Path>,
    args: &RefineArgs,
    inflation: crate::inflate::InflateConfig,
    backend: rdsr_train::backend::Backend,
) -> Result<Box<dyn Reconstruct>> {
    let config = config(method, args)?;
    if args.sr.is_some() && config.steps == 0 {
        anyhow::bail!("--sr is the SR-Net of refinement: give --refine N (N > 0) with it");
    }
    wrap(crate::load::load(method, model, inflation.clone(), backend)?, config, args.sr.as_deref(), inflation)
}

/// The refinement `args` ask of `method`: `--refine-config`'s file (else
/// the defaults) with its steps replaced by `--refine N` when given, and by
/// [`Method::default_refine_steps`] when neither the flag nor a file says.
pub fn config(method: Method, args: &RefineArgs) -> Result<RefineConfig> {
    let (steps, config) = match &args.refine_config {
        Some(p) => {
            let c = RefineConfig::read(p)?;
            (c.steps, c)
        }
        None => (method.default_refine_steps(), RefineConfig::default()),
    };
    Ok(RefineConfig { steps: args.refine.unwrap_or(steps), ..config })
}

/// `rec` refined by `config` (itself when its `steps` is 0). The SR-Net
/// of the sketch term is `sr`, else the learned model's own; without
/// either, the silhouette and the regularisers alone refine it.
/// The normal prior's target is the silhouette inflated by `inflation`.
pub fn wrap(
    rec: Box<dyn Reconstruct>,
    config: RefineConfig,
    sr: Option<&Path>,
    inflation: crate::inflate::InflateConfig,
) -> Result<Box<dyn Reconstruct>> {
    if config.steps == 0 {
        return Ok(rec);
    }
    let sr: Option<PathBuf> = sr.map(Path::to_path_buf).or_else(|| rec.sr_run());
    let refiner = Arc::new(Refiner::new(config, sr.as_deref())?);
    Ok(refinable(rec, refiner, inflation))
}

/// `rec` refined by `refiner` (which may be shared), also when its config
/// has 0 steps: [`Options::refine_steps`] then still turns refinement on.
pub fn refinable(
    rec: Box<dyn Reconstruct>,
    refiner: Arc<Refiner>,
    inflation: crate::inflate::InflateConfig,
) -> Box<dyn Reconstruct> {
    Box::new(Refined { inner: rec, refiner, inflation })
}

impl Reconstruct for Refined {
    fn method(&self) -> Method {
        self.inner.method()
    }
    fn label(&self) -> &'static str {
        self.inner.label()
    }
    fn guides_refinement(&self) -> bool {
        self.inner.guides_refinement()
    }
    fn builds_in_front_camera(&self) -> bool {
        self.inner.builds_in_front_camera()
    }
    fn reconstruct(&self, input: &Prepared) -> Result<Prediction> {
        self.reconstruct_with(input, &Options::default())
    }
    fn reconstruct_with(&self, input: &Prepared, options: &Options<'_>) -> Result<Prediction> {
        let steps = options.refine_steps.unwrap_or(self.refiner.config.steps);
        let p = self.inner.reconstruct_with(input, options)?;
        if steps == 0 {
            return Ok(p);
        }
        let size = input.mask.width() as usize;
        let config = &self.refiner.config;
        let learned = self.inner.guides_refinement();
        let from_inflation = learned && config.start == Start::Inflation;
        let inflated = match self.refiner.uses_normal_prior() || from_inflation {
            true => Some(crate::inflate::inflate(&input.mask, &self.inflation)?),
            false => None,
        };
        let prior = inflated.as_ref().map(|i| &i.mesh);
        let (start, regions) = match (from_inflation, &inflated) {
            (true, Some(i)) => (&i.mesh, i.regions),
            _ => (&p.mesh, p.regions),
        };
        let guided = learned && (config.views_weight > 0.0 || config.depth_weight > 0.0);
        let run = Run {
            steps: Some(steps),
            prior: prior.map(|m| (&m.positions[..], &m.faces[..])),
            guide: guided.then(|| (&p.mesh.positions[..], &p.mesh.faces[..])),
            progress: options.progress,
        };
        let r = self
            .refiner
            .refine(&start.positions, &start.faces, input.sketch.as_raw(), input.mask.as_raw(), size, &run)
            .with_context(|| format!("refining the {} mesh", self.inner.method().name()))?;
        let mesh = Mesh::new(r.positions, start.faces.clone());
        Ok(Prediction { mesh, normals: r.normals, regions, unrefined: Some(p.mesh), refine_losses: r.losses })
    }
    fn needs_sketch(&self) -> bool {
        self.inner.needs_sketch() || self.refiner.uses_sketch()
    }
    fn target_extent(&self) -> Option<f64> {
        self.inner.target_extent()
    }
    /// The refinement's own SR-Net draws any mesh (the inflation refined with `--sr` too).
    fn sketch_of(&self, mesh: &Mesh) -> std::result::Result<SrSketch, NoSketch> {
        if self.refiner.uses_sketch() {
            self.refiner.sketch_of(&mesh.positions, &mesh.faces)
        } else {
            self.inner.sketch_of(mesh)
        }
    }
    fn sr_run(&self) -> Option<PathBuf> {
        self.refiner.sr_run.clone()
    }
    fn refine_steps(&self) -> usize {
        self.refiner.config.steps
    }
    fn refinement(&self) -> String {
        let c = &self.refiner.config;
        let learned = self.inner.guides_refinement();
        let mut s = match (learned, c.start) {
            (true, Start::Inflation) => format!("{} Adam steps on the drawing's inflation", c.steps),
            _ => format!("{} Adam steps on the {} mesh", c.steps, self.inner.method().name()),
        };
        if learned && c.views_weight > 0.0 {
            s += &format!(", the five unseen views against the SD-Net mesh's (x {})", c.views_weight);
        }
        if learned && c.depth_weight > 0.0 {
            s += &format!(", the front's relative depth against the SD-Net mesh's (x {})", c.depth_weight);
        }
        s += ", the front view: silhouette";
        if let Some(sr) = &self.refiner.sr_run {
            s += &format!(", SR-Net sketch (x {}, {})", c.sketch_weight, sr.display());
        }
        if self.refiner.uses_normal_prior() {
            s += &format!(
                ", the inflation's normals (x {} at {}x{})",
                c.normal_prior_weight, c.normal_prior_resolution, c.normal_prior_resolution
            );
        }
        s + ", Eq. 12-14"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_come_from_the_flag_then_the_file_then_the_method() {
        let dir = tempfile::tempdir().unwrap();
        let with = dir.path().join("with.toml");
        std::fs::write(&with, "steps = 7\nlearning_rate = 0.01\n").unwrap();
        let without = dir.path().join("without.toml");
        std::fs::write(&without, "edge_weight = 0.5\n").unwrap();
        let args = |refine: Option<usize>, file: Option<&Path>| RefineArgs {
            refine,
            refine_config: file.map(Path::to_path_buf),
            sr: None,
        };
        let steps = |m, a: &RefineArgs| config(m, a).unwrap().steps;
        assert_eq!(steps(Method::Sdnet, &args(None, None)), rdsr_train::refine::DEFAULT_STEPS);
        assert_eq!(steps(Method::Inflate, &args(None, None)), 0);
        assert_eq!(steps(Method::Inflate, &args(None, Some(&with))), 7);
        assert_eq!(config(Method::Inflate, &args(None, Some(&with))).unwrap().learning_rate, 0.01);
        assert_eq!(steps(Method::Sdnet, &args(Some(3), Some(&with))), 3);
        assert_eq!(steps(Method::Inflate, &args(None, Some(&without))), rdsr_train::refine::DEFAULT_STEPS);
        assert_eq!(config(Method::Sdnet, &args(None, Some(&without))).unwrap().edge_weight, 0.5);
        std::fs::write(&without, "stepz = 1\n").unwrap();
        let e = config(Method::Sdnet, &args(None, Some(&without))).unwrap_err().to_string();
        assert!(e.contains("without.toml") && e.contains("stepz"), "{e}");
    }
}
