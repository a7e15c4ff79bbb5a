//! Recorded runs for the analysis: a log streamed record by record into the analysis's
//! [`RunBuilder`] (bounded memory, whatever the recording's length), and the logs under a folder
//! (a campaign's, a day's recordings).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use shearcell_analysis::{AnalysisError, RecordedRun, RunBuilder};
use shearcell_daq::log::{stream_log, Visitor};
use shearcell_daq::DaqError;

/// Why a run could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] DaqError),
    /// The log does not hold what the analysis needs.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

/// Feeds the log's records to the builder; the builder's errors stop the pass.
struct Feed {
    builder: RunBuilder,
    failed: Option<AnalysisError>,
}

impl Feed {
    fn check(&mut self, r: shearcell_analysis::Result<()>) -> shearcell_daq::Result<()> {
        r.map_err(|e| {
            let message = e.to_string();
            self.failed = Some(e);
            DaqError::Invalid {
                file: String::new(),
                field: "analysis".to_string(),
                message,
            }
        })
    }
}

impl Visitor for Feed {
    fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> shearcell_daq::Result<()> {
        let r = self.builder.metadata(name, entries);
        self.check(r)
    }

    fn message(&mut self, topic: &str, _log_time: u64, data: &[u8]) -> shearcell_daq::Result<()> {
        let r = self.builder.message(topic, data);
        self.check(r)
    }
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
    let mut feed = Feed {
        builder: RunBuilder::new(&path.display().to_string(), window_s),
        failed: None,
    };
    let truncated = match stream_log(path, &mut feed) {
        Ok(t) => t,
        Err(e) => return Err(feed.failed.map_or(LoadError::Log(e), LoadError::Analysis)),
    };
    Ok(Loaded {
        run: feed.builder.finish()?,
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
