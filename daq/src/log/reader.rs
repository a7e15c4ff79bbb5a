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

/// Read `path`. A file cut short (a killed recorder, a full disk) is read up to its last complete
/// chunk, and [`Log::truncated`] says why it ends. Corrupt bytes end the read the same way (chunk
/// CRCs are checked before a chunk's messages are taken), never with a panic.
pub fn read_log(path: &Path) -> Result<Log> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| DaqError::Io {
        path: name.clone(),
        source,
    })?;
    if !bytes.starts_with(MAGIC) {
        return Err(DaqError::NotALog {
            path: name,
            message: "the MCAP magic bytes are missing".to_string(),
        });
    }
    // The MCAP parser is third-party code reading untrusted bytes: a panic inside it must not
    // take the station down, so it becomes an error naming the file.
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse(&bytes)));
    let mut log = match parsed {
        Ok(log) => log,
        Err(_) => {
            return Err(DaqError::NotALog {
                path: name,
                message: "the MCAP parser failed on corrupt data".to_string(),
            })
        }
    };
    let complete = bytes.len() >= 2 * MAGIC.len()
        && bytes.ends_with(MAGIC)
        && mcap::read::footer(&bytes).is_ok();
    if !complete && log.truncated.is_none() {
        log.truncated = Some("the file has no footer: the writer did not finish it".to_string());
    }
    Ok(log)
}

/// One pass over the records with the sans-I/O reader: channels, messages, metadata.
fn parse(bytes: &[u8]) -> Log {
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    // No record of ours is near this size; a larger length field is corruption, refused before
    // anything is allocated for it.
    let limit = (16 * bytes.len()).clamp(64 << 20, 1 << 32);
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(options);
    let mut log = Log::default();
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut at = 0;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let n = n.min(bytes.len() - at);
                reader.insert(n).copy_from_slice(&bytes[at..at + n]);
                reader.notify_read(n);
                at += n;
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
                log.channels
                    .entry(info.topic.clone())
                    .or_insert_with(|| info.clone());
                channels.insert(c.id, info);
            }
            Ok(Record::Message { header, data }) => {
                let Some(c) = channels.get(&header.channel_id) else {
                    log.truncated = Some(format!(
                        "a message on unknown channel {}: the file is corrupt",
                        header.channel_id
                    ));
                    break;
                };
                log.messages.push(LogMessage {
                    topic: c.topic.clone(),
                    log_time_nanos: header.log_time,
                    data: data.into_owned(),
                });
            }
            Ok(Record::Metadata(m)) => log.metadata.push((m.name, m.metadata)),
            // The data section is over; the summary repeats what was read.
            Ok(Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(e) => {
                log.truncated = Some(format!(
                    "read up to byte {at} of {}; then: {e}",
                    bytes.len()
                ));
                break;
            }
        }
    }
    log
}
