//! The one error type of replay.

/// What can go wrong playing a log or showing the dashboard.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log could not be read, or a message in it does not decode.
    #[error(transparent)]
    Log(#[from] shearcell_format::LogError),
    /// The dashboard cannot run here (standard input or output is not a terminal).
    #[error(
        "the dashboard needs a terminal, and {what} is not one (run it in a terminal or tmux)"
    )]
    NotATerminal {
        /// `standard output` or `standard input`.
        what: String,
    },
    /// The terminal failed (drawing, reading keys, taking or restoring it).
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
}

/// Result alias of replay.
pub type Result<T> = std::result::Result<T, ReplayError>;
