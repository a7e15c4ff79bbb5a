//! A training's checkpoint: after its preparation and after every cycle, the training writes
//! `training/<trajectory>.checkpoint` (replaced atomically), so that a task killed at its time
//! limit and run again goes on from its last cycle instead of from the start.
//!
//! A checkpoint holds the rig's whole state ([`RigCheckpoint`]: the engine's snapshot,
//! tangential springs included, and the rig's sampling counters), the executor's record so far,
//! and where the training log stood (messages written, the last one's log time). The log is
//! continued by rewriting: the killed run's `.partial` log is read (up to its last complete
//! chunk; the checkpoint flushed it first), its metadata and its first `messages` messages are
//! copied into a new `.partial`, which replaces the old one, and the training goes on writing
//! into it. One log per training, as if never interrupted, so nothing that reads logs needs to
//! know (a multi-part log would have asked that of every reader). The copy streams chunk by
//! chunk, so its memory is one chunk, whatever the log's size.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use shearcell_daq::error::{DaqError, Result};
use shearcell_daq::run::executor::Execution;
use shearcell_daq::simulated::dem::RigCheckpoint;
use shearcell_format::reader::{stream_log, ChannelInfo, Visitor};
use shearcell_format::LogError;
use shearcell_format::{LogOptions, LogWriter};
use shearcell_sim::stored::FileKind;

/// A checkpoint file: its tag and its layout's versions (a file of another version is refused
/// and the training starts over, never misread); 1 was written in bincode, 2 is the same layout
/// in postcard.
const FILE: FileKind = FileKind {
    tag: b"SCCKPT\0",
    name: "checkpoint",
    version: 2,
    bincode_version: 1,
};

/// Where a training stood after a cycle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Training cycles done (0: the preparation only).
    pub cycles: u32,
    /// Messages in the training log then, and the last one's MCAP log time, ns.
    pub log_written: (u64, u64),
    /// The log's wall-clock time of t_s = 0, ns since 1970 (the continued log keeps it).
    pub log_start_unix_nanos: u64,
    /// Wall time the training had taken, s, over every attempt up to here.
    pub wall_time_s: f64,
    /// The executor's record.
    pub run: Execution,
    /// The rig.
    pub rig: RigCheckpoint,
}

impl Checkpoint {
    /// Write to `path` through its `.partial` (a kill never leaves half a checkpoint).
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = FILE
            .encode(self)
            .map_err(|e| DaqError::invalid(&path.display().to_string(), "checkpoint", e))?;
        shearcell_daq::output::write_atomically(path, &bytes)
    }

    /// Read `path`; why not, as text, if it cannot be used (the training then starts over).
    pub fn load(path: &Path) -> std::result::Result<Checkpoint, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        FILE.decode(&bytes)
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// Copies a log's metadata and its first messages into a writer.
struct Copy<'a> {
    out: &'a mut LogWriter,
    channels: BTreeMap<String, ChannelInfo>,
    left: u64,
    last_log_time_nanos: u64,
}

impl Visitor for Copy<'_> {
    fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> shearcell_format::Result<()> {
        self.out.write_metadata(name, entries)
    }

    fn channel(&mut self, info: &ChannelInfo) -> shearcell_format::Result<()> {
        self.channels.insert(info.topic.clone(), info.clone());
        Ok(())
    }

    fn message(
        &mut self,
        topic: &str,
        log_time_nanos: u64,
        data: &[u8],
    ) -> shearcell_format::Result<()> {
        if self.left == 0 {
            // The rest was written after the checkpoint: redone by the resumed training.
            return Err(LogError::Stopped {
                reason: "copied up to the checkpoint".to_string(),
            });
        }
        let Some(channel) = self.channels.get(topic) else {
            return Err(LogError::Stopped {
                reason: format!("a message on {topic} before its channel"),
            });
        };
        self.out.write_raw(channel, log_time_nanos, data)?;
        self.left -= 1;
        self.last_log_time_nanos = log_time_nanos;
        Ok(())
    }
}

/// The log `partial` continued from `checkpoint`: its metadata and messages up to the
/// checkpoint rewritten into a new file that then replaces it, open for the rest. `Ok(Err(why))`
/// where the file does not hold what the checkpoint says it wrote (the training starts over).
pub fn continue_log(
    partial: &Path,
    checkpoint: &Checkpoint,
) -> Result<std::result::Result<LogWriter, String>> {
    if !partial.is_file() {
        return Ok(Err(format!("{}: missing", partial.display())));
    }
    let rewrite = PathBuf::from(format!("{}.resume.partial", partial.display()));
    let mut out = LogWriter::create(
        &rewrite,
        LogOptions {
            start_unix_nanos: checkpoint.log_start_unix_nanos,
            ..LogOptions::default()
        },
    )?;
    let (messages, last) = checkpoint.log_written;
    let mut copy = Copy {
        out: &mut out,
        channels: BTreeMap::new(),
        left: messages,
        last_log_time_nanos: 0,
    };
    let read = stream_log(partial, &mut copy);
    let (left, copied_last) = (copy.left, copy.last_log_time_nanos);
    let refused = match read {
        Ok(_) | Err(LogError::Stopped { .. }) if left == 0 && copied_last == last => None,
        Ok(_) | Err(LogError::Stopped { .. }) => Some(format!(
            "{}: holds {} of the {messages} messages the checkpoint counts",
            partial.display(),
            messages - left
        )),
        Err(e) => Some(e.to_string()),
    };
    if let Some(why) = refused {
        let _ = out.finish();
        let _ = std::fs::remove_file(&rewrite);
        return Ok(Err(why));
    }
    out.flush()?;
    std::fs::rename(&rewrite, partial).map_err(|source| DaqError::Io {
        path: partial.display().to_string(),
        source,
    })?;
    Ok(Ok(out))
}
