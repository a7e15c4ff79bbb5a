//! shearcell-analysis: pure math over recorded runs, lab or simulation alike (the paper's
//! Sections II and III.B–C): Φ_n, X_n and C; ⟨δ⟩ and the spectrum of δ; D_n; A and the scaling
//! of A[D_{n+1} − D_n]; power-law fits with uncertainties; the report.
//!
//! Load each run's log with [`runs::load_run`] (it streams the records into a
//! [`run::RunBuilder`], in bounded memory), call
//! [`pipeline::analyze`] on the runs, and write the result with [`report`].

pub mod bootstrap;
pub mod convergence;
pub mod error;
pub mod fit;
pub mod laws;
pub mod lsq;
pub mod pipeline;
#[cfg(feature = "plot")]
pub mod plot;
pub mod report;
pub mod resolution;
pub mod run;
pub mod runs;
pub mod runs_table;
pub mod spectrum;
pub mod stats;
pub mod tradeoff;

pub use error::{AnalysisError, Result};
pub use pipeline::{analyze, Analysis};
pub use run::{RecordedRun, RunBuilder};
pub use runs::{analyze_logs, find_logs, load_logs, load_run, Analyzed, LoadError, Loaded};
