//! shearcell-format: the log of a shear-cell run, the contract between the station that writes
//! it (`daq`) and everything that reads it (`analysis`, `replay`, python, Foxglove). It depends on
//! no crate of ours: reading a log compiles neither the engine nor an async runtime.
//!
//! - [`messages`]: the topics, their message types (JSON, schemas generated from the types) and
//!   the phase and event names of `/protocol/phase`; [`scene`]: the packing as a Foxglove
//!   `SceneUpdate`.
//! - [`metadata`]: the typed `run`, `sample`, `campaign` records and the file records (`scene`,
//!   `protocol`, `rig`), each to and from its MCAP string map in one place.
//! - [`phi`]: Φ from the gap and D, the one formulas; [`window`]: ⟨δ⟩ and the mean gap over
//!   the shear's averaging window, the one estimator.
//! - [`writer`]: [`LogWriter`] over any `Write + Seek`, and the live stream [`Tap`].
//! - [`reader`]: the sans-I/O [`reader::LogParser`] (bytes in, records out) and, over files,
//!   [`read_log`], [`stream_log`], [`salvage`], [`recover`]; [`export`]: a topic as CSV or JSON.

pub mod error;
pub mod export;
pub mod messages;
pub mod metadata;
pub mod partial;
pub mod phi;
pub mod protocol;
pub mod reader;
pub mod scene;
pub mod window;
pub mod writer;

pub use error::{LogError, MetadataError, Result};
pub use messages::{PhaseEvent, PhaseKind, Topic};
pub use partial::partial_path;
pub use phi::PhiGeometry;
pub use reader::{
    read_log, read_log_bytes, recover, salvage, stream_log, ChannelInfo, Log, LogFileReader,
    LogMessage, LogParser, ReadEvent, Salvage, Skipped, Visitor,
};
pub use writer::{LogOptions, LogSummary, LogWriter, Tap};
