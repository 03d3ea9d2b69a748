//! The NPR configuration (`configs/npr.toml`): suggestive-contour
//! threshold, visibility sampling and line rasterisation. The built-in
//! defaults equal that file.

use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Suggestive-contour test (DeCarlo et al. 2003, Sec. 4; rtsc's scaling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuggestiveConfig {
    /// Kept where `D_w kr tan(theta) > threshold / feature_size^2`.
    pub threshold: f64,
    pub feature_size_percentile: f64,
    pub feature_size_mult: f64,
    /// Cap of the feature size, as a fraction of the bounding-sphere radius.
    pub feature_size_max: f64,
}

/// Ray-cast visibility of line points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisibilityConfig {
    /// Distance between tested points along a line, in output pixels.
    pub sample_spacing_px: f64,
    /// Hits closer to the point than this many pixel footprints are ignored.
    pub offset_px: f64,
}

/// Uniform-width line rasterisation to a binary image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RasterConfig {
    /// Line width in output pixels.
    pub width_px: f64,
    /// Sub-pixels per output pixel in each direction.
    pub supersample: u32,
    /// Share of covered sub-pixels that makes a line pixel.
    pub coverage: f64,
    /// Lines (whole chains) shorter than this on screen (output pixels) are not drawn.
    pub min_length_px: f64,
}

/// Occluding contours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContoursConfig {
    /// Edges whose face normals are further apart than this are creases.
    pub crease_angle_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NprConfig {
    pub contours: ContoursConfig,
    pub suggestive: SuggestiveConfig,
    pub visibility: VisibilityConfig,
    pub raster: RasterConfig,
}

/// `configs/npr.toml`, built in.
pub const DEFAULT_TOML: &str = include_str!("../../../configs/npr.toml");

impl Default for NprConfig {
    fn default() -> Self {
        toml::from_str(DEFAULT_TOML).expect("built-in configs/npr.toml parses")
    }
}

impl NprConfig {
    /// Reads and validates a configuration file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        Ok(rdsr_formats::toml_file::load_toml(path, Self::validate)?)
    }

    /// The file when given, else the built-in defaults.
    pub fn load_or_default(path: Option<&Path>) -> anyhow::Result<Self> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if !(self.contours.crease_angle_deg > 0.0 && self.contours.crease_angle_deg <= 180.0) {
            return Err("contours: crease_angle_deg must be in (0, 180]".into());
        }
        let s = &self.suggestive;
        if !(s.threshold >= 0.0 && s.feature_size_mult > 0.0 && s.feature_size_max > 0.0) {
            return Err("suggestive: need threshold >= 0, feature_size_mult > 0, feature_size_max > 0".into());
        }
        if !(0.0..1.0).contains(&s.feature_size_percentile) {
            return Err("suggestive: feature_size_percentile must be in [0, 1)".into());
        }
        let v = &self.visibility;
        if !(v.sample_spacing_px > 0.0 && v.offset_px >= 0.0) {
            return Err("visibility: need sample_spacing_px > 0 and offset_px >= 0".into());
        }
        let r = &self.raster;
        if !(r.min_length_px >= 0.0
            && r.width_px > 0.0
            && (1..=16).contains(&r.supersample)
            && r.coverage > 0.0
            && r.coverage <= 1.0)
        {
            return Err(
                "raster: need min_length_px >= 0, width_px > 0, supersample in 1..=16, coverage in (0, 1]".into()
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_config_is_valid_and_rejects_nonsense() {
        let c = NprConfig::default();
        c.validate().unwrap();
        let mut bad = c.clone();
        bad.raster.supersample = 0;
        assert!(bad.validate().is_err());
        assert!(toml::from_str::<NprConfig>("[suggestive]\nthreshold = 1\n").is_err());
    }
}
