//! A protocol run on the DEM rig and recorded into a log, built one way for every runner that
//! records simulations programmatically: a campaign's trainings and measurements, `bench
//! campaign` and the accuracy study. The rig comes first (a protocol it refuses leaves no log
//! behind), then the log at its `.partial`, with the scene and the protocol *as run* (the specs
//! written back as TOML, so that a campaign's seed, μ, cycles, rate and P_w are the ones
//! recorded); the log moves into place only when the caller commits it.
//!
//! `shearcell run --rig sim` builds its run from the files the user named instead (their texts
//! are recorded as they are, and the cell may be the kinematic or analytic rig too), through the
//! same [`super::record`] functions.

use std::ops::Range;
use std::path::Path;

use shearcell_format::writer::LogSummary;
use shearcell_format::LogWriter;
use shearcell_sim::{Scene, Snapshot};

use super::dem::{DemRig, RigCheckpoint};
use super::record::{create_run_log, ProtocolSource};
use crate::error::{DaqError, Result};
use crate::output;
use crate::run::executor::{execute_phases, Execution};
use crate::run::protocol::Protocol;

/// Where the rig's run starts.
pub enum RigStart {
    /// The scene as built.
    Fresh,
    /// A snapshot of an earlier run (a measurement branching from a training).
    Snapshot(Snapshot),
    /// A checkpoint between two phases (a training resumed): the rig goes on as if never
    /// stopped.
    Checkpoint(RigCheckpoint),
}

/// The rig `scene` runs `protocol` on, from `start`, with the protocol's sampling and training
/// control.
pub fn rig_for(scene: Scene, protocol: &Protocol, start: RigStart) -> Result<DemRig> {
    let (sampling, control) = (protocol.spec.sampling, protocol.spec.training.control);
    match start {
        RigStart::Fresh => DemRig::for_protocol(scene, protocol),
        RigStart::Snapshot(snapshot) => DemRig::resume(scene, snapshot, sampling, control),
        RigStart::Checkpoint(k) => DemRig::continue_from(scene, k, sampling, control),
    }
}

/// A protocol on the DEM rig and the log it is recorded into.
pub struct Recording {
    /// The protocol as run.
    pub protocol: Protocol,
    /// The rig.
    pub rig: DemRig,
    /// The log, at the `.partial` of the path it was created for until the caller commits it.
    pub log: LogWriter,
}

impl Recording {
    /// The rig of `scene` from `start`, then the log of `path` (at its `.partial`): the run,
    /// sample, scene and protocol records (the specs as run, written back as TOML; the protocol
    /// named `protocol_source`), then whatever `records` adds, flushed, so that a run killed in
    /// its first second still leaves a log naming itself.
    pub fn create(
        path: &Path,
        scene: Scene,
        protocol: Protocol,
        protocol_source: &str,
        start: RigStart,
        records: impl FnOnce(&mut LogWriter) -> Result<()>,
    ) -> Result<Recording> {
        // A spec that cannot be written back as TOML is an error: the log would not say what ran.
        let as_toml = |record: &str, text: std::result::Result<String, toml::ser::Error>| {
            text.map_err(|e| DaqError::Message {
                path: path.display().to_string(),
                topic: format!("the {record} metadata record"),
                message: format!("the {record} as run cannot be written as TOML: {e}"),
            })
        };
        let scene_text = as_toml("scene", toml::to_string(&scene.spec))?;
        let protocol_text = as_toml("protocol", toml::to_string(&protocol.spec))?;
        let rig = rig_for(scene, &protocol, start)?;
        let mut log = create_run_log(
            &output::partial(path),
            rig.scene(),
            &scene_text,
            Some(&ProtocolSource {
                source: protocol_source,
                text: &protocol_text,
            }),
        )?;
        records(&mut log)?;
        log.flush()?;
        Ok(Recording { protocol, rig, log })
    }

    /// Go on recording into `log`, the `.partial` log that a training's checkpoint continues, on
    /// the rig restored from that checkpoint.
    pub fn continued(
        log: LogWriter,
        scene: Scene,
        protocol: Protocol,
        checkpoint: RigCheckpoint,
    ) -> Result<Recording> {
        let rig = rig_for(scene, &protocol, RigStart::Checkpoint(checkpoint))?;
        Ok(Recording { protocol, rig, log })
    }

    /// Run the phases `phases` (indices into the protocol's plan), adding to `run`.
    pub fn execute(&mut self, phases: Range<usize>, run: &mut Execution) -> Result<()> {
        let plan = &self.protocol.plan[phases];
        execute_phases(&self.protocol, plan, &mut self.rig, &mut self.log, run)
    }

    /// Finish the log where it is (its `.partial`): what was recorded stays readable, whatever
    /// ended the run.
    pub fn finish(self) -> Result<LogSummary> {
        self.log.finish().map_err(DaqError::from)
    }

    /// Leave the log unfinished, as a killed run leaves it (what a training stopped after its
    /// checkpoint does, for the resume's test).
    pub fn abandon(self) {
        self.log.abandon();
    }
}
