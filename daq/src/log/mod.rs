//! The MCAP log: a writer that closes a chunk at least every `flush_interval` (so a killed
//! recorder loses at most that much), a reader that reads a truncated or corrupt file as far as
//! it is readable and says so, recovery of a damaged file into a whole one, and export.

pub mod export;
pub mod reader;
pub mod writer;

pub use reader::{
    read_log, salvage, stream_log, ChannelInfo, Log, LogMessage, Salvage, Skipped, Visitor,
};
pub use writer::{LogOptions, LogWriter, Tap};

/// Rewrite everything recoverable of `broken` ([`salvage`]: every chunk whose CRC holds, found
/// by the chunk index or by scanning) into `fixed`, a valid, indexed, finished log. Returns what
/// was saved, what the file claimed and what was skipped, for the report. The new file is
/// written beside `fixed` and renamed into place only when finished, so `fixed` may even be
/// `broken` itself (`shearcell recover` refuses that: it never replaces an input).
pub fn recover(broken: &std::path::Path, fixed: &std::path::Path) -> crate::Result<Salvage> {
    let saved = salvage(broken)?;
    let log = &saved.log;
    let mut partial = fixed.as_os_str().to_owned();
    partial.push(".partial");
    let partial = std::path::PathBuf::from(partial);
    let mut out = LogWriter::create(&partial, LogOptions::default())?;
    for (name, entries) in &log.metadata {
        out.write_metadata(name, entries)?;
    }
    for m in &log.messages {
        let Some(channel) = log.channels.get(&m.topic) else {
            continue;
        };
        out.write_raw(channel, m.log_time_nanos, &m.data)?;
    }
    out.finish()?;
    std::fs::rename(&partial, fixed).map_err(|source| crate::DaqError::Io {
        path: fixed.display().to_string(),
        source,
    })?;
    Ok(saved)
}
