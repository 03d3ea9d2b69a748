//! Reading a stage's TOML configuration file: parse errors, unknown keys
//! (with `deny_unknown_fields`) and invalid values are errors naming the file.

use serde::de::DeserializeOwned;
use std::path::Path;

/// Parses `path` as `T` and checks it with `validate`.
pub fn load_toml<T: DeserializeOwned>(path: &Path, validate: impl Fn(&T) -> Result<(), String>) -> Result<T, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let c: T = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    validate(&c).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(c)
}
