//! Writing a log over any `Write + Seek` (a file, a `Cursor<Vec<u8>>` in tests; a pipe through
//! [`LogWriter::to_stream`]). One JSON channel per topic, created on first use; log time = run
//! start + t_s.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::{io_error, mcap_error, LogError, Result};
use crate::messages::{SimParticles, Topic};
use crate::metadata::{Entries, MetadataRecord};
use crate::reader::ChannelInfo;
use crate::scene::SceneUpdate;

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

/// The recorder's live stream: called with each message's topic and JSON after it is written
/// (the dashboard's feed). Its error stops the recording there (an e-stop from the dashboard,
/// [`LogError::Stopped`]); everything written so far stays in the file.
pub type Tap = Box<dyn FnMut(&str, &[u8]) -> std::result::Result<(), String> + Send>;

/// What a finished log holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogSummary {
    /// Messages written.
    pub messages: u64,
    /// Chunks written.
    pub chunks: u64,
}

/// An open log. Call [`LogWriter::finish`]; dropping it unfinished finishes it too but can only
/// print an error.
pub struct LogWriter<W: Write + Seek = BufWriter<File>> {
    path: String,
    writer: Option<mcap::Writer<W>>,
    channels: BTreeMap<String, u16>,
    options: LogOptions,
    last_flush: Instant,
    sequence: u32,
    /// Messages written, and the last one's log time (a resumed log is checked against them).
    written: (u64, u64),
    tap: Option<Tap>,
}

impl LogWriter {
    /// Create (or truncate) `path`.
    pub fn create(path: &Path, options: LogOptions) -> Result<LogWriter> {
        let name = path.display().to_string();
        let file = File::create(path).map_err(|source| io_error(&name, source))?;
        LogWriter::new(BufWriter::new(file), &name, options)
    }
}

impl<W: Write> LogWriter<mcap::write::NoSeek<W>> {
    /// A log written to a stream that cannot seek (a pipe, a socket): the same records, each
    /// chunk held in memory until it closes.
    pub fn to_stream(w: W, name: &str, options: LogOptions) -> Result<Self> {
        LogWriter::with(mcap::write::NoSeek::new(w), name, options, true)
    }
}

impl<W: Write + Seek> LogWriter<W> {
    /// A log written to `w`; `name` names it in errors.
    pub fn new(w: W, name: &str, options: LogOptions) -> Result<LogWriter<W>> {
        LogWriter::with(w, name, options, false)
    }

    fn with(w: W, name: &str, options: LogOptions, no_seek: bool) -> Result<LogWriter<W>> {
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(options.chunk_size))
            .profile("shearcell")
            .disable_seeking(no_seek)
            .create(w)
            .map_err(|e| mcap_error(name, e))?;
        Ok(LogWriter {
            path: name.to_string(),
            writer: Some(writer),
            channels: BTreeMap::new(),
            options,
            last_flush: Instant::now(),
            sequence: 0,
            written: (0, 0),
            tap: None,
        })
    }

    /// Messages written so far, and the last one's MCAP log time (ns): where a log that is to
    /// be continued stands.
    pub fn written(&self) -> (u64, u64) {
        self.written
    }

    /// Stop without finishing the file, as a killed process would: what was flushed stays, the
    /// open chunk and the buffer are lost (a test of what a kill leaves).
    pub fn abandon(mut self) {
        if let Some(w) = self.writer.take() {
            // mcap's writer finishes the file when dropped: a kill does not.
            std::mem::forget(w);
        }
    }

    /// The log's wall-clock time of t_s = 0, ns since the Unix epoch.
    pub fn start_unix_nanos(&self) -> u64 {
        self.options.start_unix_nanos
    }

    fn mcap_err(&self, e: mcap::McapError) -> LogError {
        mcap_error(&self.path, e)
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<W>> {
        let path = self.path.clone();
        self.writer.as_mut().ok_or(LogError::Mcap {
            path,
            message: "write after finish".to_string(),
        })
    }

    /// Write a metadata record (run, sample, protocol, scene) from its entries.
    pub fn write_metadata(&mut self, name: &str, entries: &Entries) -> Result<()> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries.clone(),
        };
        let r = self.writer()?.write_metadata(&record);
        r.map_err(|e| self.mcap_err(e))
    }

    /// Write a typed metadata record under its name.
    pub fn write_record<R: MetadataRecord>(&mut self, record: &R) -> Result<()> {
        self.write_metadata(R::NAME, &record.to_entries())
    }

    /// Log a message on its topic at its device time. Refused: a NaN or infinite field (JSON
    /// has no such numbers), a negative time.
    pub fn log<T: Topic>(&mut self, message: &T) -> Result<()> {
        let refuse = |what: String| LogError::Message {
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
        self.write_with(
            T::TOPIC,
            || ChannelInfo {
                topic: T::TOPIC.to_string(),
                schema_name: T::SCHEMA_NAME.to_string(),
                schema_encoding: "jsonschema".to_string(),
                schema: T::channel_schema(),
                message_encoding: "json".to_string(),
            },
            log_time,
            &data,
        )?;
        match self.tap.as_mut() {
            Some(tap) => tap(T::TOPIC, &data).map_err(|reason| LogError::Stopped { reason }),
            None => Ok(()),
        }
    }

    /// Log a picture of the packing: `/sim/particles` (what the analysis and the dashboard
    /// read) and `/sim/particles/scene` (the same disks for Foxglove's 3D panel).
    pub fn log_particles(&mut self, particles: &SimParticles) -> Result<()> {
        self.log(particles)?;
        self.log(&SceneUpdate::packing(particles))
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
        self.write_with(&channel.topic, || channel.clone(), log_time_nanos, data)
    }

    /// Write an encoded message on `topic`, adding its channel (`channel()`, asked only then)
    /// the first time.
    fn write_with(
        &mut self,
        topic: &str,
        channel: impl FnOnce() -> ChannelInfo,
        log_time_nanos: u64,
        data: &[u8],
    ) -> Result<()> {
        // Close the chunk first if it is due, so that what was written before is safe now.
        self.flush_if_due()?;
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let channel = channel();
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
                self.channels.insert(topic.to_string(), id);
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
        self.written = (self.written.0 + 1, log_time_nanos);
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
        self.finish_inner().map(|(summary, _)| summary)
    }

    /// Finish, and hand back the writer (a `Cursor<Vec<u8>>`'s bytes, say).
    pub fn finish_into_inner(mut self) -> Result<(LogSummary, W)> {
        let (summary, w) = self.finish_inner()?;
        w.ok_or_else(|| LogError::Mcap {
            path: self.path.clone(),
            message: "already finished".to_string(),
        })
        .map(|w| (summary, w))
    }

    fn finish_inner(&mut self) -> Result<(LogSummary, Option<W>)> {
        let Some(mut w) = self.writer.take() else {
            return Err(LogError::Mcap {
                path: self.path.clone(),
                message: "already finished".to_string(),
            });
        };
        let summary = w.finish().map_err(|e| self.mcap_err(e))?;
        let mut inner = w.into_inner();
        inner
            .flush()
            .map_err(|source| io_error(&self.path, source))?;
        let stats = summary.stats.unwrap_or_default();
        Ok((
            LogSummary {
                messages: stats.message_count,
                chunks: u64::from(stats.chunk_count),
            },
            Some(inner),
        ))
    }
}

impl<W: Write + Seek> Drop for LogWriter<W> {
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
