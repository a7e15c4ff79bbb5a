//! Parsing TOML input files (scenes here, protocols in the DAQ) into typed specs, with errors that
//! name the field and the line.

use serde::de::DeserializeOwned;

/// The largest input file read (scene, protocol, campaign, rig.toml): the largest shipped is a
/// few kB, and a scene listing the most disks a run accepts is under 100 MB of TOML.
pub const MAX_INPUT_BYTES: u64 = 128 << 20;

/// Read an input file's text, refusing what is not a regular file (a FIFO would block the read
/// until a writer comes, a device like /dev/zero never ends) and what is larger than
/// [`MAX_INPUT_BYTES`], with `InvalidData` (bad input) and a message that says which.
pub fn read_text(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read;
    let meta = std::fs::metadata(path)?;
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
    if meta.is_dir() {
        // read_to_string's own error: a folder.
        return std::fs::read_to_string(path);
    }
    if !meta.is_file() {
        return Err(invalid(
            "is a FIFO, a device or a socket, not a file; expected a text file".to_string(),
        ));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(invalid(format!(
            "is {} bytes; an input file may hold at most {MAX_INPUT_BYTES}",
            meta.len()
        )));
    }
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(invalid(format!(
            "grew past {MAX_INPUT_BYTES} bytes while read; an input file may hold at most that"
        )));
    }
    Ok(text)
}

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

/// A number as an error message echoes it: plainly where that is short, in scientific notation
/// where it is not (Rust writes 1e300 with 300 digits).
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e7).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
