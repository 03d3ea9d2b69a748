//! The one place that turns `--method` and `--model` into a reconstructor,
//! for `rdsr-infer`, `rdsr-eval` and `rdsr-infer serve`: which method they
//! mean, which combinations are refused, and the loading (a learned model
//! on the backend the caller names).

use crate::inflate::InflateConfig;
use crate::learned::Learned;
use crate::reconstruct::{Inflation, Method, Reconstruct, Sphere};
use anyhow::{bail, Result};
use rdsr_train::backend::Backend;
use std::path::Path;

/// The method `--method` (when given) and `--model` mean: `sdnet` with a
/// model, `inflate` without.
pub fn method_of(method: Option<Method>, model: Option<&Path>) -> Method {
    method.unwrap_or(if model.is_some() { Method::Sdnet } else { Method::Inflate })
}

/// Refuses `sdnet` without a model and a model with another method, before anything is loaded.
pub fn check(method: Method, model: Option<&Path>) -> Result<()> {
    match (method, model) {
        (Method::Sdnet, None) => bail!("--method sdnet needs --model <an rdsr-train sd run folder>"),
        (Method::Inflate | Method::Sphere, Some(_)) => bail!("--model is only used with --method sdnet"),
        _ => Ok(()),
    }
}

/// The reconstructor of `method` (after [`check`]): `model` (a run folder
/// or a shipped model) loaded on `backend` for `sdnet`; `inflation`
/// configures `inflate`.
pub fn load(
    method: Method,
    model: Option<&Path>,
    inflation: InflateConfig,
    backend: Backend,
) -> Result<Box<dyn Reconstruct>> {
    check(method, model)?;
    Ok(match (method, model) {
        (Method::Sdnet, Some(m)) => Box::new(Learned::load(m, backend)?),
        (Method::Sphere, _) => Box::new(Sphere),
        _ => Box::new(Inflation(inflation)),
    })
}
