//! Parsing TOML input files (scenes here, protocols in the DAQ) into typed specs, with errors that
//! name the field and the line.

use serde::de::DeserializeOwned;

/// Why a TOML document does not fit its type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TomlError {
    /// Dotted path of the offending field ("." for the whole document).
    pub field: String,
    /// What was wrong and what was expected, with the line where known.
    pub message: String,
}

/// Parse `text` into `T`.
pub fn parse_toml<T: DeserializeOwned>(text: &str) -> Result<T, TomlError> {
    let deserializer = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(deserializer).map_err(|err| {
        let path = err.path().to_string();
        let inner = err.into_inner();
        let line = inner
            .span()
            .map(|span| {
                format!(
                    " (line {})",
                    text[..span.start.min(text.len())].matches('\n').count() + 1
                )
            })
            .unwrap_or_default();
        TomlError {
            field: if path.is_empty() {
                ".".to_string()
            } else {
                path
            },
            message: format!("{}{line}", inner.message().trim_end()),
        }
    })
}
