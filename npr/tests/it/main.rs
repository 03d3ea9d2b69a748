//! The integration tests of `rdsr-npr`, one module per concern, in one
//! test binary (one link of the crate and its dependencies, not one per
//! file). Run one module with `cargo test --release -p rdsr-npr --test it <module>::`.

mod common;
#[path = "../../../tests/support/skip.rs"]
mod skip;

mod curvature_analytic;
mod lines_analytic;
mod preview;
mod projection;
mod render_geometry;
mod shards;
mod sketch_psb;
mod soft_reference;
mod soft_render;
