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
    /// The folders named could not be searched for logs.
    #[error("searching for logs: {0}")]
    Search(std::io::Error),
    /// No log under the paths named.
    #[error("no .mcap log under {paths}")]
    NoLogs {
        /// The paths, as named.
        paths: String,
    },
    /// Runs, but nothing in them to analyse.
    #[error("{runs} runs, but neither training cycles nor a shear to analyse")]
    NothingToAnalyse {
        /// How many runs were read.
        runs: usize,
    },
}

impl LoadError {
    /// True when the input is at fault (exit status 2): a log that is not one or lacks what the
    /// analysis needs, no log at all, nothing to analyse. False for a failure while reading.
    pub fn is_bad_input(&self) -> bool {
        match self {
            LoadError::Log(e) => e.is_bad_input(),
            LoadError::Analysis(_)
            | LoadError::NoLogs { .. }
            | LoadError::NothingToAnalyse { .. } => true,
            LoadError::Search(_) => false,
        }
    }
}

/// Recorded runs and their analysis, with the logs that end early.
#[derive(Debug)]
pub struct Analyzed {
    /// The analysis of all the runs together.
    pub analysis: crate::Analysis,
    /// The runs, in the logs' order.
    pub runs: Vec<RecordedRun>,
    /// Each log that ends early, and why (analysed as far as it goes).
    pub truncated: Truncated,
}

/// Each log that ends early, and why (it is read as far as it goes).
pub type Truncated = Vec<(PathBuf, String)>;

/// The runs of every log under `paths` ([`find_logs`]), in order, with the logs that end early;
/// `window_s` overrides each protocol's averaging window. A `runs.csv` named among them (a
/// report's, [`crate::runs_table`]) gives its runs as the report read them (`window_s` does not
/// apply to them: their window means are in the table).
pub fn load_logs(
    paths: &[PathBuf],
    window_s: Option<[f64; 2]>,
) -> Result<(Vec<RecordedRun>, Truncated), LoadError> {
    let logs = find_logs(paths).map_err(LoadError::Search)?;
    if logs.is_empty() {
        return Err(LoadError::NoLogs {
            paths: format!("{paths:?}"),
        });
    }
    let mut runs = Vec::with_capacity(logs.len());
    let mut truncated = Vec::new();
    for log in logs {
        if log.extension().is_some_and(|e| e == "csv") {
            // A report's runs.csv: the runs as the report read them, without their logs.
            let text = std::fs::read_to_string(&log).map_err(|source| {
                LoadError::Log(LogError::Io {
                    path: log.display().to_string(),
                    source,
                })
            })?;
            runs.extend(crate::runs_table::read(&text, &log.display().to_string())?);
            continue;
        }
        let loaded = load_run(&log, window_s)?;
        if let Some(why) = loaded.truncated {
            truncated.push((log, why));
        }
        runs.push(loaded.run);
    }
    Ok((runs, truncated))
}

/// Load every log under `paths` ([`load_logs`]) and analyse them together; `window_s`
/// overrides each protocol's averaging window.
pub fn analyze_logs(paths: &[PathBuf], window_s: Option<[f64; 2]>) -> Result<Analyzed, LoadError> {
    let (runs, truncated) = load_logs(paths, window_s)?;
    let analysis = crate::analyze(&runs);
    if analysis.training.is_empty() && analysis.shear.is_empty() {
        return Err(LoadError::NothingToAnalyse { runs: runs.len() });
    }
    Ok(Analyzed {
        analysis,
        runs,
        truncated,
    })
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
