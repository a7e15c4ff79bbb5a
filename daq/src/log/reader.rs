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
/// chunk, and [`Log::truncated`] says why it ends.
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
    let mut log = Log::default();
    let complete = bytes.len() >= 2 * MAGIC.len()
        && bytes.ends_with(MAGIC)
        && mcap::read::footer(&bytes).is_ok();
    if !complete {
        log.truncated = Some("the file has no footer: the writer did not finish it".to_string());
    }
    let options = enumset_ignore_end();
    let stream =
        mcap::MessageStream::new_with_options(&bytes, options).map_err(|e| DaqError::NotALog {
            path: name.clone(),
            message: e.to_string(),
        })?;
    for message in stream {
        match message {
            Ok(m) => {
                let c = &m.channel;
                log.channels
                    .entry(c.topic.clone())
                    .or_insert_with(|| ChannelInfo {
                        topic: c.topic.clone(),
                        schema_name: c
                            .schema
                            .as_ref()
                            .map(|s| s.name.clone())
                            .unwrap_or_default(),
                        schema_encoding: c
                            .schema
                            .as_ref()
                            .map(|s| s.encoding.clone())
                            .unwrap_or_default(),
                        schema: c
                            .schema
                            .as_ref()
                            .map(|s| s.data.to_vec())
                            .unwrap_or_default(),
                        message_encoding: c.message_encoding.clone(),
                    });
                log.messages.push(LogMessage {
                    topic: c.topic.clone(),
                    log_time_nanos: m.log_time,
                    data: m.data.into_owned(),
                });
            }
            Err(e) => {
                log.truncated = Some(format!("read up to the last complete chunk; then: {e}"));
                break;
            }
        }
    }
    let records = mcap::read::LinearReader::new_with_options(&bytes, options).map_err(|e| {
        DaqError::NotALog {
            path: name.clone(),
            message: e.to_string(),
        }
    })?;
    for record in records {
        match record {
            Ok(mcap::records::Record::Metadata(m)) => log.metadata.push((m.name, m.metadata)),
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(log)
}

fn enumset_ignore_end() -> enumset::EnumSet<mcap::read::Options> {
    enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic)
}
