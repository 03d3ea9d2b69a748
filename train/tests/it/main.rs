//! The integration tests of `rdsr-train`, one module per concern, in one
//! test binary (one link of the crate and its dependencies, not one per
//! file). Run one module with `cargo test --release -p rdsr-train --test it <module>::`.

#[path = "../../../tests/support/alone.rs"]
mod alone;
mod common;
#[path = "../../../tests/support/http_server.rs"]
mod http_server;
#[path = "../../../tests/support/skip.rs"]
mod skip;

mod checkpoint;
mod data_pipeline;
mod fit;
mod hostop;
mod overfit;
mod parallel;
mod refine;
mod render_conventions;
mod render_grad;
mod resnet_weights;
mod resume;
mod sd;
mod sd_overfit;
mod sd_resume;
mod shards_url;
mod weights;
#[cfg(feature = "wgpu")]
mod wgpu;
