//! Serde types of the per-object files the stages exchange:
//! `prep/<object>/meta.json` and `views/<object>.json`. Each carries a
//! `schema_version`, bumped on any incompatible change.

use crate::camera::CameraRecord;
use crate::clean::CleanReport;
use crate::topology::Topology;
use serde::{Deserialize, Serialize};

/// Version of the metadata and views schemas written by this build.
pub const SCHEMA_VERSION: u32 = 1;

/// Name and version of the program that wrote a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Generator {
    pub name: String,
    pub version: String,
}

impl Generator {
    pub fn new(name: &str) -> Self {
        Self { name: name.to_string(), version: env!("CARGO_PKG_VERSION").to_string() }
    }
}

/// Where an object came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Source {
    /// The collection argument as given (zip or folder).
    pub collection: String,
    /// Path of the mesh inside the collection (zip member or relative path).
    pub path: String,
    /// SHA-256 of the mesh file's bytes.
    pub sha256: String,
    pub format: String,
}

/// `p_normalised = (p_source - center) * scale`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub center: [f64; 3],
    pub scale: f64,
}

/// One smoothing level as written to `level<k>.ply`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelMeta {
    pub level: u32,
    pub file: String,
    pub sha256: String,
    pub vertices: usize,
    pub faces: usize,
    pub area: f64,
    pub volume: f64,
    /// Smoothing parameters (`null` for level 0).
    pub smoothing: Option<serde_json::Value>,
    /// Mean angle (degrees) between this level's face normals and level 0's.
    pub mean_normal_change_deg: f64,
    /// Largest vertex displacement from level 0 (unit-sphere units).
    pub max_displacement: f64,
}

/// `prep/<object>/meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectMeta {
    pub schema_version: u32,
    pub generator: Generator,
    pub object: String,
    pub category: String,
    pub split: String,
    pub source: Source,
    pub config_sha256: String,
    pub config: serde_json::Value,
    pub normalisation: Normalisation,
    /// Topology of the mesh as read from the file.
    pub source_topology: Topology,
    /// Topology after cleaning (what the levels have).
    pub topology: Topology,
    pub cleaning: CleanReport,
    pub levels: Vec<LevelMeta>,
    pub warnings: Vec<String>,
}

/// Principal axes of the area-weighted surface covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pca {
    /// Eigenvalues, largest first.
    pub eigenvalues: [f64; 3],
    /// Unit eigenvectors in the same order (largest, middle, smallest); each
    /// signed so that its largest-magnitude component is positive.
    pub axes: [[f64; 3]; 3],
}

/// One of the chosen viewpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Viewpoint {
    /// Index in the Fibonacci lattice.
    pub lattice_index: usize,
    /// Unit direction from the origin to the camera.
    pub direction: [f64; 3],
    /// acos(|p . a_min|) in degrees.
    pub angle_to_min_axis_deg: f64,
}

/// One front view and its six silhouette views.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// `(viewpoint * 4 + up) * 3 + scale`.
    pub view: usize,
    pub viewpoint: usize,
    pub up: usize,
    pub scale_index: usize,
    /// The object is scaled by this about the origin before rendering.
    pub object_scale: f64,
    /// Row-major 4x4 model-to-world matrix (the object scale).
    pub model_to_world: [[f64; 4]; 4],
    pub front: CameraRecord,
    /// 0 front, 1 back, 2 left, 3 right, 4 top, 5 bottom (DESIGN.md section 3).
    pub silhouettes: Vec<CameraRecord>,
}

/// `views/<object>.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewsFile {
    pub schema_version: u32,
    pub generator: Generator,
    pub object: String,
    /// SHA-256 of the `level0.ply` the PCA was computed from.
    pub level0_sha256: String,
    pub config_sha256: String,
    pub config: serde_json::Value,
    pub pca: Pca,
    pub viewpoints: Vec<Viewpoint>,
    pub views: Vec<View>,
}

/// `<key>.json` of a shard sample: everything needed to reproduce its
/// images from the level mesh alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleMeta {
    pub schema_version: u32,
    pub key: String,
    pub object: String,
    pub category: String,
    pub split: String,
    pub level: u32,
    /// The front view and its six silhouette cameras, as in `views/<object>.json`
    /// (flattened: `view`, `viewpoint`, `up`, `scale_index`, `object_scale`,
    /// `model_to_world`, `front`, `silhouettes`).
    #[serde(flatten)]
    pub view: View,
    /// How `depth.png` encodes camera-space depth along -z.
    pub depth: serde_json::Value,
    /// How `normal.png` encodes the camera-space shading normal.
    pub normal_encoding: String,
    /// The level mesh (`prep/<object>/level<k>.ply`) and its SHA-256.
    pub level_mesh: String,
    pub level_sha256: String,
    pub normalisation: Normalisation,
    pub pca: Pca,
    pub source: Source,
    /// Whether `sketch.png` is present.
    pub has_sketch: bool,
    pub generator: Generator,
}

/// One shard in `shards/manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestShard {
    /// Path relative to `shards/`, e.g. `train/fourleg-0381.tar`.
    pub path: String,
    pub object: String,
    pub split: String,
    pub category: String,
    pub samples: usize,
    pub bytes: u64,
    pub sha256: String,
    pub has_sketches: bool,
}

/// `shards/manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub schema_version: u32,
    pub generator: Generator,
    pub config_sha256: String,
    pub config: serde_json::Value,
    /// Samples per split.
    pub samples: std::collections::BTreeMap<String, usize>,
    pub shards: Vec<ManifestShard>,
}
