//! The one error type of the study crate. The accuracy study reads nothing the user wrote but
//! the output folder it is given (its scene and protocol are embedded); the convergence study
//! reads the user's campaign folders. So an output folder that cannot be made, and campaign logs
//! that are not logs or do not hold what the study needs, are bad input (exit status 2 of
//! `shearcell study`); every other variant is a failure while running (exit status 1). A run that goes unstable is not an error: it is a result of the
//! study ([`crate::accuracy::Measured::refused`]).

use std::path::PathBuf;

use shearcell_analysis::LoadError;
use shearcell_daq::DaqError;
use shearcell_sim::SimError;

/// What can go wrong running a study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The output folder named on the command line cannot be made (it is a file, or under one,
    /// or not writable).
    #[error("{path}: cannot make the output folder", path = path.display())]
    OutputFolder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file of the study (a run's summary, a table) could not be written.
    #[error("{path}: cannot write", path = path.display())]
    Write {
        /// Which file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An embedded base (study/base-scene.toml, campaigns/demo/protocol.toml) does not parse.
    #[error("embedded {file}: {field}: {message}")]
    Base {
        /// Which base file.
        file: &'static str,
        /// Dotted path of the offending field.
        field: String,
        /// What was wrong.
        message: String,
    },
    /// A summary (a run's, the study's) could not be written as JSON.
    #[error("{path}: cannot be written as JSON", path = path.display())]
    Json {
        /// The file it was for.
        path: PathBuf,
        /// What the serialiser said.
        source: serde_json::Error,
    },
    /// A run's protocol, log or rig failed (other than by the run going unstable).
    #[error("{run}")]
    Daq {
        /// The run's id.
        run: String,
        /// What the DAQ said.
        source: Box<DaqError>,
    },
    /// A finished run's log could not be read back and analysed.
    #[error("{path}: cannot be analysed", path = path.display())]
    Load {
        /// The log.
        path: PathBuf,
        /// What the reader or the analysis said.
        source: Box<LoadError>,
    },
    /// The head-on collision (the restitution at a dt) could not be built or stepped.
    #[error("head-on collision at dt = {dt_fraction} t_c")]
    Collision {
        /// dt as a fraction of the collision time.
        dt_fraction: f64,
        /// What the engine said.
        source: Box<SimError>,
    },
    /// A scene of the effect-cost table could not be built, settled or stepped.
    #[error("effect costs on the {scene} scene")]
    Effects {
        /// Which scene.
        scene: String,
        /// What the engine said.
        source: Box<SimError>,
    },
    /// The disks of the head-on collision were still together after 5 time units.
    #[error("head-on collision at dt = {dt_fraction} t_c: the disks never separated")]
    NeverSeparated {
        /// dt as a fraction of the collision time.
        dt_fraction: f64,
    },
    /// A setting's run is missing from the results (a bug of the study).
    #[error("{run}: not run")]
    NotRun {
        /// The run's id.
        run: String,
    },
    /// A campaign folder named on the command line (the convergence study's input) could not
    /// be read.
    #[error("{path}: cannot be read as a campaign's runs", path = path.display())]
    Campaign {
        /// The folder or the log in it.
        path: PathBuf,
        /// What the reader or the analysis said.
        source: Box<LoadError>,
    },
    /// The runs read do not give what a study computes from them (e.g. a convergence
    /// campaign of two μ).
    #[error("{what}")]
    Analysis {
        /// What was being computed.
        what: String,
        /// What the analysis said.
        source: shearcell_analysis::AnalysisError,
    },
    /// A plot could not be drawn or written.
    #[error("plot {name}: {message}")]
    Plot {
        /// The plot's file name, without extension.
        name: &'static str,
        /// What the plotting said.
        message: String,
    },
}

impl StudyError {
    /// Whether the error is the user's input (exit status 2) rather than a failure while
    /// running (exit status 1): an output folder that cannot be made, and, for a study of the
    /// user's campaign folders, logs that are not logs or lack what the study needs.
    pub fn is_bad_input(&self) -> bool {
        match self {
            StudyError::OutputFolder { .. } | StudyError::Analysis { .. } => true,
            StudyError::Campaign { source, .. } => source.is_bad_input(),
            _ => false,
        }
    }
}

/// Result alias of the study crate.
pub type Result<T> = std::result::Result<T, StudyError>;
