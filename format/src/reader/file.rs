//! The parsers driven over a file (or bytes in memory): [`read_log`], [`stream_log`],
//! [`salvage`], and [`recover`], which rewrites a damaged log into a whole one.

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::{ChannelInfo, Log, LogParser, ReadEvent, Salvage, SalvageEvent, SalvageParser};
use crate::error::{LogError, Result};
use crate::writer::{LogOptions, LogWriter};

/// What a pass over a log's records reports to its caller, record by record.
pub trait Visitor {
    /// A metadata record.
    fn metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()>;
    /// A channel, before its first message.
    fn channel(&mut self, _info: &ChannelInfo) -> Result<()> {
        Ok(())
    }
    /// A message, in file order.
    fn message(&mut self, topic: &str, log_time_nanos: u64, data: &[u8]) -> Result<()>;
}

/// Collects everything into a [`Log`].
struct Collect<'a>(&'a mut Log);

impl Visitor for Collect<'_> {
    fn metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        self.0.metadata.push((name.to_string(), entries.clone()));
        Ok(())
    }
    fn channel(&mut self, info: &ChannelInfo) -> Result<()> {
        self.0
            .channels
            .entry(info.topic.clone())
            .or_insert_with(|| info.clone());
        Ok(())
    }
    fn message(&mut self, topic: &str, log_time_nanos: u64, data: &[u8]) -> Result<()> {
        self.0.messages.push(super::LogMessage {
            topic: topic.to_string(),
            log_time_nanos,
            data: data.to_vec(),
        });
        Ok(())
    }
}

/// A file read by offset through a buffer.
struct LogFile {
    file: std::io::BufReader<std::fs::File>,
    /// Where the buffered reader stands.
    at: u64,
    len: u64,
    name: String,
}

impl LogFile {
    fn open(path: &Path) -> Result<LogFile> {
        let name = path.display().to_string();
        let io = |source| LogError::Io {
            path: name.clone(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let metadata = file.metadata().map_err(io)?;
        if metadata.is_dir() {
            // A folder opens on Linux; say what it is rather than "not a log".
            return Err(io(std::io::Error::from(std::io::ErrorKind::IsADirectory)));
        }
        Ok(LogFile {
            file: std::io::BufReader::with_capacity(1 << 20, file),
            at: 0,
            len: metadata.len(),
            name,
        })
    }

    /// `len` bytes from `pos`.
    fn read_at(&mut self, pos: u64, len: usize) -> std::io::Result<Vec<u8>> {
        if pos != self.at {
            // Within the buffer if near (a chunk's header, then its body): no refill.
            match (i64::try_from(pos), i64::try_from(self.at)) {
                (Ok(to), Ok(from)) if self.at != u64::MAX => self.file.seek_relative(to - from)?,
                _ => {
                    self.file.seek(SeekFrom::Start(pos))?;
                }
            }
        }
        self.at = pos.saturating_add(len as u64);
        let mut buf = vec![0u8; len];
        let r = self.file.read_exact(&mut buf);
        if r.is_err() {
            self.at = u64::MAX; // unknown: seek next time
        }
        r.map(|()| buf)
    }
}

/// Bytes in memory, read by offset.
fn slice_at(bytes: &[u8], pos: u64, len: usize) -> std::io::Result<Vec<u8>> {
    usize::try_from(pos)
        .ok()
        .and_then(|p| bytes.get(p..p.checked_add(len)?))
        .map(<[u8]>::to_vec)
        .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::UnexpectedEof))
}

/// Drive a [`LogParser`] to its end, reading through `read`, every record to `visitor`.
fn drive(
    parser: &mut LogParser,
    read: &mut dyn FnMut(u64, usize) -> std::io::Result<Vec<u8>>,
    visitor: &mut dyn Visitor,
) -> Result<Option<String>> {
    loop {
        match parser.next_event()? {
            ReadEvent::Read { offset, len } => match read(offset, len) {
                Ok(bytes) => parser.fill(bytes)?,
                Err(e) => parser.fail(e)?,
            },
            ReadEvent::Channel(info) => visitor.channel(&info)?,
            ReadEvent::Metadata { name, entries } => visitor.metadata(&name, &entries)?,
            ReadEvent::Message(m) => visitor.message(&m.topic, m.log_time_nanos, &m.data)?,
            ReadEvent::Done { truncated } => return Ok(truncated),
        }
    }
}

/// A log file's records one by one: the [`LogParser`] driven over the file, its reads done here.
/// [`LogFileReader::next_record`] never returns [`ReadEvent::Read`].
pub struct LogFileReader {
    file: LogFile,
    parser: LogParser,
}

impl LogFileReader {
    /// Open `path` (an error if it cannot be opened or is a folder).
    pub fn open(path: &Path) -> Result<LogFileReader> {
        let file = LogFile::open(path)?;
        let parser = LogParser::new(&file.name, file.len);
        Ok(LogFileReader { file, parser })
    }

    /// The next record, or [`ReadEvent::Done`] with why the file ends early, if it does.
    pub fn next_record(&mut self) -> Result<ReadEvent> {
        loop {
            match self.parser.next_event()? {
                ReadEvent::Read { offset, len } => match self.file.read_at(offset, len) {
                    Ok(bytes) => self.parser.fill(bytes)?,
                    Err(e) => self.parser.fail(e)?,
                },
                record => return Ok(record),
            }
        }
    }
}

/// Read `path`. A file cut short (a killed recorder, a full disk) is read up to its last complete
/// chunk, and [`Log::truncated`] says why it ends. Corrupt bytes cost the chunk they fall in
/// (chunk CRCs are checked before a chunk's messages are taken): the read goes on at the next
/// intact chunk and [`Log::truncated`] names the bytes skipped. Never a panic.
pub fn read_log(path: &Path) -> Result<Log> {
    let mut log = Log::default();
    log.truncated = stream_log(path, &mut Collect(&mut log))?;
    Ok(log)
}

/// Read a log held in memory (`name` names it in errors), as [`read_log`] reads a file.
pub fn read_log_bytes(name: &str, bytes: &[u8]) -> Result<Log> {
    let mut log = Log::default();
    let mut parser = LogParser::new(name, bytes.len() as u64);
    log.truncated = drive(
        &mut parser,
        &mut |pos, len| slice_at(bytes, pos, len),
        &mut Collect(&mut log),
    )?;
    Ok(log)
}

/// Pass every record of `path` to `visitor`, reading the file piece by piece (memory bounded by
/// the largest chunk, whatever the file's size). Returns why the file is incomplete, if it is
/// (read as far as it is readable, as [`read_log`]); a visitor's error ends the pass with it.
pub fn stream_log(path: &Path, visitor: &mut dyn Visitor) -> Result<Option<String>> {
    let mut reader = LogFileReader::open(path)?;
    drive(
        &mut reader.parser,
        &mut |pos, len| reader.file.read_at(pos, len),
        visitor,
    )
}

/// Read everything recoverable of `path`, however damaged ([`SalvageParser`]). A bad magic is
/// tolerated; a file where nothing at all is readable is refused as [`LogError::NotALog`].
pub fn salvage(path: &Path) -> Result<Salvage> {
    let mut file = LogFile::open(path)?;
    let mut parser = SalvageParser::new(&file.name, file.len);
    loop {
        match parser.next_event()? {
            SalvageEvent::Read { offset, len } => match file.read_at(offset, len) {
                Ok(bytes) => parser.fill(bytes)?,
                Err(e) => parser.fail(e)?,
            },
            SalvageEvent::Done(saved) => return Ok(*saved),
        }
    }
}

/// Rewrite everything recoverable of `broken` ([`salvage`]: every chunk whose CRC holds, found
/// by the chunk index or by scanning) into `fixed`, a valid, indexed, finished log. Returns what
/// was saved, what the file claimed and what was skipped, for the report. The new file is
/// written beside `fixed` and renamed into place only when finished, so `fixed` may even be
/// `broken` itself (`shearcell recover` refuses that: it never replaces an input, nor a device
/// or a FIFO). Where no message survives, nothing is written (the salvage returned has no
/// message).
pub fn recover(broken: &Path, fixed: &Path) -> Result<Salvage> {
    let saved = salvage(broken)?;
    let log = &saved.log;
    if log.messages.is_empty() {
        // Nothing to keep: no output, so that a retry is not refused by an empty file.
        return Ok(saved);
    }
    let partial = crate::partial_path(fixed);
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
    std::fs::rename(&partial, fixed).map_err(|source| LogError::Io {
        path: fixed.display().to_string(),
        source,
    })?;
    Ok(saved)
}
