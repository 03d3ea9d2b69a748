//! SR-Net's configuration (`configs/sr-*.toml`): the U-Net's widths at a
//! resolution, the loss weights of Eq. 1-4 (`[loss]`,
//! [`crate::losses::sr::SrLossConfig`]), and the run's `[train]` and
//! `[data]` tables (DESIGN.md section 6). Unknown keys are errors so that a
//! typo does not silently train with a default.

use crate::engine::config::{DataConfig, TrainConfig};
use crate::losses::sr::SrLossConfig;
pub use crate::nets::unet::SrModelConfig;
use rdsr_formats::toml_file::InvalidConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SrConfig {
    pub model: SrModelConfig,
    #[serde(default)]
    pub loss: SrLossConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub data: DataConfig,
}

impl SrConfig {
    /// Reads and checks a TOML file.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let cfg: SrConfig = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        cfg.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    /// The values a run cannot work with, as one message.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let m = &self.model;
        m.unet.validate().map_err(|e| format!("model: {e}"))?;
        let div = 1usize << m.levels();
        if m.resolution == 0 || m.resolution % div != 0 {
            return Err(
                format!("model: resolution {} must be a positive multiple of 2^levels = {div}", m.resolution).into()
            );
        }
        let t = &self.train;
        if t.batch_size == 0 {
            return Err("train: batch_size must be positive".into());
        }
        if t.epochs == 0 && t.steps == 0 {
            return Err("train: set epochs or steps".into());
        }
        if !(t.learning_rate > 0.0 && t.learning_rate.is_finite()) {
            return Err("train: learning_rate must be positive".into());
        }
        t.validate_schedule()?;
        let l = &self.loss;
        if [l.sketch_weight, l.silhouette_weight, l.perceptual_weight].iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err("loss: weights must be finite and non-negative".into());
        }
        let d = &self.data;
        if d.shuffle_buffer == 0 || d.open_shards == 0 || d.workers == 0 || d.prefetch == 0 {
            return Err("data: shuffle_buffer, open_shards, workers and prefetch must be positive".into());
        }
        Ok(())
    }
}

impl crate::engine::RunConfig for SrConfig {
    fn train(&self) -> &TrainConfig {
        &self.train
    }
    fn data(&self) -> &DataConfig {
        &self.data
    }
    fn resolution(&self) -> usize {
        self.model.resolution
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_and_validate() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        for name in ["sr-paper.toml", "sr-small.toml"] {
            let c = SrConfig::read(&root.join(name)).unwrap();
            assert_eq!(c.model.levels(), 4, "{name}");
        }
        let paper = SrConfig::read(&root.join("sr-paper.toml")).unwrap();
        assert_eq!(paper.model, SrModelConfig::paper());
        assert_eq!((paper.train.batch_size, paper.train.epochs, paper.train.learning_rate), (16, 400, 1e-4));
        assert_eq!(paper.loss.perceptual_weight, 3.0);
    }

    #[test]
    fn rejects_bad_values_and_unknown_keys() {
        let ok = "[model]\nencoder_widths = [4, 8, 8]\ndecoder_widths = [4, 4]\nresolution = 32\n";
        let c: SrConfig = toml::from_str(ok).unwrap();
        c.validate().unwrap();
        let mut bad = c.clone();
        bad.model.resolution = 30;
        assert!(bad.validate().unwrap_err().0.contains("multiple of 2^levels = 4"));
        let mut bad = c.clone();
        bad.model.unet.decoder_widths.push(4);
        assert!(bad.validate().is_err());
        assert!(toml::from_str::<SrConfig>(&format!("{ok}typo = 1\n")).is_err());
        assert!(toml::from_str::<SrConfig>(&format!("{ok}[train]\nbatchsize = 3\n")).is_err());
        // A typo inside [model], beside the flattened U-Net keys, is refused too.
        let typo = ok.replace("resolution = 32", "resolution = 32\nencoder_width = [4]");
        let e = toml::from_str::<SrConfig>(&typo).unwrap_err().to_string();
        assert!(e.contains("encoder_width"), "{e}");
    }
}
