//! The one error type of the engine: scene errors name the file and the field, runtime errors
//! name the particle and the quantity that went wrong.

use std::path::PathBuf;

/// Everything that can go wrong building or stepping a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scene file could not be read.
    #[error("{file}: cannot read")]
    Io {
        /// Which file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The scene text is not valid TOML or does not match the schema.
    #[error("{file}: {field}: {message}")]
    Parse {
        /// Which file ("<scene>" when parsed from a string).
        file: String,
        /// Dotted path of the offending field ("." for the whole document).
        field: String,
        /// What was wrong and what was expected, with the line where known.
        message: String,
    },
    /// The scene parses but is physically or numerically invalid.
    #[error("{file}: {field}: {message}")]
    Invalid {
        /// Which file ("<scene>" when built in code).
        file: String,
        /// Dotted path of the offending field.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A particle left the region the scene allows.
    #[error(
        "t = {t}: particle {index} escaped the cell at ({x:.4}, {y:.4}); the cell spans {bounds}"
    )]
    ParticleEscaped {
        /// Simulation time.
        t: f64,
        /// Particle index.
        index: usize,
        /// Position, x.
        x: f64,
        /// Position, y.
        y: f64,
        /// Human-readable description of the allowed region.
        bounds: String,
    },
    /// A position or velocity became NaN or infinite.
    #[error("t = {t}: particle {index} has a non-finite {quantity}; the integration blew up")]
    NonFinite {
        /// Simulation time.
        t: f64,
        /// Particle index.
        index: usize,
        /// Which quantity.
        quantity: &'static str,
    },
    /// Two disks overlap by more than the model can represent.
    #[error(
        "t = {t}: contacts overlap by {overlap:.4} d, beyond {limit:.4} d (half the smallest radius): \
         the timestep is too large for the forces in this scene"
    )]
    ExcessiveOverlap {
        /// Simulation time.
        t: f64,
        /// Largest overlap, in units of d.
        overlap: f64,
        /// The limit.
        limit: f64,
    },
    /// A snapshot could not be written or read.
    #[error("snapshot {path}: {message}")]
    Snapshot {
        /// Which file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Result alias of the engine.
pub type Result<T> = std::result::Result<T, SimError>;

impl SimError {
    /// An invalid-scene error for the field at `field`.
    pub fn invalid(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Invalid {
            file: file.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
}

impl SimError {
    /// True when the input is at fault (a scene that cannot be read, parsed or accepted: exit
    /// status 2), false for a run that failed (exit status 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            SimError::Io { .. } | SimError::Parse { .. } | SimError::Invalid { .. }
        )
    }
}
