//! The MCAP log, from the format crate ([`shearcell_format`]): a writer that closes a chunk at
//! least every `flush_interval` (so a killed recorder loses at most that much), a reader that
//! reads a truncated or corrupt file as far as it is readable and says so, recovery of a damaged
//! file into a whole one, and export. Re-exported here so the station's paths stay as they were.

pub use shearcell_format::reader::{
    read_log, recover, salvage, stream_log, ChannelInfo, Log, LogMessage, Salvage, Skipped, Visitor,
};
pub use shearcell_format::writer::{LogOptions, LogWriter, Tap};
pub use shearcell_format::{export, reader, writer};
