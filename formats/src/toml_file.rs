//! Reading a stage's TOML configuration file: parse errors, unknown keys
//! (with `deny_unknown_fields`) and invalid values are errors naming the file.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A configuration value out of its range, in words that name its table
/// and key (`views: need 0 < near < far`); every config's `validate` gives it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidConfig(pub String);

impl From<&str> for InvalidConfig {
    fn from(s: &str) -> Self {
        Self(s.to_string())
    }
}

impl From<String> for InvalidConfig {
    fn from(s: String) -> Self {
        Self(s)
    }
}

/// Why a configuration file was not read: it could not be read, it is not
/// TOML of the config (an unknown key, a wrong type), or a value is out of range.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    #[error("{}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Parse { path: PathBuf, source: toml::de::Error },
    #[error("{}: {source}", path.display())]
    Invalid { path: PathBuf, source: InvalidConfig },
}

/// Parses `path` as `T` and checks it with `validate`.
pub fn load_toml<T: DeserializeOwned>(
    path: &Path,
    validate: impl Fn(&T) -> Result<(), InvalidConfig>,
) -> Result<T, ConfigFileError> {
    let path_buf = || path.to_path_buf();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read { path: path_buf(), source })?;
    let c: T = toml::from_str(&text).map_err(|source| ConfigFileError::Parse { path: path_buf(), source })?;
    validate(&c).map_err(|source| ConfigFileError::Invalid { path: path_buf(), source })?;
    Ok(c)
}
