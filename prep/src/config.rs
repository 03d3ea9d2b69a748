//! The prep configuration (`configs/prep.toml`): split, the two bilateral
//! smoothing levels and the view set. The built-in defaults equal that file.

use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Seeded, per-category split fractions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitConfig {
    pub seed: u64,
    pub train: f64,
    pub val: f64,
    pub test: f64,
}

/// Parameters of one bilateral normal filtering level (Zheng et al. 2011).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BilateralParams {
    /// sigma_s in units of the mean distance between adjacent face centroids.
    pub sigma_s_factor: f64,
    /// Range sigma on |n_i - n_j|.
    pub sigma_r: f64,
    /// Rounds of (normal filtering, vertex fitting) on the current geometry.
    pub outer_iterations: u32,
    pub normal_iterations: u32,
    pub vertex_iterations: u32,
}

/// The view set of DESIGN.md section 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewsConfig {
    pub directions: usize,
    pub viewpoints: usize,
    pub scales: Vec<f64>,
    pub distance: f64,
    pub fov_y_deg: f64,
    pub width: u32,
    pub height: u32,
    pub near: f64,
    pub far: f64,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrepConfig {
    pub split: SplitConfig,
    pub level1: BilateralParams,
    pub level2: BilateralParams,
    pub views: ViewsConfig,
}

/// The part of the configuration that `rdsr-prep` outputs depend on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrepSection<'a> {
    pub split: &'a SplitConfig,
    pub level1: &'a BilateralParams,
    pub level2: &'a BilateralParams,
}

impl Default for PrepConfig {
    fn default() -> Self {
        toml::from_str(DEFAULT_TOML).expect("built-in configs/prep.toml parses")
    }
}

/// The committed default configuration file, built in.
pub const DEFAULT_TOML: &str = include_str!("../../configs/prep.toml");

impl PrepConfig {
    /// Reads a TOML file; unknown keys and invalid values are errors naming the file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        Ok(rdsr_formats::toml_file::load_toml(path, Self::validate)?)
    }

    /// Loads `path` or the built-in defaults.
    pub fn load_or_default(path: Option<&Path>) -> anyhow::Result<Self> {
        match path {
            Some(p) => Self::load(p),
            None => Ok(Self::default()),
        }
    }

    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let s = &self.split;
        if [s.train, s.val, s.test].iter().any(|f| !(0.0..=1.0).contains(f))
            || ((s.train + s.val + s.test) - 1.0).abs() > 1e-9
        {
            return Err("split fractions must be in [0,1] and sum to 1".into());
        }
        for (name, l) in [("level1", &self.level1), ("level2", &self.level2)] {
            if !(l.sigma_s_factor > 0.0 && l.sigma_r > 0.0) {
                return Err(format!("{name}: sigma_s_factor and sigma_r must be positive").into());
            }
        }
        let v = &self.views;
        if v.directions == 0 || v.viewpoints == 0 || v.viewpoints > v.directions {
            return Err("views: need 0 < viewpoints <= directions".into());
        }
        if v.scales.is_empty() || v.scales.iter().any(|s| s.is_nan() || *s <= 0.0) {
            return Err("views: scales must be positive".into());
        }
        if !(v.distance > 0.0 && v.fov_y_deg > 0.0 && v.fov_y_deg < 180.0 && v.width > 0 && v.height > 0) {
            return Err("views: need distance > 0, 0 < fov_y_deg < 180, width and height > 0".into());
        }
        if !(v.near > 0.0 && v.far > v.near) {
            return Err("views: need 0 < near < far".into());
        }
        Ok(())
    }

    pub fn prep_section(&self) -> PrepSection<'_> {
        PrepSection { split: &self.split, level1: &self.level1, level2: &self.level2 }
    }

    /// The two smoothing levels' parameters (levels 1 and 2).
    pub fn levels(&self) -> [&BilateralParams; 2] {
        [&self.level1, &self.level2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_is_valid() {
        PrepConfig::default().validate().unwrap();
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, DEFAULT_TOML.replace("seed = 2021", "seed = 2021\nsed = 1")).unwrap();
        let e = PrepConfig::load(&p).unwrap_err().to_string();
        assert!(e.contains("c.toml") && e.contains("sed"), "{e}");
    }
}
