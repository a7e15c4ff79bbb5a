//! The reading algorithm behind [`super::LogParser`] and [`super::SalvageParser`]: the
//! summary, the linear walk with its resynchronisation, the salvage, every length checked. It
//! reads only through [`Source::read_at`], which waits for the parser's caller to hand the bytes
//! over: no I/O here.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;

use mcap::records::{op, Record};

use super::{ChannelInfo, Log, LogMessage, ReadEvent, Salvage, Skipped, Source};
use crate::error::{LogError, Result};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// Opcode and length prefix of every record.
const PREFIX: u64 = 9;
/// A chunk's fixed fields before its compression name: start and end time, uncompressed size,
/// CRC, the name's length.
const CHUNK_FIXED: usize = 32;
/// A chunk header up to its compressed size, with the longest compression name ("zstd").
const CHUNK_HEAD: usize = CHUNK_FIXED + 4 + 8;
/// Decompressed chunks may exceed the file by this much (a small file of well-compressing data),
/// no more: a corrupt uncompressed size cannot make the reader allocate beyond it.
const INFLATE_SLACK: u64 = 64 << 20;

/// The linear pass ([`super::LogParser`]): every record in file order to the parser's caller.
pub(super) async fn stream(mut file: Core) -> Result<Option<String>> {
    if !file.magic().await {
        return Err(file.not_a_log("the MCAP magic bytes are missing"));
    }
    let mut channels = Channels::default();
    let summary = file.summary().await?;
    if let Some(s) = &summary {
        s.items.iter().for_each(|item| channels.add(item));
    }
    let mut dropped = 0u64;
    let source = file.source.clone();
    let walk = file
        .walk(&BTreeMap::new(), &mut |_, _, found| {
            let Found::Items(items) = found else {
                return Ok(());
            };
            for item in items {
                channels.add(&item);
                match item {
                    Item::Channel { id, .. } => {
                        if let Some(info) = channels.first_sight(id) {
                            source.emit(ReadEvent::Channel(info.clone()));
                        }
                    }
                    Item::Message {
                        channel_id,
                        log_time,
                        data,
                    } => {
                        if let Some(info) = channels.first_sight(channel_id) {
                            source.emit(ReadEvent::Channel(info.clone()));
                        }
                        match channels.info(channel_id) {
                            Some(info) => source.emit(ReadEvent::Message(LogMessage {
                                topic: info.topic.clone(),
                                log_time_nanos: log_time,
                                data,
                            })),
                            None => dropped += 1,
                        }
                    }
                    Item::Metadata { name, entries } => {
                        source.emit(ReadEvent::Metadata { name, entries });
                    }
                    Item::Schema { .. } => {}
                }
            }
            Ok(())
        })
        .await?;
    let mut why: Vec<String> = Vec::new();
    if let Some(e) = &walk.read_error {
        why.push(e.clone());
    }
    why.extend(walk.skipped.iter().map(describe));
    if dropped > 0 {
        why.push(format!("{dropped} messages on unknown channels dropped"));
    }
    if why.is_empty() && !(walk.finished && file.ends_with_magic().await?) {
        why.push("the file has no footer: the writer did not finish it".to_string());
    }
    Ok((!why.is_empty()).then(|| why.join("; ")))
}

/// The salvage ([`super::SalvageParser`]): the chunks the chunk index points to where the
/// summary is intact, and every chunk a forward scan finds, each taken only if its CRC holds.
/// Schemas and channels are taken wherever found (the summary repeats them), metadata from the
/// data section and the metadata index. A bad magic is tolerated; a file where nothing at all is
/// readable is refused as [`LogError::NotALog`].
pub(super) async fn salvage(mut file: Core) -> Result<Salvage> {
    let magic = file.magic().await;
    let name = file.name.clone();
    let io = |source| LogError::Io {
        path: name.clone(),
        source,
    };
    let summary = file.summary().await?.unwrap_or_default();
    let mut found: BTreeMap<u64, (u64, Vec<Item>)> = BTreeMap::new();
    // A chunk the index points to in vain is not reported here: if its bytes are bad, the
    // linear pass below fails there too and says why.
    for &offset in &summary.chunks {
        if let Ok((Found::Items(items), end)) = file.record_at(offset, true).await.map_err(io)? {
            found.insert(offset, (end, items));
        }
    }
    for &offset in &summary.metadata {
        if let Ok((Found::Items(items), end)) = file.record_at(offset, false).await.map_err(io)? {
            if matches!(items.as_slice(), [Item::Metadata { .. }]) {
                found.insert(offset, (end, items));
            }
        }
    }
    let known: BTreeMap<u64, u64> = found.iter().map(|(&o, &(e, _))| (o, e)).collect();
    let walk = file
        .walk(&known, &mut |offset, end, found_here| {
            if let Found::Items(items) = found_here {
                found.insert(offset, (end, items));
            }
            Ok(())
        })
        .await?;
    let data_end = summary.start.unwrap_or(file.len);
    let mut skipped = Vec::new();
    for gap in &walk.skipped {
        uncovered(gap, &found, data_end, &mut skipped);
    }

    // The data section's schema and channel records first: the first copy of an id is kept,
    // and those copies sit in chunks whose CRC was checked, where the summary's copies have no
    // checksum (a flipped byte in a summary topic would otherwise rename every message of the
    // channel to a topic that was never written).
    let mut channels = Channels::default();
    found
        .values()
        .flat_map(|(_, items)| items)
        .for_each(|item| channels.add(item));
    summary.items.iter().for_each(|item| channels.add(item));
    let mut log = Log::default();
    let mut dropped = 0u64;
    for item in found.into_values().flat_map(|(_, items)| items) {
        match item {
            Item::Message {
                channel_id,
                log_time,
                data,
            } => match channels.info(channel_id) {
                Some(info) => {
                    log.channels
                        .entry(info.topic.clone())
                        .or_insert_with(|| info.clone());
                    log.messages.push(LogMessage {
                        topic: info.topic.clone(),
                        log_time_nanos: log_time,
                        data,
                    });
                }
                None => dropped += 1,
            },
            Item::Metadata { name, entries } => log.metadata.push((name, entries)),
            Item::Schema { .. } | Item::Channel { .. } => {}
        }
    }
    if !magic && log.messages.is_empty() && log.metadata.is_empty() {
        return Err(file.not_a_log("the MCAP magic bytes are missing"));
    }
    let mut why: Vec<String> = skipped.iter().map(describe).collect();
    if let Some(e) = walk.read_error {
        why.push(e);
    }
    if dropped > 0 {
        why.push(format!("{dropped} messages on unknown channels dropped"));
    }
    if why.is_empty() && summary.start.is_none() {
        why.push("the file has no footer: the writer did not finish it".to_string());
    }
    log.truncated = (!why.is_empty()).then(|| why.join("; "));
    Ok(Salvage {
        log,
        claimed: summary.message_count,
        skipped,
    })
}

fn describe(s: &Skipped) -> String {
    format!("bytes {}..{} unreadable ({})", s.start, s.end, s.why)
}

/// The parts of `gap` (clipped to the data section) that no record in `found` covers.
fn uncovered(
    gap: &Skipped,
    found: &BTreeMap<u64, (u64, Vec<Item>)>,
    data_end: u64,
    out: &mut Vec<Skipped>,
) {
    let end = if gap.start < data_end {
        gap.end.min(data_end)
    } else {
        gap.end
    };
    let mut at = gap.start;
    for (&start, &(stop, _)) in found.range(..end) {
        if stop <= at {
            continue;
        }
        if start > at {
            out.push(Skipped {
                start: at,
                end: start,
                why: gap.why.clone(),
            });
        }
        at = at.max(stop);
    }
    if at < end {
        out.push(Skipped {
            start: at,
            end,
            why: gap.why.clone(),
        });
    }
}

/// A record of the data section or of a chunk, parsed and owned.
#[derive(Debug, Clone)]
enum Item {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Vec<u8>,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        message_encoding: String,
    },
    Message {
        channel_id: u16,
        log_time: u64,
        data: Vec<u8>,
    },
    Metadata {
        name: String,
        entries: BTreeMap<String, String>,
    },
}

/// What the record at an offset turned out to be.
enum Found {
    /// A chunk's records, or one record of the data section we use.
    Items(Vec<Item>),
    /// Data end or footer: the data section is over.
    End,
    /// A record we do not use whose fields are corrupt (its length is in step, so the pass goes
    /// on after it).
    Bad(String),
    /// Anything else (header, indexes, attachments, statistics): skipped by its length.
    Other,
}

/// Schemas and channels seen so far, to name each message's channel.
#[derive(Default)]
struct Channels {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    raw: BTreeMap<u16, (u16, String, String)>,
    resolved: BTreeMap<u16, ChannelInfo>,
    reported: BTreeSet<u16>,
}

impl Channels {
    fn add(&mut self, item: &Item) {
        match item {
            Item::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                self.schemas
                    .entry(*id)
                    .or_insert_with(|| (name.clone(), encoding.clone(), data.clone()));
            }
            Item::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            } => {
                self.raw
                    .entry(*id)
                    .or_insert_with(|| (*schema_id, topic.clone(), message_encoding.clone()));
            }
            _ => {}
        }
    }

    fn info(&mut self, id: u16) -> Option<&ChannelInfo> {
        if !self.resolved.contains_key(&id) {
            let (schema_id, topic, message_encoding) = self.raw.get(&id)?.clone();
            let (schema_name, schema_encoding, schema) =
                self.schemas.get(&schema_id).cloned().unwrap_or_default();
            let info = ChannelInfo {
                topic,
                schema_name,
                schema_encoding,
                schema,
                message_encoding,
            };
            self.resolved.insert(id, info);
        }
        self.resolved.get(&id)
    }

    /// The channel, the first time it is asked for and known.
    fn first_sight(&mut self, id: u16) -> Option<&ChannelInfo> {
        if self.reported.contains(&id) || !self.raw.contains_key(&id) {
            return None;
        }
        self.reported.insert(id);
        self.info(id)
    }
}

/// What the summary section holds, as far as it is readable.
#[derive(Default)]
struct Summary {
    /// Where it starts (the end of the data section), if the footer is readable.
    start: Option<u64>,
    /// Schemas and channels.
    items: Vec<Item>,
    /// Where each chunk starts, by the chunk index.
    chunks: Vec<u64>,
    /// Offsets of the metadata records.
    metadata: Vec<u64>,
    /// The statistics' message count.
    message_count: Option<u64>,
}

/// A linear pass's outcome.
struct Walk {
    /// Byte ranges skipped after a corrupt record, to where the pass went on (or the end).
    skipped: Vec<Skipped>,
    /// Whether the pass reached the end of the data section.
    finished: bool,
    /// An I/O error that ended the pass.
    read_error: Option<String>,
}

/// A log read by offset through the parser's caller, every length checked against its size.
pub(super) struct Core {
    source: Source,
    len: u64,
    name: String,
    /// The chunk index: uncompressed and compressed size of the chunk at each offset.
    index: BTreeMap<u64, (u64, u64)>,
}

impl Core {
    /// The log `name` of `len` bytes, read through `source`.
    pub(super) fn new(source: Source, len: u64, name: String) -> Core {
        Core {
            source,
            len,
            name,
            index: BTreeMap::new(),
        }
    }

    /// Whether it starts with the MCAP magic.
    async fn magic(&mut self) -> bool {
        let mut head = [0u8; 8];
        self.len >= 8 && self.read_at(0, &mut head).await.is_ok() && head == *MAGIC
    }

    fn not_a_log(&self, message: &str) -> LogError {
        LogError::NotALog {
            path: self.name.clone(),
            message: message.to_string(),
        }
    }

    fn io(&self, source: std::io::Error) -> LogError {
        LogError::Io {
            path: self.name.clone(),
            source,
        }
    }

    /// Fill `buf` from `pos`; the caller has checked that the file holds it.
    async fn read_at(&mut self, pos: u64, buf: &mut [u8]) -> std::io::Result<()> {
        self.source.read_at(pos, buf).await
    }

    async fn chunk_opcode_at(&mut self, pos: u64) -> std::io::Result<bool> {
        let mut opcode = [0u8];
        self.read_at(pos, &mut opcode).await?;
        Ok(opcode[0] == op::CHUNK)
    }

    async fn ends_with_magic(&mut self) -> Result<bool> {
        let mut tail = [0u8; 8];
        if self.len < 16 {
            return Ok(false);
        }
        self.read_at(self.len - 8, &mut tail)
            .await
            .map_err(|e| self.io(e))?;
        Ok(tail == *MAGIC)
    }

    /// The record at `pos`, parsed, and where it ends; `Err(why)` if it is corrupt. With
    /// `chunk`, it is read as a chunk whatever its opcode (the chunk index says it is one).
    async fn record_at(
        &mut self,
        pos: u64,
        chunk: bool,
    ) -> std::io::Result<std::result::Result<(Found, u64), String>> {
        let left = self.len.saturating_sub(pos);
        if pos < 8 || left < PREFIX {
            return Ok(Err(format!(
                "the file ends inside the record at byte {pos}"
            )));
        }
        let mut prefix = [0u8; PREFIX as usize];
        self.read_at(pos, &mut prefix).await?;
        let opcode = if chunk { op::CHUNK } else { prefix[0] };
        if opcode == op::CHUNK {
            return self.chunk_at(pos).await;
        }
        let length = u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default());
        if length > left - PREFIX {
            return Ok(Err(format!(
                "a record of {length} bytes at byte {pos} runs past the end of the file ({} bytes left)",
                left - PREFIX
            )));
        }
        let end = pos + PREFIX + length;
        let found = match opcode {
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA => {
                let mut body = vec![0u8; length as usize];
                self.read_at(pos + PREFIX, &mut body).await?;
                match item(opcode, &body) {
                    Ok(item) => Found::Items(item.into_iter().collect()),
                    Err(why) => return Ok(Err(format!("at byte {pos}: {why}"))),
                }
            }
            op::DATA_END | op::FOOTER => Found::End,
            op::HEADER..=op::DATA_END => {
                let mut body = vec![0u8; length as usize];
                self.read_at(pos + PREFIX, &mut body).await?;
                let parsed = check_lengths(opcode, &body)
                    .and_then(|()| mcap::parse_record(opcode, &body).map_err(|e| e.to_string()));
                match parsed {
                    Ok(_) => Found::Other,
                    Err(why) => Found::Bad(format!(
                        "a corrupt record (opcode 0x{opcode:02x}) at byte {pos}: {why}"
                    )),
                }
            }
            _ => {
                return Ok(Err(format!(
                    "unknown record opcode 0x{opcode:02x} at byte {pos}"
                )))
            }
        };
        Ok(Ok((found, end)))
    }

    /// The chunk at `pos`, whatever its opcode and length field say: its length follows from its
    /// header, and its CRC vouches for the content. Should it fail and the chunk index know this
    /// chunk, it is tried again with the index's sizes (a flipped size byte costs nothing then).
    async fn chunk_at(
        &mut self,
        pos: u64,
    ) -> std::io::Result<std::result::Result<(Found, u64), String>> {
        let first = self.try_chunk(pos, None).await?;
        match (first, self.index.get(&pos).copied()) {
            (Err(why), Some(sizes)) => Ok(self.try_chunk(pos, Some(sizes)).await?.map_err(|_| why)),
            (read, _) => Ok(read),
        }
    }

    /// The chunk at `pos`, its uncompressed and compressed sizes replaced by `sizes` if given.
    async fn try_chunk(
        &mut self,
        pos: u64,
        sizes: Option<(u64, u64)>,
    ) -> std::io::Result<std::result::Result<(Found, u64), String>> {
        let left = self.len.saturating_sub(pos).saturating_sub(PREFIX);
        let mut head = [0u8; CHUNK_HEAD];
        if left < CHUNK_HEAD as u64 {
            return Ok(Err(format!("the file ends inside the chunk at byte {pos}")));
        }
        self.read_at(pos + PREFIX, &mut head).await?;
        if let Some(sizes) = sizes {
            set_sizes(&mut head, sizes);
        }
        let inflate = self.len.saturating_add(INFLATE_SLACK);
        let Some(length) = plausible_chunk(&head, inflate) else {
            return Ok(Err(format!("no valid chunk header at byte {pos}")));
        };
        if length > left {
            return Ok(Err(format!(
                "the chunk of {length} bytes at byte {pos} runs past the end of the file ({left} bytes left)"
            )));
        }
        let mut body = vec![0u8; length as usize];
        self.read_at(pos + PREFIX, &mut body).await?;
        if let Some(sizes) = sizes {
            set_sizes(&mut body, sizes);
        }
        Ok(match chunk_items(&body, inflate) {
            Ok(items) => Ok((Found::Items(items), pos + PREFIX + length)),
            Err(why) => Err(format!("the chunk at byte {pos}: {why}")),
        })
    }

    /// The first chunk at or after `from` that reads whole with its CRC: where to go on after a
    /// corrupt record. Returns it, read, and where it ends.
    async fn resync(&mut self, from: u64) -> std::io::Result<Option<(u64, Found, u64)>> {
        const WINDOW: u64 = 1 << 16;
        const LOOK: u64 = PREFIX + CHUNK_HEAD as u64;
        let limit = self.len.saturating_add(INFLATE_SLACK);
        let mut start = from;
        while start.saturating_add(LOOK) <= self.len {
            let n = (self.len - start).min(WINDOW + LOOK) as usize;
            let mut buf = vec![0u8; n];
            self.read_at(start, &mut buf).await?;
            let scan = n.saturating_sub(LOOK as usize - 1).min(WINDOW as usize);
            for i in 0..scan {
                if buf[i] != op::CHUNK {
                    continue;
                }
                let q = start + i as u64;
                let head = &buf[i + PREFIX as usize..i + LOOK as usize];
                if plausible_chunk(head, limit).is_none_or(|l| l > self.len - q - PREFIX) {
                    continue;
                }
                if let Ok((found, end)) = self.record_at(q, false).await? {
                    return Ok(Some((q, found, end)));
                }
            }
            start += scan.max(1) as u64;
        }
        Ok(None)
    }

    /// Every record of the data section from the start, in file order, to `f` (with where it
    /// starts and ends); a record at an offset in `known` (already read) is stepped over to its
    /// known end. After a corrupt record the pass goes on at the next intact chunk.
    async fn walk(
        &mut self,
        known: &BTreeMap<u64, u64>,
        f: &mut dyn FnMut(u64, u64, Found) -> Result<()>,
    ) -> Result<Walk> {
        let mut walk = Walk {
            skipped: Vec::new(),
            finished: false,
            read_error: None,
        };
        let mut pos = 8u64;
        while pos < self.len {
            if let Some(&end) = known.get(&pos) {
                pos = end;
                continue;
            }
            let read = match self.record_at(pos, false).await {
                // Perhaps a chunk whose opcode byte is what is corrupt.
                Ok(r @ (Err(_) | Ok((Found::Bad(_), _)))) => {
                    match self.chunk_opcode_at(pos).await {
                        Ok(false) => self.record_at(pos, true).await.map(|c| c.or(r)),
                        Ok(true) => Ok(r),
                        Err(e) => Err(e),
                    }
                }
                other => other,
            };
            let read = match read {
                Ok(r) => r,
                Err(e) => {
                    walk.read_error = Some(format!("read error at byte {pos}: {e}"));
                    break;
                }
            };
            match read {
                Ok((Found::End, _)) => {
                    walk.finished = true;
                    break;
                }
                Ok((Found::Bad(why), end)) => {
                    walk.skipped.push(Skipped {
                        start: pos,
                        end,
                        why,
                    });
                    pos = end;
                }
                Ok((found, end)) => {
                    f(pos, end, found)?;
                    self.source.handed_out().await;
                    pos = end;
                }
                Err(why) => {
                    let next = match self.resync(pos + 1).await {
                        Ok(next) => next,
                        Err(e) => {
                            walk.read_error = Some(format!("read error after byte {pos}: {e}"));
                            None
                        }
                    };
                    let resume = next.as_ref().map_or(self.len, |(q, _, _)| *q);
                    walk.skipped.push(Skipped {
                        start: pos,
                        end: resume,
                        why,
                    });
                    let Some((q, found, end)) = next else { break };
                    if walk.read_error.is_some() {
                        break;
                    }
                    f(q, end, found)?;
                    self.source.handed_out().await;
                    pos = end;
                }
            }
        }
        Ok(walk)
    }

    /// The summary section, as far as it reads: none if the footer is not there.
    async fn summary(&mut self) -> Result<Option<Summary>> {
        // Footer record: prefix and three fields (20 bytes), then the closing magic.
        const FOOTER: u64 = PREFIX + 20 + 8;
        if self.len < 8 + FOOTER || !self.ends_with_magic().await? {
            return Ok(None);
        }
        let footer_at = self.len - FOOTER;
        let mut footer = [0u8; FOOTER as usize - 8];
        self.read_at(footer_at, &mut footer)
            .await
            .map_err(|e| self.io(e))?;
        let Some(Record::Footer(f)) = (footer[0] == op::FOOTER)
            .then(|| mcap::parse_record(op::FOOTER, &footer[PREFIX as usize..]).ok())
            .flatten()
        else {
            return Ok(None);
        };
        if f.summary_start < 8 || f.summary_start > footer_at {
            return Ok(None);
        }
        let mut summary = Summary {
            start: Some(f.summary_start),
            ..Summary::default()
        };
        let mut pos = f.summary_start;
        while pos + PREFIX <= footer_at {
            let mut prefix = [0u8; PREFIX as usize];
            self.read_at(pos, &mut prefix)
                .await
                .map_err(|e| self.io(e))?;
            let opcode = prefix[0];
            let length = u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default());
            if length > footer_at - pos - PREFIX {
                break; // corrupt from here: keep what was read
            }
            if matches!(
                opcode,
                op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::METADATA_INDEX | op::STATISTICS
            ) {
                let mut body = vec![0u8; length as usize];
                self.read_at(pos + PREFIX, &mut body)
                    .await
                    .map_err(|e| self.io(e))?;
                if check_lengths(opcode, &body).is_err() {
                    break;
                }
                match mcap::parse_record(opcode, &body) {
                    Ok(Record::ChunkIndex(c)) => {
                        summary.chunks.push(c.chunk_start_offset);
                        self.index.insert(
                            c.chunk_start_offset,
                            (c.uncompressed_size, c.compressed_size),
                        );
                    }
                    Ok(Record::MetadataIndex(m)) => summary.metadata.push(m.offset),
                    Ok(Record::Statistics(s)) => summary.message_count = Some(s.message_count),
                    Ok(record) => summary.items.extend(owned(record)),
                    Err(_) => break,
                }
            }
            pos += PREFIX + length;
        }
        Ok(Some(summary))
    }
}

/// The body length of a chunk whose header starts with `head` (its fixed fields, the compression
/// name, the compressed size), if the header is plausible: a known compression, an uncompressed
/// size within `inflate`.
fn plausible_chunk(head: &[u8], inflate: u64) -> Option<u64> {
    let u64_at = |at: usize| Some(u64::from_le_bytes(head.get(at..at + 8)?.try_into().ok()?));
    let uncompressed = u64_at(16)?;
    let name_len = u32::from_le_bytes(head.get(28..32)?.try_into().ok()?) as usize;
    let name = head.get(CHUNK_FIXED..CHUNK_FIXED + name_len)?;
    if !matches!(name, b"" | b"zstd" | b"lz4") || uncompressed > inflate {
        return None;
    }
    let compressed = u64_at(CHUNK_FIXED + name_len)?;
    (CHUNK_FIXED as u64 + name_len as u64 + 8).checked_add(compressed)
}

/// Write a chunk index's uncompressed and compressed sizes into a chunk header.
fn set_sizes(head: &mut [u8], (uncompressed, compressed): (u64, u64)) {
    if let Some(field) = head.get_mut(16..24) {
        field.copy_from_slice(&uncompressed.to_le_bytes());
    }
    let name_len = head
        .get(28..32)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map(u32::from_le_bytes)
        .and_then(|n| usize::try_from(n).ok());
    let at = name_len.and_then(|n| n.checked_add(CHUNK_FIXED));
    if let Some(field) = at.and_then(|at| head.get_mut(at..at.checked_add(8)?)) {
        field.copy_from_slice(&compressed.to_le_bytes());
    }
}

/// The records of a chunk (its body), decompressed and CRC-checked, all or none.
fn chunk_items(body: &[u8], inflate: u64) -> std::result::Result<Vec<Item>, String> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut prefix = vec![op::CHUNK];
    prefix.extend_from_slice(&(body.len() as u64).to_le_bytes());
    let mut input = prefix.as_slice().chain(body);
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(usize::try_from(inflate).unwrap_or(usize::MAX));
    let mut reader = LinearReader::new_with_options(options);
    let mut items = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(n) => {
                let buf = reader.insert(n);
                let got = input.read(buf).map_err(|e| e.to_string())?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => items.extend(item(opcode, data)?),
        }
    }
    Ok(items)
}

/// A record we use, parsed once its inner lengths are checked.
fn item(opcode: u8, body: &[u8]) -> std::result::Result<Option<Item>, String> {
    if !matches!(
        opcode,
        op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA
    ) {
        return Ok(None);
    }
    check_lengths(opcode, body)?;
    let record = mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
    Ok(owned(record))
}

fn owned(record: Record<'_>) -> Option<Item> {
    Some(match record {
        Record::Schema { header, data } => Item::Schema {
            id: header.id,
            name: header.name,
            encoding: header.encoding,
            data: data.into_owned(),
        },
        Record::Channel(c) => Item::Channel {
            id: c.id,
            schema_id: c.schema_id,
            topic: c.topic,
            message_encoding: c.message_encoding,
        },
        Record::Message { header, data } => Item::Message {
            channel_id: header.channel_id,
            log_time: header.log_time,
            data: data.into_owned(),
        },
        Record::Metadata(m) => Item::Metadata {
            name: m.name,
            entries: m.metadata,
        },
        _ => return None,
    })
}

/// Walk a record's fields as the MCAP parser will, checking each length prefix against the
/// bytes left: the parser reserves a string's length before reading it, so a flipped length
/// would otherwise allocate up to 4 GiB.
fn check_lengths(opcode: u8, body: &[u8]) -> std::result::Result<(), String> {
    let mut f = Fields(body);
    match opcode {
        op::SCHEMA => {
            f.skip(2)?;
            f.string()?;
            f.string()?;
            f.string()
        }
        op::CHANNEL => {
            f.skip(4)?;
            f.string()?;
            f.string()?;
            f.string_map()
        }
        op::METADATA => {
            f.string()?;
            f.string_map()
        }
        op::CHUNK_INDEX => {
            f.skip(32)?;
            f.fixed_map(2 + 8)?;
            f.skip(8)?;
            f.string()
        }
        op::METADATA_INDEX => {
            f.skip(16)?;
            f.string()
        }
        op::HEADER => {
            f.string()?;
            f.string()
        }
        op::ATTACHMENT => {
            f.skip(16)?;
            f.string()?;
            f.string()?;
            let n =
                f.0.get(..8)
                    .and_then(|b| b.try_into().ok())
                    .map(u64::from_le_bytes);
            f.skip(8)?;
            f.skip(usize::try_from(n.unwrap_or(u64::MAX)).unwrap_or(usize::MAX))?;
            f.skip(4)
        }
        op::ATTACHMENT_INDEX => {
            f.skip(40)?;
            f.string()?;
            f.string()
        }
        op::STATISTICS => {
            f.skip(8 + 2 + 4 * 4 + 8 + 8)?;
            f.fixed_map(2 + 8)
        }
        _ => Ok(()),
    }
}

/// The unread rest of a record's body.
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn skip(&mut self, n: usize) -> std::result::Result<(), String> {
        match self.0.get(n..) {
            Some(rest) => {
                self.0 = rest;
                Ok(())
            }
            None => Err(format!(
                "a field of {n} bytes where the record has {} left",
                self.0.len()
            )),
        }
    }
    fn len(&mut self) -> std::result::Result<usize, String> {
        let n = self
            .0
            .get(..4)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes)
            .ok_or("a length field cut off by the end of the record")?;
        self.skip(4)?;
        Ok(n as usize)
    }
    /// A length-prefixed string (or byte array).
    fn string(&mut self) -> std::result::Result<(), String> {
        let n = self.len()?;
        self.skip(n)
    }
    /// A map of strings: its byte length, then keys and values until that many bytes are read.
    fn string_map(&mut self) -> std::result::Result<(), String> {
        let n = self.len()?;
        let start = self.0.len();
        while start - self.0.len() < n {
            self.string()?;
            self.string()?;
        }
        Ok(())
    }
    /// A map of fixed-size entries.
    fn fixed_map(&mut self, entry: usize) -> std::result::Result<(), String> {
        let n = self.len()?;
        let start = self.0.len();
        while start - self.0.len() < n {
            self.skip(entry)?;
        }
        Ok(())
    }
}
