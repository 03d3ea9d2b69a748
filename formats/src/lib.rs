//! Shared data types and file formats of rdsr: the triangle mesh, its
//! readers and writers (OFF, OBJ, PLY), validation and cleaning, topology
//! statistics, the camera, per-object metadata, atomic output, the
//! pictures' canvas ([`picture`]), embedded font ([`font`]) and plots ([`plot`]), and the evaluation metrics ([`measure`]:
//! geometry only, shared by `rdsr-eval` and the trainer's validation).

pub mod atomic;
pub mod camera;
pub mod clean;
pub mod error;
pub mod font;
pub mod frame;
pub mod hash;
pub mod io;
pub mod measure;
pub mod mesh;
pub mod meta;
pub mod obj;
pub mod off;
pub mod picture;
pub mod plot;
pub mod ply;
pub mod png;
pub mod polygon;
pub mod rng;
pub mod shard;
pub mod stage;
pub mod summary;
pub mod toml_file;
pub mod topology;

pub use camera::{Camera, CameraRecord};
pub use error::{MeshError, MeshErrorKind};
pub use mesh::Mesh;
