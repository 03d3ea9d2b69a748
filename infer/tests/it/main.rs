//! The integration tests of `rdsr-infer`, one module per concern, in one
//! test binary (one link of the crate and its dependencies, not one per
//! file). Run one module with `cargo test --release -p rdsr-infer --test it <module>::`.

#[path = "../../../tests/support/alone.rs"]
mod alone;
mod common;
#[path = "../../../tests/support/http_server.rs"]
mod http_server;

mod cli;
mod eval;
mod fuzz_images;
mod inflate;
mod learned;
mod serve;
mod shipped;
mod sketch_input;
