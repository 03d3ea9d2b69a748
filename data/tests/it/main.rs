//! The integration tests of `rdsr-data`, one module per concern, in one
//! test binary (one link of the crate and its dependencies, not one per
//! file). Run one module with `cargo test --release -p rdsr-data --test it <module>::`.

mod zoo;
