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

impl ReplayError {
    /// True when the input is at fault (exit status 2): a log that cannot be read, or no
    /// terminal to show the dashboard on; false when the terminal failed while playing.
    pub fn is_bad_input(&self) -> bool {
        match self {
            ReplayError::Log(e) => e.is_bad_input(),
            ReplayError::NotATerminal { .. } => true,
            ReplayError::Terminal(_) => false,
        }
    }
}

/// Result alias of replay.
pub type Result<T> = std::result::Result<T, ReplayError>;
