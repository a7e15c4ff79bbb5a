//! `shearcell run`: one protocol on one rig (the simulated cell in process, or the physical cell
//! over its serial ports) recorded into one log. Opening checks everything before anything moves;
//! running stops the cell on any error and finishes the log whatever happened, so every sample
//! recorded so far stays readable.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{DaqError, Result};
use crate::output::check_output;
use crate::run::executor::{self, Execution};
use crate::run::protocol::{self, Protocol};
use crate::run::rig::Rig;
use crate::serial::config::RigConfig;
use crate::serial::station::{self, SensorTally, SerialRig};
use crate::simulated;
use crate::simulated::record::{self, PhiGeometry, ProtocolSource};
use shearcell_format::writer::LogSummary;
use shearcell_format::{LogWriter, Tap};

/// Which rig a run drives.
#[derive(Debug, Clone, Copy)]
pub enum RigChoice<'a> {
    /// The simulated cell in process, from a scene file.
    Sim {
        /// The scene.
        scene: &'a Path,
    },
    /// The physical cell (or `shearcell simrig`) over serial ports: rig.toml, or one port
    /// carrying every device, or both (the port replaces rig.toml's).
    Serial {
        /// rig.toml.
        config: Option<&'a Path>,
        /// One port for every device.
        port: Option<&'a str>,
    },
}

/// What a dashboard needs to know of a run before it starts.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// The log being written.
    pub out: PathBuf,
    /// Training cycles of the protocol.
    pub cycles: u32,
    /// Shear duration, s.
    pub shear_duration_s: f64,
    /// Φ from the gap, where the sample's geometry is known.
    pub phi: Option<PhiGeometry>,
    /// What the rig warned of when it was connected.
    pub warnings: Vec<String>,
}

/// A run opened and checked, nothing moved yet.
pub struct Session {
    protocol: Protocol,
    rig: Box<dyn Rig>,
    log: LogWriter,
    /// The serial rig's displacement samples, judged after the run.
    sensor: Option<Arc<SensorTally>>,
    /// What the run is.
    pub info: RunInfo,
}

fn read_text(path: &Path) -> Result<String> {
    shearcell_sim::toml_input::read_text(path).map_err(|source| DaqError::Io {
        path: path.display().to_string(),
        source,
    })
}

impl Session {
    /// Check the output, read the protocol, open the rig and the log.
    pub fn open(
        rig: RigChoice<'_>,
        protocol_file: &Path,
        out: &Path,
        force: bool,
    ) -> Result<Session> {
        let inputs: Vec<&Path> = match rig {
            RigChoice::Sim { scene } => vec![protocol_file, scene],
            RigChoice::Serial { config, port } => {
                [Some(protocol_file), config, port.map(Path::new)]
                    .into_iter()
                    .flatten()
                    .collect()
            }
        };
        check_output(out, &inputs, force)?;
        let protocol_text = read_text(protocol_file)?;
        let protocol_name = protocol_file.display().to_string();
        let protocol = protocol::parse(&protocol_text, &protocol_name)?;
        let source = ProtocolSource {
            source: &protocol_name,
            text: &protocol_text,
        };
        let mut info = RunInfo {
            out: out.to_path_buf(),
            cycles: protocol.spec.training.cycles,
            shear_duration_s: protocol.spec.shear.duration_s,
            phi: None,
            warnings: Vec::new(),
        };
        let (rig, log, sensor): (Box<dyn Rig>, _, _) = match rig {
            RigChoice::Sim { scene: scene_file } => {
                let scene_name = scene_file.display().to_string();
                let scene_text = read_text(scene_file)?;
                let cell = simulated::cell::parse(&scene_text, &scene_name)?;
                if let Some(scene) = cell.scene() {
                    if cell.fidelity() == simulated::Fidelity::Dem {
                        simulated::check_protocol_fits(scene, &protocol, &protocol_name)?;
                    }
                    info.phi = Some(record::phi_geometry(scene));
                }
                // The rig first: a protocol it refuses must leave `out` as it was (a file that
                // --force would replace stays whole; no stub blocks the retry).
                let rig = simulated::for_cell(
                    cell.clone(),
                    protocol.spec.sampling,
                    Some(protocol.spec.training.control),
                )?;
                let log =
                    record::create_cell_log(out, &cell, &scene_name, &scene_text, Some(&source))?;
                (rig, log, None)
            }
            RigChoice::Serial { config, port } => {
                let (mut config, config_text) = match config {
                    Some(path) => (RigConfig::load(path)?, read_text(path)?),
                    None => match port {
                        Some(port) => (RigConfig::on_port(port), String::new()),
                        None => {
                            return Err(DaqError::invalid(
                                "<command line>",
                                "--rig serial",
                                "needs --config rig.toml or --port PATH",
                            ))
                        }
                    },
                };
                if let Some(port) = port {
                    config.link.port = Some(port.to_string());
                    config.link.ports.clear();
                }
                info.phi = config.sample.map(|s| s.phi_geometry());
                let rig = SerialRig::connect(config.clone(), &protocol, &protocol_name)?;
                info.warnings = rig.warnings().to_vec();
                let sensor = Some(rig.sensor_tally());
                let log = station::create_cell_log(out, &config, &config_text, &source)?;
                (Box::new(rig), log, sensor)
            }
        };
        Ok(Session {
            protocol,
            rig,
            log,
            sensor,
            info,
        })
    }

    /// Send everything the log records to `tap` too (the live dashboard).
    pub fn set_tap(&mut self, tap: Tap) {
        self.log.set_tap(tap);
    }

    /// Run the protocol. Whatever ends the run stops the cell, and the log says why; the log is
    /// finished whatever happened.
    pub fn run(mut self) -> Finished {
        let execution = executor::execute_safely(&self.protocol, self.rig.as_mut(), &mut self.log);
        let log = self.log.finish().map_err(DaqError::from);
        Finished {
            execution,
            log,
            link_summary: self.rig.link_summary(),
            sensor: self.sensor,
            out: self.info.out,
        }
    }
}

/// A run that ended, its log finished.
#[derive(Debug)]
pub struct Finished {
    execution: Result<Execution>,
    log: Result<LogSummary>,
    /// The serial link's counters (frames, drops), for the serial rig.
    pub link_summary: Option<String>,
    sensor: Option<Arc<SensorTally>>,
    out: PathBuf,
}

/// A run that succeeded.
#[derive(Debug)]
pub struct Report {
    /// What to warn the user of (a few samples out of the sensor's range).
    pub warnings: Vec<String>,
    /// The run in one line.
    pub line: String,
}

impl Finished {
    /// The run's verdict: its own error first, then the log's; a sensor mostly out of range
    /// fails the run (its log whole); a few are a warning.
    pub fn report(self) -> Result<Report> {
        let run = self.execution?;
        let summary = self.log?;
        let warnings = match self.sensor {
            Some(s) => s.verdict()?.into_iter().collect(),
            None => Vec::new(),
        };
        Ok(Report {
            warnings,
            line: format!(
                "{}: {} phases, {} pressure steps ({} unsettled), shear from L_y(0) = {:.6} m, {:.3} s of rig time; {} messages",
                self.out.display(),
                run.phases,
                run.steps,
                run.unsettled_steps,
                run.shear_gap_m,
                run.end_t_s,
                summary.messages
            ),
        })
    }
}
