//! The collection-level summary every stage writes to `summary/<stage>.json`.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// An object a stage could not process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub object: String,
    pub source: String,
    pub error: String,
}

/// Wall-clock figures (the only part of a summary that varies between runs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub wall_s: f64,
    pub per_object_median_s: f64,
    pub per_object_max_s: f64,
}

/// `summary/<stage>.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageSummary {
    pub schema_version: u32,
    pub stage: String,
    pub objects: usize,
    pub done: usize,
    pub failed: Vec<Failure>,
    /// Objects per category and split (`category -> split -> count`), of the done ones.
    pub per_category: BTreeMap<String, BTreeMap<String, usize>>,
    /// Stage-specific statistics (e.g. topology counts for prep).
    pub stats: serde_json::Value,
    pub timings: Timings,
}
