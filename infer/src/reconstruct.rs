//! The one sketch-to-mesh path of `rdsr-infer` and `rdsr-eval`: a
//! [`Method`] names how a drawing becomes a mesh, [`crate::load`] gives
//! its [`Reconstruct`] (the Poisson inflation, the template sphere or a
//! trained model, [`crate::learned`]), and every reconstruction comes back
//! as a [`Prediction`]. Refinement ([`crate::refine`]) wraps any of them.
//! What a caller needs to know of a method is asked of the trait (its
//! label, whether it guides refinement, ...), never by comparing methods.

use crate::inflate::{inflate, InflateConfig};
use crate::sketch_input::Prepared;
use anyhow::Result;
use glam::DVec3;
use rdsr_formats::Mesh;
use rdsr_train::refine::{NoSketch, SrSketch};

/// How a sketch becomes a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// SD-Net + DM-Net from an `rdsr-train sd` run folder or a shipped model (--model).
    Sdnet,
    /// Poisson inflation of the silhouette; needs no model.
    Inflate,
    /// The template: an icosphere of radius 0.5 (level 4, 2562 vertices), whatever the input.
    Sphere,
}

impl Method {
    /// The name of the method on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Sdnet => "sdnet",
            Method::Inflate => "inflate",
            Method::Sphere => "sphere",
        }
    }

    /// One line on what the method does (the evaluation report's).
    pub fn describe(self) -> &'static str {
        match self {
            Method::Sdnet => "SD-Net + DM-Net",
            Method::Inflate => "Poisson inflation of the sample's mask (no model)",
            Method::Sphere => "the template icosphere, radius 0.5, level 4 (2562 vertices), for every sample",
        }
    }

    /// The steps of `--refine` when it is not given:
    /// [`rdsr_train::refine::DEFAULT_STEPS`] for a learned model, none for the baselines.
    pub fn default_refine_steps(self) -> usize {
        match self {
            Method::Sdnet => rdsr_train::refine::DEFAULT_STEPS,
            Method::Inflate | Method::Sphere => 0,
        }
    }
}

/// A reconstruction: the mesh in the front camera's frame (DESIGN.md
/// section 6), its unit vertex normals, and the silhouette regions it was
/// made from.
pub struct Prediction {
    pub mesh: Mesh,
    pub normals: Vec<DVec3>,
    pub regions: usize,
    /// The mesh before test-time refinement (`--refine`), when it was refined.
    pub unrefined: Option<Mesh>,
    /// The refinement's loss before each step and after the last (empty when not refined).
    pub refine_losses: Vec<f64>,
}

/// What one reconstruction may change and report: the refinement's steps
/// (instead of the reconstructor's own) and its progress (`rdsr-infer serve`).
#[derive(Default)]
pub struct Options<'a> {
    pub refine_steps: Option<usize>,
    /// See [`rdsr_train::refine::Run::progress`]: false cancels.
    pub progress: Option<&'a (dyn Fn(usize, usize) -> bool + Sync)>,
}

/// A way to turn a prepared drawing into a mesh. Implementations are
/// shared by evaluation threads.
pub trait Reconstruct: Send + Sync {
    /// The method it implements (its name, the served method's key).
    fn method(&self) -> Method;
    /// What it is called in messages ("inflation", "SD-Net", "sphere").
    fn label(&self) -> &'static str;
    /// Whether its mesh knows the unseen views, so that refinement starts
    /// from the drawing's inflation with this mesh as the guide (a learned
    /// model's); the baselines are refined from themselves.
    fn guides_refinement(&self) -> bool {
        false
    }
    /// Whether its mesh is built through [`crate::front`]'s camera (the
    /// inflation), so that a dataset sample's front camera must be that one.
    fn builds_in_front_camera(&self) -> bool {
        false
    }
    /// The mesh of `input` (its sketch and silhouette, 128x128).
    fn reconstruct(&self, input: &Prepared) -> Result<Prediction>;
    /// The mesh of `input` as `options` say; only refinement reads them.
    fn reconstruct_with(&self, input: &Prepared, _options: &Options<'_>) -> Result<Prediction> {
        self.reconstruct(input)
    }
    /// Whether it reads the sketch (else only the silhouette).
    fn needs_sketch(&self) -> bool {
        false
    }
    /// The object extent (pixels at 128x128) the drawings should be scaled
    /// to, when the method knows it (a model's training masks).
    fn target_extent(&self) -> Option<f64> {
        None
    }
    /// SR-Net's sketch of a mesh's front normal map, or why there is none.
    fn sketch_of(&self, _mesh: &Mesh) -> std::result::Result<SrSketch, NoSketch> {
        Err(NoSketch("needs a trained model: --method sdnet --model RUN".to_string()))
    }
    /// The SR-Net run folder it draws with (a learned model's), if any.
    fn sr_run(&self) -> Option<std::path::PathBuf> {
        None
    }
    /// The steps of test-time refinement after it (`--refine`).
    fn refine_steps(&self) -> usize {
        0
    }
    /// What its test-time refinement does, in words (the evaluation
    /// report's; empty when it has none).
    fn refinement(&self) -> String {
        String::new()
    }
}

/// Poisson inflation of the silhouette ([`crate::inflate`]).
pub struct Inflation(pub InflateConfig);

impl Reconstruct for Inflation {
    fn method(&self) -> Method {
        Method::Inflate
    }
    fn label(&self) -> &'static str {
        "inflation"
    }
    fn builds_in_front_camera(&self) -> bool {
        true
    }
    fn reconstruct(&self, input: &Prepared) -> Result<Prediction> {
        let i = inflate(&input.mask, &self.0)?;
        Ok(Prediction {
            mesh: i.mesh,
            normals: i.normals,
            regions: i.regions,
            unrefined: None,
            refine_losses: Vec::new(),
        })
    }
}

/// Radius of the sphere baseline (SD-Net's template).
pub const SPHERE_RADIUS: f64 = 0.5;
/// Subdivision level of the sphere baseline.
pub const SPHERE_LEVEL: u32 = 4;

/// The sphere baseline's mesh and vertex normals.
pub fn sphere_mesh() -> (Mesh, Vec<DVec3>) {
    let mut m = rdsr_data::icosphere::icosphere(SPHERE_LEVEL);
    let normals = m.positions.iter().map(|p| p.normalize()).collect();
    for p in &mut m.positions {
        *p *= SPHERE_RADIUS;
    }
    (m, normals)
}

/// The template sphere, whatever the input: the floor every method must beat.
pub struct Sphere;

impl Reconstruct for Sphere {
    fn method(&self) -> Method {
        Method::Sphere
    }
    fn label(&self) -> &'static str {
        "sphere"
    }
    fn reconstruct(&self, _input: &Prepared) -> Result<Prediction> {
        let (mesh, normals) = sphere_mesh();
        Ok(Prediction { mesh, normals, regions: 1, unrefined: None, refine_losses: Vec::new() })
    }
}
