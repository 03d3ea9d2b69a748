//! The integration tests of `rdsr-formats`, one module per concern, in one
//! test binary (one link of the crate and its dependencies, not one per
//! file). Run one module with `cargo test --release -p rdsr-formats --test it <module>::`.

mod fuzz_readers;
mod malformed;
