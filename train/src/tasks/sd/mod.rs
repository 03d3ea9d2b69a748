//! `rdsr-train sd`: the mesh generator (the paper's Sec. 3.2-3.4, DESIGN.md
//! section 6) in Burn's layout: its configuration ([`config`]), its
//! networks and forward pass ([`model`]), its training task ([`task`],
//! Eq. 5-14) and its inference ([`infer`], what `rdsr-infer` and
//! `rdsr-eval` load).

pub mod config;
pub mod infer;
pub mod model;
pub mod task;

pub use config::{RenderConfig, SdConfig, SdModelConfig, CAMERA_DISTANCE, FOV_Y_DEG};
pub use infer::{load_run, Reconstruction, SdRun};
pub use model::{Context, Prediction, SdModel};
pub use task::{split_median_extent, train, SdFrozen, SdOptions, SdTask, SrRunInfo, METRICS};
