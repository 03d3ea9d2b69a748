//! `rdsr-train sr`: SR-Net, a normal map to a sketch and a silhouette
//! (DESIGN.md section 6), in Burn's layout: its configuration
//! ([`config`]), its training task ([`task`], Eq. 1-4), its validation
//! metrics ([`metrics`]) and its inference ([`infer`]: a run loaded,
//! `rdsr-train sr predict`). The network itself
//! is [`crate::nets::unet::SrNet`].

pub mod config;
pub mod infer;
pub mod metrics;
pub mod task;

pub use config::{SrConfig, SrModelConfig};
pub use infer::{load_run, load_run_on};
pub use task::{train, SrTask, TrainOptions};
