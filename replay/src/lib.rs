//! shearcell-replay: playback of recorded runs on a clock ([`timeline`], [`clock`], [`player`]),
//! the terminal dashboard over them ([`state`], [`dashboard`], [`app`]), live ([`live`]). It reads
//! logs through the format crate alone ([`shearcell_format`]).

pub mod app;
pub mod clock;
pub mod dashboard;
pub mod error;
pub mod live;
pub mod player;
pub mod state;
pub mod timeline;

pub use error::{ReplayError, Result};

/// Whether the dashboard can run here: it draws on standard output and reads keys from standard
/// input, so both must be a terminal. The error says which is not.
pub fn require_terminal() -> Result<()> {
    use std::io::IsTerminal;
    for (name, is_terminal) in [
        ("standard output", std::io::stdout().is_terminal()),
        ("standard input", std::io::stdin().is_terminal()),
    ] {
        if !is_terminal {
            return Err(ReplayError::NotATerminal {
                what: name.to_string(),
            });
        }
    }
    Ok(())
}
