//! shearcell-replay: playback of recorded runs on a clock ([`timeline`], [`clock`], [`player`]),
//! the terminal dashboard over them ([`state`], [`dashboard`], [`app`]), and recorded runs as the
//! analysis reads them ([`runs`]).

pub mod app;
pub mod clock;
pub mod dashboard;
pub mod live;
pub mod player;
pub mod runs;
pub mod state;
pub mod timeline;

/// Whether the dashboard can run here: it draws on standard output and reads keys from standard
/// input, so both must be a terminal. The error says which is not.
pub fn require_terminal() -> Result<(), String> {
    use std::io::IsTerminal;
    for (name, is_terminal) in [
        ("standard output", std::io::stdout().is_terminal()),
        ("standard input", std::io::stdin().is_terminal()),
    ] {
        if !is_terminal {
            return Err(format!(
                "the dashboard needs a terminal, and {name} is not one (run it in a terminal or tmux)"
            ));
        }
    }
    Ok(())
}
