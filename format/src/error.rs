//! The errors of the log format: writing, reading, and the metadata records' fields.

/// What can go wrong writing or reading a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be opened, read or written.
    #[error("{path}")]
    Io {
        /// Which file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The disk is full: the log holds what was written before (a killed recorder's file).
    #[error("{path}: no space left on device")]
    DiskFull {
        /// The file being written.
        path: String,
    },
    /// The MCAP layer refused a record.
    #[error("{path}: {message}")]
    Mcap {
        /// Which file.
        path: String,
        /// What the MCAP library said.
        message: String,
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
    /// The file holds no readable MCAP data at all.
    #[error("{path}: not an MCAP log ({message})")]
    NotALog {
        /// Which file.
        path: String,
        /// What was found instead.
        message: String,
    },
    /// A topic was asked for that the log does not have.
    #[error("{path}: no topic {topic}; the log has {available}")]
    NoSuchTopic {
        /// Which file.
        path: String,
        /// The topic asked for.
        topic: String,
        /// The topics present.
        available: String,
    },
    /// The recording was stopped by its live stream (an e-stop from the dashboard); the log
    /// holds everything up to it.
    #[error("stopped: {reason}")]
    Stopped {
        /// Who stopped it and why.
        reason: String,
    },
    /// A [`crate::reader::LogParser`] was driven against its protocol (bytes handed over that
    /// were not asked for).
    #[error("{path}: {message}")]
    Parser {
        /// Which file.
        path: String,
        /// What the caller did.
        message: String,
    },
}

/// True when reading an input failed because of the input: missing, a folder, or not text.
pub fn is_bad_input_file(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::NotFound
            | std::io::ErrorKind::IsADirectory
            | std::io::ErrorKind::InvalidData
    )
}

impl LogError {
    /// True when the input is at fault (exit status 2): a file that is missing, a folder, not
    /// text, not a log; a topic the log lacks. False for a failure while reading or writing.
    pub fn is_bad_input(&self) -> bool {
        match self {
            LogError::NotALog { .. } | LogError::NoSuchTopic { .. } => true,
            LogError::Io { source, .. } => is_bad_input_file(source),
            _ => false,
        }
    }
}

/// Result alias of the log format.
pub type Result<T> = std::result::Result<T, LogError>;

/// A metadata record's entry that does not read as its type says.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{record}.{key} = {value:?} is not {expected}")]
pub struct MetadataError {
    /// The record (`run`, `sample`, `campaign`, …).
    pub record: String,
    /// The entry.
    pub key: String,
    /// Its text as recorded.
    pub value: String,
    /// What it should be ("a number", "an unsigned integer", …).
    pub expected: String,
}

/// An MCAP error writing `path`. mcap reports every I/O failure as "I/O error from writing, or
/// reading a compression stream": the underlying error is looked at so that a full disk says so.
pub fn mcap_error(path: &str, e: mcap::McapError) -> LogError {
    match e {
        mcap::McapError::Io(source) => io_error(path, source),
        e => LogError::Mcap {
            path: path.to_string(),
            message: e.to_string(),
        },
    }
}

/// An I/O error writing `path`, a full disk named as [`LogError::DiskFull`].
pub fn io_error(path: &str, source: std::io::Error) -> LogError {
    if is_disk_full(&source) {
        LogError::DiskFull {
            path: path.to_string(),
        }
    } else {
        LogError::Io {
            path: path.to_string(),
            source,
        }
    }
}

/// ENOSPC (28 on Linux and macOS) or a quota, also when wrapped in another I/O error (a
/// compression stream's).
fn is_disk_full(e: &std::io::Error) -> bool {
    const ENOSPC: i32 = 28;
    let mut e = e;
    loop {
        if matches!(
            e.kind(),
            std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded
        ) || (cfg!(unix) && e.raw_os_error() == Some(ENOSPC))
        {
            return true;
        }
        match e
            .get_ref()
            .and_then(|inner| inner.downcast_ref::<std::io::Error>())
        {
            Some(inner) => e = inner,
            None => return false,
        }
    }
}
