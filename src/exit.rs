//! Exit status: 0 success, 1 a failure while running, 2 bad input or usage. Every error type a
//! command meets says which through [`ExitStatus`]; `?` turns it into a [`Failure`], which keeps
//! the status beside the message from then on, so nothing is found again by downcasting.

use std::fmt::Display;

use shearcell_daq::DaqError;
use shearcell_format::LogError;
use shearcell_sim::SimError;
use shearcell_study::StudyError;

/// A failure while running: the campaign, the engine, a write (exit status 1).
pub(crate) const RUNTIME: u8 = 1;
/// The user's input is at fault: a file, a field, a command line (exit status 2).
pub(crate) const BAD_INPUT: u8 = 2;

/// The exit status an error means.
pub(crate) trait ExitStatus {
    /// [`RUNTIME`] or [`BAD_INPUT`].
    fn exit_status(&self) -> u8;
}

fn status(bad_input: bool) -> u8 {
    if bad_input {
        BAD_INPUT
    } else {
        RUNTIME
    }
}

/// The error types that say themselves whether the input is at fault (`is_bad_input`). A
/// study reads only its output folder from the user: its other errors, a DAQ error among them,
/// are failures while running.
macro_rules! status_from_is_bad_input {
    ($($error:ty),* $(,)?) => {$(
        impl ExitStatus for $error {
            fn exit_status(&self) -> u8 {
                status(self.is_bad_input())
            }
        }
    )*};
}

status_from_is_bad_input!(
    SimError,
    DaqError,
    LogError,
    shearcell_analysis::LoadError,
    StudyError,
    shearcell_replay::ReplayError,
);

/// Standard output, the executable's own path: the machine, not the input.
impl ExitStatus for std::io::Error {
    fn exit_status(&self) -> u8 {
        RUNTIME
    }
}

/// Serialising our own results.
impl ExitStatus for serde_json::Error {
    fn exit_status(&self) -> u8 {
        RUNTIME
    }
}

/// A command's error, with the context it gathered on the way out, and its exit status.
#[derive(Debug)]
pub(crate) struct Failure {
    pub(crate) error: anyhow::Error,
    pub(crate) status: u8,
}

impl<E> From<E> for Failure
where
    E: ExitStatus + std::error::Error + Send + Sync + 'static,
{
    fn from(error: E) -> Self {
        Failure {
            status: error.exit_status(),
            error: error.into(),
        }
    }
}

impl Failure {
    /// A command line that parses but does not make sense.
    pub(crate) fn usage(message: impl Display) -> Self {
        Failure {
            error: anyhow::anyhow!("{message}"),
            status: BAD_INPUT,
        }
    }

    /// A failure while running that no error type carries.
    pub(crate) fn runtime(message: impl Display) -> Self {
        Failure {
            error: anyhow::anyhow!("{message}"),
            status: RUNTIME,
        }
    }

    /// The same failure, saying what was being done.
    pub(crate) fn context(self, context: impl Display + Send + Sync + 'static) -> Self {
        Failure {
            error: self.error.context(context),
            status: self.status,
        }
    }
}

/// What a command returns.
pub(crate) type Outcome<T = ()> = Result<T, Failure>;

/// `.context(…)` on any result whose error becomes a [`Failure`].
pub(crate) trait Context<T> {
    /// The error, saying what was being done; its exit status unchanged.
    fn context(self, context: impl Display + Send + Sync + 'static) -> Outcome<T>;
}

impl<T, E: Into<Failure>> Context<T> for Result<T, E> {
    fn context(self, context: impl Display + Send + Sync + 'static) -> Outcome<T> {
        self.map_err(|e| e.into().context(context))
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    fn status_of(error: impl Into<Failure>) -> u8 {
        error.into().context("while testing").status
    }

    #[test]
    fn runtime_failures_exit_1_and_bad_input_exits_2() {
        let invalid = || DaqError::invalid("p.toml", "training.cycles", "expected at least 1");
        assert_eq!(status_of(invalid()), BAD_INPUT);
        // A command the rig cannot carry out mid-run is not the user's input.
        let refused = DaqError::Rig {
            message: "a pressure target was set while clamped".to_string(),
        };
        assert_eq!(status_of(refused), RUNTIME);
        let runtime = DaqError::Runtime {
            what: "the serial link's tokio runtime",
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        };
        assert_eq!(status_of(runtime), RUNTIME);
        // A study's embedded inputs failing are its failure, whatever the DAQ called them; only
        // its output folder is the user's.
        let study = StudyError::Daq {
            run: "dt0.0200".to_string(),
            source: Box::new(invalid()),
        };
        assert_eq!(status_of(study), RUNTIME);
        let folder = StudyError::OutputFolder {
            path: PathBuf::from("out"),
            source: std::io::Error::from(std::io::ErrorKind::AlreadyExists),
        };
        assert_eq!(status_of(folder), BAD_INPUT);
        // A log that cannot be replayed is the input; so is a missing terminal.
        let no_terminal = shearcell_replay::ReplayError::NotATerminal {
            what: "standard output".to_string(),
        };
        assert_eq!(status_of(no_terminal), BAD_INPUT);
        assert_eq!(status_of(Failure::usage("--pace -1")), BAD_INPUT);
    }
}
