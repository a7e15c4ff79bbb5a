//! Recorded runs from their logs: a log streamed record by record into a [`RunBuilder`]
//! (bounded memory, whatever the recording's length), and the logs under a folder (a
//! campaign's, a day's recordings).

use std::path::{Path, PathBuf};

use shearcell_format::{LogError, LogFileReader, ReadEvent};

use crate::error::AnalysisError;
use crate::run::{RecordedRun, RunBuilder};

/// Why a run could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The log does not hold what the analysis needs.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

/// A loaded run, and why its log ends early if it does.
#[derive(Debug)]
pub struct Loaded {
    /// The run.
    pub run: RecordedRun,
    /// Why the log ends early (a truncated recording is analysed as far as it goes).
    pub truncated: Option<String>,
}

/// Stream the log at `path` into a run; `window_s` overrides its protocol's averaging window.
pub fn load_run(path: &Path, window_s: Option<[f64; 2]>) -> Result<Loaded, LoadError> {
    let mut builder = RunBuilder::new(&path.display().to_string(), window_s);
    let mut reader = LogFileReader::open(path)?;
    let truncated = loop {
        match reader.next_record()? {
            ReadEvent::Metadata { name, entries } => builder.metadata(&name, &entries)?,
            ReadEvent::Message(m) => builder.message(&m.topic, &m.data)?,
            ReadEvent::Done { truncated } => break truncated,
            ReadEvent::Channel(_) | ReadEvent::Read { .. } => {}
        }
    };
    Ok(Loaded {
        run: builder.finish()?,
        truncated,
    })
}

/// The logs named: files as given, folders searched (recursively) for `*.mcap`, sorted.
pub fn find_logs(paths: &[PathBuf]) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut stack = vec![p.clone()];
            while let Some(dir) = stack.pop() {
                for entry in std::fs::read_dir(&dir)? {
                    let path = entry?.path();
                    if path.is_dir() {
                        stack.push(path);
                    } else if path.extension().is_some_and(|e| e == "mcap") {
                        out.push(path);
                    }
                }
            }
        } else {
            out.push(p.clone());
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}
