//! Reading a log, whole or truncated.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{DaqError, Result};

/// The channel a message came on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`).
    pub schema_encoding: String,
    /// Schema text.
    pub schema: Vec<u8>,
    /// Message encoding (`json`).
    pub message_encoding: String,
}

/// One message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    /// Its topic.
    pub topic: String,
    /// MCAP log time, ns.
    pub log_time_nanos: u64,
    /// The encoded message (JSON).
    pub data: Vec<u8>,
}

/// Everything readable in a log file.
#[derive(Debug, Clone, Default)]
pub struct Log {
    /// Channels by topic.
    pub channels: BTreeMap<String, ChannelInfo>,
    /// Messages in file order.
    pub messages: Vec<LogMessage>,
    /// Metadata records: name and entries.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Why the file ends early, if it does: it was read up to its last complete chunk.
    pub truncated: Option<String>,
}

impl Log {
    /// The messages of one topic.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a LogMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }
    /// The entries of the metadata record `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, e)| e)
    }
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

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
        self.0.messages.push(LogMessage {
            topic: topic.to_string(),
            log_time_nanos,
            data: data.to_vec(),
        });
        Ok(())
    }
}

/// Read `path`. A file cut short (a killed recorder, a full disk) is read up to its last complete
/// chunk, and [`Log::truncated`] says why it ends. Corrupt bytes end the read the same way (chunk
/// CRCs are checked before a chunk's messages are taken), never with a panic.
pub fn read_log(path: &Path) -> Result<Log> {
    let mut log = Log::default();
    log.truncated = stream_log(path, &mut Collect(&mut log))?;
    Ok(log)
}

/// Pass every record of `path` to `visitor`, reading the file piece by piece (memory bounded by
/// the largest chunk, whatever the file's size). Returns why the file ends early, if it does
/// (read as far as it is readable, as [`read_log`]); a visitor's error ends the pass with it.
pub fn stream_log(path: &Path, visitor: &mut dyn Visitor) -> Result<Option<String>> {
    use std::io::{Read, Seek, SeekFrom};
    let name = path.display().to_string();
    let io = |source| DaqError::Io {
        path: name.clone(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut head = [0u8; 8];
    let head_len = read_up_to(&mut file, &mut head).map_err(io)?;
    if head[..head_len] != *MAGIC {
        return Err(DaqError::NotALog {
            path: name,
            message: "the MCAP magic bytes are missing".to_string(),
        });
    }
    let mut tail = [0u8; 8];
    let ends_with_magic = len >= 16
        && file.seek(SeekFrom::End(-8)).is_ok()
        && read_up_to(&mut file, &mut tail).is_ok_and(|n| n == 8)
        && tail == *MAGIC;
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    let mut source = std::io::BufReader::with_capacity(1 << 20, file);
    // The MCAP parser is third-party code reading untrusted bytes: a panic inside it must not
    // take the station down, so it becomes an error naming the file.
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parse(&mut |buf: &mut [u8]| source.read(buf), len, visitor)
    }));
    let (ended, finished) = match parsed {
        Ok(result) => result?,
        Err(_) => {
            return Err(DaqError::NotALog {
                path: name,
                message: "the MCAP parser failed on corrupt data".to_string(),
            })
        }
    };
    Ok(match ended {
        Some(why) => Some(why),
        None if !(finished && ends_with_magic) => {
            Some("the file has no footer: the writer did not finish it".to_string())
        }
        None => None,
    })
}

/// Read as many bytes as `buf` holds, or to the end of the file.
fn read_up_to(file: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    use std::io::Read;
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..])? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

/// One pass over the records with the sans-I/O reader, reading through `read`: channels,
/// messages, metadata go to `visitor`. Returns why the data ended early (if it did) and whether
/// the data section ended properly.
fn parse(
    read: &mut dyn FnMut(&mut [u8]) -> std::io::Result<usize>,
    len: u64,
    visitor: &mut dyn Visitor,
) -> Result<(Option<String>, bool)> {
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    // No record of ours is near this size; a larger length field is corruption, refused before
    // anything is allocated for it.
    let limit = (16 * len).clamp(64 << 20, 1 << 32) as usize;
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(options);
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut at: u64 = 0;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let buf = reader.insert(n);
                let got = match read(buf) {
                    Ok(got) => got,
                    Err(e) => return Ok((Some(format!("read error at byte {at}: {e}")), false)),
                };
                reader.notify_read(got);
                at += got as u64;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        match record {
            Ok(Record::Schema { header, data }) => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Ok(Record::Channel(c)) => {
                let (schema_name, schema_encoding, schema) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let info = ChannelInfo {
                    topic: c.topic,
                    schema_name,
                    schema_encoding,
                    schema,
                    message_encoding: c.message_encoding,
                };
                visitor.channel(&info)?;
                channels.insert(c.id, info);
            }
            Ok(Record::Message { header, data }) => {
                let Some(c) = channels.get(&header.channel_id) else {
                    return Ok((
                        Some(format!(
                            "a message on unknown channel {}: the file is corrupt",
                            header.channel_id
                        )),
                        false,
                    ));
                };
                visitor.message(&c.topic, header.log_time, &data)?;
            }
            Ok(Record::Metadata(m)) => visitor.metadata(&m.name, &m.metadata)?,
            // The data section is over; the summary repeats what was read.
            Ok(Record::DataEnd(_)) => return Ok((None, true)),
            Ok(_) => {}
            Err(e) => {
                return Ok((
                    Some(format!("read up to byte {at} of {len}; then: {e}")),
                    false,
                ));
            }
        }
    }
    Ok((None, false))
}
