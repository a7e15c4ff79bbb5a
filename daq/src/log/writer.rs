//! Writing a log. One JSON channel per topic, created on first use; log time = run start + t_s.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{Duration, Instant};

use super::reader::ChannelInfo;
use crate::error::{DaqError, Result};
use crate::schema::Topic;

/// How a log is written.
#[derive(Debug, Clone, Copy)]
pub struct LogOptions {
    /// Wall-clock time of t_s = 0, ns since the Unix epoch (MCAP log_time = this + t_s).
    pub start_unix_nanos: u64,
    /// Longest time a chunk stays open: what a killed writer can lose. Default 1 s.
    pub flush_interval: Duration,
    /// Chunk size target, bytes (a chunk also closes when it reaches this). Default 1 MiB.
    pub chunk_size: u64,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            start_unix_nanos: 0,
            flush_interval: Duration::from_secs(1),
            chunk_size: 1 << 20,
        }
    }
}

/// An open log. Call [`LogWriter::finish`]; dropping it unfinished finishes it too but can only
/// print an error.
pub struct LogWriter {
    path: String,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<String, u16>,
    options: LogOptions,
    last_flush: Instant,
    sequence: u32,
    tap: Option<Tap>,
}

/// The recorder's live stream: called with each message's topic and JSON after it is written
/// (the dashboard's feed). Its error stops the recording there (an e-stop from the dashboard);
/// everything written so far stays in the file.
pub type Tap = Box<dyn FnMut(&str, &[u8]) -> std::result::Result<(), String> + Send>;

/// What a finished log holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogSummary {
    /// Messages written.
    pub messages: u64,
    /// Chunks written.
    pub chunks: u64,
}

impl LogWriter {
    /// Create (or truncate) `path`.
    pub fn create(path: &Path, options: LogOptions) -> Result<LogWriter> {
        let name = path.display().to_string();
        let file = File::create(path).map_err(|source| io_error(&name, source))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(options.chunk_size))
            .profile("shearcell")
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(&name, e))?;
        Ok(LogWriter {
            path: name,
            writer: Some(writer),
            channels: BTreeMap::new(),
            options,
            last_flush: Instant::now(),
            sequence: 0,
            tap: None,
        })
    }

    fn mcap_err(&self, e: mcap::McapError) -> DaqError {
        mcap_error(&self.path, e)
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        let path = self.path.clone();
        self.writer.as_mut().ok_or(DaqError::Mcap {
            path,
            message: "write after finish".to_string(),
        })
    }

    /// Write a metadata record (run, sample, protocol, scene).
    pub fn write_metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries.clone(),
        };
        let r = self.writer()?.write_metadata(&record);
        r.map_err(|e| self.mcap_err(e))
    }

    /// Log a message on its topic at its device time. Refused: a NaN or infinite field (JSON
    /// has no such numbers), a negative time.
    pub fn log<T: Topic>(&mut self, message: &T) -> Result<()> {
        let refuse = |what: String| DaqError::Message {
            path: self.path.clone(),
            topic: T::TOPIC.to_string(),
            message: what,
        };
        if !message.is_finite() {
            return Err(refuse("a field is NaN or infinite".to_string()));
        }
        if message.t_s() < 0.0 {
            return Err(refuse(format!(
                "t_s = {} is before the run started",
                message.t_s()
            )));
        }
        let offset = (message.t_s() * 1e9).round() as u64;
        let Some(log_time) = self.options.start_unix_nanos.checked_add(offset) else {
            return Err(refuse(format!(
                "t_s = {} is beyond the timestamps MCAP can hold",
                message.t_s()
            )));
        };
        let data = serde_json::to_vec(message).map_err(|e| refuse(e.to_string()))?;
        let channel = ChannelInfo {
            topic: T::TOPIC.to_string(),
            schema_name: T::SCHEMA_NAME.to_string(),
            schema_encoding: "jsonschema".to_string(),
            schema: T::JSON_SCHEMA.as_bytes().to_vec(),
            message_encoding: "json".to_string(),
        };
        self.write_raw(&channel, log_time, &data)?;
        match self.tap.as_mut() {
            Some(tap) => tap(T::TOPIC, &data).map_err(|reason| DaqError::Stopped { reason }),
            None => Ok(()),
        }
    }

    /// Send every message from now on to `tap` too (see [`Tap`]).
    pub fn set_tap(&mut self, tap: Tap) {
        self.tap = Some(tap);
    }

    /// Write an already encoded message on `channel` (used by recovery).
    pub fn write_raw(
        &mut self,
        channel: &ChannelInfo,
        log_time_nanos: u64,
        data: &[u8],
    ) -> Result<()> {
        // Close the chunk first if it is due, so that what was written before is safe now.
        self.flush_if_due()?;
        let id = match self.channels.get(&channel.topic) {
            Some(&id) => id,
            None => {
                let w = self.writer()?;
                let schema = w.add_schema(
                    &channel.schema_name,
                    &channel.schema_encoding,
                    &channel.schema,
                );
                let id = schema.and_then(|s| {
                    w.add_channel(
                        s,
                        &channel.topic,
                        &channel.message_encoding,
                        &BTreeMap::new(),
                    )
                });
                let id = id.map_err(|e| self.mcap_err(e))?;
                self.channels.insert(channel.topic.clone(), id);
                id
            }
        };
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: self.sequence,
            log_time: log_time_nanos,
            publish_time: log_time_nanos,
        };
        let r = self.writer()?.write_to_known_channel(&header, data);
        r.map_err(|e| self.mcap_err(e))?;
        self.flush_if_due()
    }

    /// Close the chunk if it has been open for the flush interval. A recorder calls this on
    /// every tick, so that a quiet stream is not held in memory either.
    pub fn flush_if_due(&mut self) -> Result<()> {
        if self.last_flush.elapsed() >= self.options.flush_interval {
            self.flush()?;
        }
        Ok(())
    }

    /// Close the open chunk and push it to the file now.
    pub fn flush(&mut self) -> Result<()> {
        self.last_flush = Instant::now();
        let r = self.writer()?.flush();
        r.map_err(|e| self.mcap_err(e))
    }

    /// Finish the file: last chunk, summary, indexes, footer.
    pub fn finish(mut self) -> Result<LogSummary> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<LogSummary> {
        let Some(mut w) = self.writer.take() else {
            return Err(DaqError::Mcap {
                path: self.path.clone(),
                message: "already finished".to_string(),
            });
        };
        let summary = w.finish().map_err(|e| self.mcap_err(e))?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| io_error(&self.path, source))?;
        let stats = summary.stats.unwrap_or_default();
        Ok(LogSummary {
            messages: stats.message_count,
            chunks: u64::from(stats.chunk_count),
        })
    }
}

/// An MCAP error writing `path`. mcap reports every I/O failure as "I/O error from writing, or
/// reading a compression stream": the underlying error is looked at so that a full disk says so.
pub(crate) fn mcap_error(path: &str, e: mcap::McapError) -> DaqError {
    match e {
        mcap::McapError::Io(source) => io_error(path, source),
        e => DaqError::Mcap {
            path: path.to_string(),
            message: e.to_string(),
        },
    }
}

/// An I/O error writing `path`, a full disk named as [`DaqError::DiskFull`].
pub(crate) fn io_error(path: &str, source: std::io::Error) -> DaqError {
    if is_disk_full(&source) {
        DaqError::DiskFull {
            path: path.to_string(),
        }
    } else {
        DaqError::Io {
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

impl Drop for LogWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            if let Err(e) = self.finish_inner() {
                eprintln!(
                    "warning: {}: log dropped unfinished and could not be finished: {e}",
                    self.path
                );
            }
        }
    }
}
