//! Scenes: the TOML file ([`spec`]), its validation into a buildable [`Scene`] ([`validate`]),
//! and the initial geometry ([`placement`]).

pub mod placement;
pub mod spec;
pub mod validate;

use std::path::Path;

use crate::config::EngineConfig;
use crate::error::{Result, SimError};
use crate::state::State;
pub use spec::SceneSpec;

/// A validated scene: the initial state and the engine configuration it implies.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where it came from (file path, or "<scene>").
    pub source: String,
    /// The spec as written, for metadata.
    pub spec: SceneSpec,
    /// Initial particles and walls.
    pub state: State,
    /// Everything the step needs to know.
    pub config: EngineConfig,
}

impl Scene {
    /// Read, parse and validate a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let source = path.display().to_string();
        let spec = parse(&text, &source)?;
        validate::build(spec, &source)
    }

    /// Parse and validate scene text; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Scene> {
        validate::build(parse(text, source)?, source)
    }

    /// Validate a spec built in code.
    pub fn from_spec(spec: SceneSpec) -> Result<Scene> {
        validate::build(spec, "<scene>")
    }
}

/// Parse TOML into a spec; errors carry the field path and the line.
pub fn parse(text: &str, source: &str) -> Result<SceneSpec> {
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
        SimError::Parse {
            file: source.to_string(),
            field: if path.is_empty() {
                ".".to_string()
            } else {
                path
            },
            message: format!("{}{line}", inner.message().trim_end()),
        }
    })
}
