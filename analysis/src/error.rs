//! The one error type of the analysis: what was asked, and why it cannot be computed.

/// Why a quantity cannot be computed from the runs given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Fewer points than the computation needs.
    #[error("{what}: needs at least {needed} points, got {got}")]
    TooFewPoints {
        /// What was being computed.
        what: String,
        /// How many it needs.
        needed: usize,
        /// How many there were.
        got: usize,
    },
    /// The data do not determine the quantity (zero variance, non-finite values, no peak).
    #[error("{what}: {why}")]
    Degenerate {
        /// What was being computed.
        what: String,
        /// Why not.
        why: String,
    },
    /// A run lacks what the analysis needs from it (a topic, a metadata field, a phase).
    #[error("{run}: {what}")]
    Run {
        /// Which run (its file).
        run: String,
        /// What is missing or wrong.
        what: String,
    },
}

/// Result alias of the analysis.
pub type Result<T> = std::result::Result<T, AnalysisError>;
