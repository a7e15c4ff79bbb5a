//! Reading a log, whole, truncated or corrupt, as a sans-I/O parser: [`LogParser`] asks for
//! byte ranges ([`ReadEvent::Read`]), is handed them ([`LogParser::fill`]), and gives back the
//! log's records; it never touches a file. [`read_log`], [`stream_log`] and [`salvage`] drive
//! it over a file, [`read_log_bytes`] over bytes in memory.
//!
//! Every length in the file is untrusted: a record's length is checked against the bytes left in
//! the file, and every string, map and byte-array length inside a record against the record,
//! before anything is allocated for it. After a corrupt record the reader scans forward to the
//! next chunk whose CRC holds (resynchronisation), so one bad byte costs one chunk, not the rest
//! of the file.
//!
//! Driving it: create the parser with the file's length, then loop on
//! [`LogParser::next_event`]: answer each `Read { offset, len }` with exactly `len` bytes at
//! `offset` ([`LogParser::fill`], or [`LogParser::fail`] with the I/O error), take each record,
//! stop at `Done`. Memory stays bounded by the largest chunk: records are handed out a chunk at
//! a time. The reading algorithm is written top to bottom as `async` functions that await their
//! reads; the parser polls it by hand, with no runtime and no threads.

mod core;
mod file;

use std::cell::RefCell;
use std::collections::{BTreeMap, VecDeque};
use std::future::Future;
use std::pin::Pin;
use std::rc::Rc;
use std::task::{Context, Poll, Waker};

pub use file::{read_log, read_log_bytes, recover, salvage, stream_log, LogFileReader, Visitor};

use crate::error::{LogError, Result};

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
    /// The typed metadata record `R`, if the log has it.
    pub fn record<R: crate::metadata::MetadataRecord>(
        &self,
    ) -> Option<std::result::Result<R, crate::MetadataError>> {
        self.metadata(R::NAME).map(R::from_entries)
    }
}

/// A stretch of the file that could not be read, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    /// First byte skipped.
    pub start: u64,
    /// One past the last byte skipped.
    pub end: u64,
    /// What was wrong at `start`.
    pub why: String,
}

/// What [`salvage`] read of a damaged log.
#[derive(Debug, Clone, Default)]
pub struct Salvage {
    /// Everything readable, messages in file order.
    pub log: Log,
    /// How many messages the file says it holds (its summary statistics), if readable.
    pub claimed: Option<u64>,
    /// The byte ranges of the data section that were unreadable.
    pub skipped: Vec<Skipped>,
}

/// What a [`LogParser`] needs or found next.
#[derive(Debug, Clone, PartialEq)]
pub enum ReadEvent {
    /// Hand over `len` bytes at `offset` ([`LogParser::fill`]); the parser has checked that the
    /// file holds them.
    Read {
        /// Where.
        offset: u64,
        /// How many.
        len: usize,
    },
    /// A channel, before its first message.
    Channel(ChannelInfo),
    /// A metadata record.
    Metadata {
        /// Its name.
        name: String,
        /// Its entries.
        entries: BTreeMap<String, String>,
    },
    /// A message, in file order.
    Message(LogMessage),
    /// The pass is over; why the file is incomplete, if it is (read as far as it is readable).
    Done {
        /// Why the file ends early or what was skipped, as [`Log::truncated`].
        truncated: Option<String>,
    },
}

/// The state shared by the parser and its reading algorithm.
#[derive(Default)]
struct Exchange {
    /// The read the algorithm waits for.
    request: Option<(u64, usize)>,
    /// Its answer.
    answer: Option<std::io::Result<Vec<u8>>>,
    /// Records found and not yet handed out.
    found: VecDeque<ReadEvent>,
}

/// The algorithm's side of the exchange: reads that wait for their answer, records handed out.
#[derive(Clone)]
struct Source(Rc<RefCell<Exchange>>);

impl Source {
    /// Fill `buf` from `pos`; the caller has checked that the file holds it.
    async fn read_at(&self, pos: u64, buf: &mut [u8]) -> std::io::Result<()> {
        self.0.borrow_mut().request = Some((pos, buf.len()));
        let data = std::future::poll_fn(|_| match self.0.borrow_mut().answer.take() {
            Some(answer) => Poll::Ready(answer),
            None => Poll::Pending,
        })
        .await?;
        if data.len() != buf.len() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                format!("{} bytes asked for, {} given", buf.len(), data.len()),
            ));
        }
        buf.copy_from_slice(&data);
        Ok(())
    }

    fn emit(&self, event: ReadEvent) {
        self.0.borrow_mut().found.push_back(event);
    }

    /// Wait until every record found has been handed out (memory bounded by one chunk).
    async fn handed_out(&self) {
        std::future::poll_fn(|_| {
            if self.0.borrow().found.is_empty() {
                Poll::Ready(())
            } else {
                Poll::Pending
            }
        })
        .await;
    }
}

type Task<T> = Pin<Box<dyn Future<Output = Result<T>>>>;

/// The machinery both parsers share: poll the algorithm until it asks for bytes, finds records
/// or ends.
struct Driver<T> {
    name: String,
    exchange: Source,
    task: Option<Task<T>>,
    asked: Option<(u64, usize)>,
    outcome: Option<Result<T>>,
}

/// What the driver has next.
enum Step<T> {
    Event(ReadEvent),
    Finished(Result<T>),
}

impl<T> Driver<T> {
    fn new(name: &str, task: impl FnOnce(Source) -> Task<T>) -> Driver<T> {
        let exchange = Source(Rc::new(RefCell::new(Exchange::default())));
        Driver {
            name: name.to_string(),
            task: Some(task(exchange.clone())),
            exchange,
            asked: None,
            outcome: None,
        }
    }

    fn step(&mut self) -> Step<T> {
        loop {
            if let Some(event) = self.exchange.0.borrow_mut().found.pop_front() {
                return Step::Event(event);
            }
            if let Some((offset, len)) = self.asked {
                return Step::Event(ReadEvent::Read { offset, len });
            }
            if let Some(outcome) = self.outcome.take() {
                return Step::Finished(outcome);
            }
            let Some(task) = self.task.as_mut() else {
                return Step::Finished(Err(self.misuse("the pass is already over")));
            };
            let mut cx = Context::from_waker(Waker::noop());
            // The MCAP parser is third-party code reading untrusted bytes: should it panic
            // despite the length checks, that becomes an error naming the file, not a crashed
            // station.
            let polled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                task.as_mut().poll(&mut cx)
            }));
            match polled {
                Ok(Poll::Ready(outcome)) => {
                    self.task = None;
                    self.outcome = Some(outcome);
                }
                Ok(Poll::Pending) => {
                    let request = self.exchange.0.borrow_mut().request.take();
                    match request {
                        Some(request) => self.asked = Some(request),
                        None if self.exchange.0.borrow().found.is_empty() => {
                            self.task = None;
                            return Step::Finished(Err(self.misuse("the reader stalled")));
                        }
                        None => {}
                    }
                }
                Err(_) => {
                    self.task = None;
                    self.outcome = Some(Err(LogError::NotALog {
                        path: self.name.clone(),
                        message: "the MCAP parser failed on corrupt data".to_string(),
                    }));
                }
            }
        }
    }

    fn answer(&mut self, answer: std::io::Result<Vec<u8>>) -> Result<()> {
        if self.asked.take().is_none() {
            return Err(self.misuse("bytes handed over that were not asked for"));
        }
        self.exchange.0.borrow_mut().answer = Some(answer);
        Ok(())
    }

    fn misuse(&self, message: &str) -> LogError {
        LogError::Parser {
            path: self.name.clone(),
            message: message.to_string(),
        }
    }
}

/// The linear pass over a log, sans I/O: records in file order, the summary's channels for
/// messages after a lost chunk, every corrupt stretch skipped and reported (see the module's
/// documentation for how to drive it).
pub struct LogParser(Driver<Option<String>>);

impl LogParser {
    /// A parser of a log of `file_len` bytes; `name` names it in errors and reports.
    pub fn new(name: &str, file_len: u64) -> LogParser {
        let owned = name.to_string();
        LogParser(Driver::new(name, move |source| {
            Box::pin(core::stream(core::Core::new(source, file_len, owned)))
        }))
    }

    /// What the parser needs or found next. A log without the MCAP magic is refused
    /// ([`LogError::NotALog`]); every other fault of the file is reported in `Done`. After
    /// `Done`, an error.
    pub fn next_event(&mut self) -> Result<ReadEvent> {
        match self.0.step() {
            Step::Event(event) => Ok(event),
            Step::Finished(outcome) => outcome.map(|truncated| ReadEvent::Done { truncated }),
        }
    }

    /// The bytes of the last [`ReadEvent::Read`].
    pub fn fill(&mut self, bytes: Vec<u8>) -> Result<()> {
        self.0.answer(Ok(bytes))
    }

    /// The last [`ReadEvent::Read`] failed: the pass reports it and ends there.
    pub fn fail(&mut self, error: std::io::Error) -> Result<()> {
        self.0.answer(Err(error))
    }
}

/// What a [`SalvageParser`] needs or found.
#[derive(Debug, Clone)]
pub enum SalvageEvent {
    /// Hand over `len` bytes at `offset` ([`SalvageParser::fill`]).
    Read {
        /// Where.
        offset: u64,
        /// How many.
        len: usize,
    },
    /// Everything recoverable.
    Done(Box<Salvage>),
}

/// Everything recoverable of a damaged log, sans I/O ([`salvage`] drives it over a file): the
/// chunks the chunk index points to and every chunk a forward scan finds, each taken only if its
/// CRC holds; schemas and channels wherever found, metadata from the data section and the
/// metadata index.
pub struct SalvageParser(Driver<Salvage>);

impl SalvageParser {
    /// A parser of a log of `file_len` bytes; `name` names it in errors and reports.
    pub fn new(name: &str, file_len: u64) -> SalvageParser {
        let owned = name.to_string();
        SalvageParser(Driver::new(name, move |source| {
            Box::pin(core::salvage(core::Core::new(source, file_len, owned)))
        }))
    }

    /// What the parser needs next, or what it saved. A file where nothing at all is readable
    /// is refused as [`LogError::NotALog`].
    pub fn next_event(&mut self) -> Result<SalvageEvent> {
        match self.0.step() {
            Step::Event(ReadEvent::Read { offset, len }) => Ok(SalvageEvent::Read { offset, len }),
            Step::Event(_) => Err(self.0.misuse("a record outside the salvage")),
            Step::Finished(outcome) => outcome.map(|s| SalvageEvent::Done(Box::new(s))),
        }
    }

    /// The bytes of the last [`SalvageEvent::Read`].
    pub fn fill(&mut self, bytes: Vec<u8>) -> Result<()> {
        self.0.answer(Ok(bytes))
    }

    /// The last [`SalvageEvent::Read`] failed.
    pub fn fail(&mut self, error: std::io::Error) -> Result<()> {
        self.0.answer(Err(error))
    }
}
