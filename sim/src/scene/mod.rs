//! Scenes: the TOML file ([`spec`]; each effect's table is in `effects/`), the scene-wide checks
//! ([`validate`], on the shared `crate::check`s), the timestep ([`dt`]), the build into a [`Scene`]
//! ([`build`]), the initial geometry ([`placement`]) and what a scene may ask of the machine
//! ([`limits`]).

pub mod build;
pub mod dt;
pub mod limits;
pub mod pairs;
pub mod placement;
pub(crate) mod plan;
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
        let text = crate::toml_input::read_text(path).map_err(|source| SimError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let source = path.display().to_string();
        let spec = parse(&text, &source)?;
        build::build(spec, &source)
    }

    /// Parse and validate scene text; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Scene> {
        build::build(parse(text, source)?, source)
    }

    /// Validate a spec built in code.
    pub fn from_spec(spec: SceneSpec) -> Result<Scene> {
        build::build(spec, "<scene>")
    }

    /// The smallest timestep a run of this scene can take: its dt, or with
    /// `[integration.dt_from_load]` (where dt tightens under a load above the one it was chosen
    /// for) the dt at margin × the force of the largest overlap a run accepts (half the smallest
    /// radius: beyond it the run stops with `ExcessiveOverlap`), if that is smaller. What a
    /// bound on a run's steps must count with.
    pub fn smallest_dt(&self) -> f64 {
        let config = &self.config;
        let Some(load) = config.dt_from_load else {
            return config.dt();
        };
        let law = &config.law;
        let overlap = self.state.particles.largest_accepted_overlap();
        let force = crate::timestep::force_at_overlap(law, &config.pair_kinds, overlap);
        let at_limit = crate::timestep::at_load(
            law,
            &config.pair_kinds,
            load.margin * force,
            config.effects.rotation,
            load.dt_fraction,
        );
        at_limit.dt.min(config.dt())
    }
}

/// Parse TOML into a spec; errors carry the field path and the line.
pub fn parse(text: &str, source: &str) -> Result<SceneSpec> {
    crate::toml_input::parse_toml(text).map_err(|e| SimError::Parse {
        file: source.to_string(),
        field: e.field,
        message: e.message,
    })
}
