//! The one error type of the DAQ crate.

use shearcell_format::LogError;

/// What can go wrong recording or reading a log.
#[derive(Debug, thiserror::Error)]
pub enum DaqError {
    /// Writing or reading a log failed (a full disk, a file that is not a log, a topic it
    /// lacks, a message refused).
    #[error(transparent)]
    Log(LogError),
    /// The file could not be opened, read or written.
    #[error("{path}")]
    Io {
        /// Which file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A message could not be encoded or decoded.
    #[error("{path}: topic {topic}: {message}")]
    Message {
        /// Which file.
        path: String,
        /// Which topic.
        topic: String,
        /// What was wrong.
        message: String,
    },
    /// A protocol file is not valid TOML, does not match the schema, or is invalid.
    #[error("{file}: {field}: {message}")]
    Invalid {
        /// Which file.
        file: String,
        /// Dotted path of the offending field.
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The simulated rig's engine failed (an unstable run, a bad snapshot, an invalid command).
    #[error("{context}")]
    Engine {
        /// Which scene or file.
        context: String,
        /// What the engine said.
        source: shearcell_sim::SimError,
    },
    /// A scene file that cannot be read, parsed or accepted (its message names the file and
    /// the field), or a run of it that failed.
    #[error(transparent)]
    Scene(shearcell_sim::SimError),
    /// The run was stopped on purpose (an e-stop); the log holds everything up to it.
    #[error("stopped: {reason}")]
    Stopped {
        /// Who stopped it and why.
        reason: String,
    },
    /// An interlock tripped (over-pressure, a travel limit, the watchdog, a lost device): every
    /// motion was stopped and the log holds everything up to it.
    #[error("interlock: {cause}")]
    Interlock {
        /// What tripped, with the reading and the limit.
        cause: String,
    },
    /// The rig could not carry out a command in its present state (a pressure target while
    /// the compression boundary is clamped, a stage feedback without a step): a failure while
    /// running, not of an input file.
    #[error("rig: {message}")]
    Rig {
        /// The command and why it could not be carried out.
        message: String,
    },
    /// A thread or runtime of the station could not be started.
    #[error("cannot start {what}")]
    Runtime {
        /// What was being started.
        what: &'static str,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The cell could not be reached: a port that does not open, a handshake refused or not
    /// answered. Nothing moved.
    #[error("{message}")]
    Link {
        /// Which port and what happened.
        message: String,
    },
    /// A campaign folder is in use by another process.
    #[error("{path}: in use by {holder}; wait for it to finish, or stop it")]
    Busy {
        /// The folder.
        path: String,
        /// Who holds it.
        holder: String,
    },
    /// The run finished, its log whole, but too many of its sensor's samples were outside the
    /// sensor's range for its record to be trusted.
    #[error("{message}")]
    OutOfRange {
        /// The counts, the range and the limit.
        message: String,
    },
    /// A campaign's manifest was written, but some of its tasks are not done (failed, or killed
    /// at a time limit): what `--manifest-only` reports.
    #[error("{path}: {message}")]
    Incomplete {
        /// The campaign folder.
        path: String,
        /// Which tasks, and how to finish them.
        message: String,
    },
    /// An output that would replace an input, a folder, or an earlier result (without
    /// `--force`): nothing was written.
    #[error("{path}: {message}")]
    Refused {
        /// The output asked for.
        path: String,
        /// Why it was refused.
        message: String,
    },
}

/// The log's errors are the format crate's, but for a stop: the station has one
/// [`DaqError::Stopped`] whoever stops a run (ctrl-c, the controller, the dashboard's e-stop).
impl From<LogError> for DaqError {
    fn from(e: LogError) -> Self {
        match e {
            LogError::Stopped { reason } => DaqError::Stopped { reason },
            e => DaqError::Log(e),
        }
    }
}

/// Result alias of the DAQ crate.
pub type Result<T> = std::result::Result<T, DaqError>;

impl DaqError {
    /// Wrap an engine error with the scene or file it concerns.
    pub fn engine(context: &str) -> impl FnOnce(shearcell_sim::SimError) -> DaqError + '_ {
        move |source| DaqError::Engine {
            context: context.to_string(),
            source,
        }
    }

    /// True when the input is at fault (exit status 2): a file that is missing, a folder, not
    /// text, not a log, or invalid; an output that would replace something; a topic the log
    /// lacks. False for a run that failed (exit status 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            DaqError::Invalid { .. } | DaqError::Refused { .. } => true,
            DaqError::Log(e) => e.is_bad_input(),
            DaqError::Engine { source, .. } | DaqError::Scene(source) => source.is_bad_input(),
            DaqError::Io { source, .. } => shearcell_format::error::is_bad_input_file(source),
            _ => false,
        }
    }

    /// An invalid-protocol error for the field at `field`.
    pub fn invalid(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        DaqError::Invalid {
            file: file.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
}
