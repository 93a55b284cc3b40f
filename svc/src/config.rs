//! Configuration errors that name the file, the key and what is allowed, and the range checks
//! that produce them.

use std::fmt::Display;
use std::path::{Path, PathBuf};

/// A configuration that cannot be used; start-up stops with this.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("{}: cannot read: {message}", file.display())]
    Read { file: PathBuf, message: String },
    #[error("{}: {message}", file.display())]
    Syntax { file: PathBuf, message: String },
    #[error("{source_}: `{key}` = {value} is not allowed; allowed: {allowed}")]
    Value {
        /// The file, or `--flag` for a command-line value.
        source_: String,
        key: String,
        value: String,
        allowed: String,
    },
}

/// Where a value came from, for messages.
#[derive(Clone, Debug)]
pub struct Origin(pub String);

impl Origin {
    pub fn file(path: &Path) -> Self {
        Origin(path.display().to_string())
    }
    pub fn flags() -> Self {
        Origin("command line".into())
    }

    /// `value` must lie in `lo..=hi`.
    pub fn range<T: PartialOrd + Display + Copy>(
        &self,
        key: &str,
        value: T,
        lo: T,
        hi: T,
    ) -> Result<T, ConfigError> {
        if value < lo || value > hi {
            return Err(self.bad(key, value, format!("{lo} to {hi}")));
        }
        Ok(value)
    }

    /// A value that is not allowed.
    pub fn bad(&self, key: &str, value: impl Display, allowed: impl Into<String>) -> ConfigError {
        ConfigError::Value {
            source_: self.0.clone(),
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Reads a TOML file into `T`, with errors that name the file (and, from toml, the key and
/// line).
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    toml::from_str(&text).map_err(|e: toml::de::Error| ConfigError::Syntax {
        file: path.to_path_buf(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_errors_name_origin_key_and_allowed() {
        let o = Origin("fofpidd.toml".into());
        assert_eq!(o.range("priority", 80, 0, 99), Ok(80));
        let e = o.range("priority", 120, 0, 99).unwrap_err().to_string();
        assert_eq!(
            e,
            "fofpidd.toml: `priority` = 120 is not allowed; allowed: 0 to 99"
        );
    }
}
