//! A recorded run as a time-ordered list of records on the rig's clock, for playback.

use shearcell_format::messages::{
    decode, DisplacementBatch, Pressure, ProtocolPhase, RigState, ShearDrive, SimDiagnostics,
    SimParticles, StagePosition, DISPLACEMENT, PRESSURE, PROTOCOL_PHASE, RIG_STATE, SHEAR_DRIVE,
    SIM_DIAGNOSTICS, SIM_PARTICLES, STAGE_POSITION,
};
use shearcell_format::metadata::{SampleMeta, PROTOCOL};
use shearcell_format::protocol::parse_spec;
use shearcell_format::{Log, PhaseEvent, PhiGeometry};

use crate::error::Result;

/// One record of the run.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// A batch of displacement samples.
    Displacement(DisplacementBatch),
    /// The gap.
    Gap(StagePosition),
    /// The gauge.
    Pressure(Pressure),
    /// A protocol event.
    Phase(ProtocolPhase),
    /// Clamps.
    Rig(RigState),
    /// Shear drive speed.
    Drive(ShearDrive),
    /// A picture of the packing.
    Particles(SimParticles),
    /// Engine diagnostics.
    Diagnostics(SimDiagnostics),
}

/// A run ready to play.
#[derive(Debug, Clone, Default)]
pub struct Timeline {
    /// The file.
    pub source: String,
    /// (t_s, record), in time order.
    pub records: Vec<(f64, Record)>,
    /// The last record's time, s.
    pub end_s: f64,
    /// Training cycles of its protocol.
    pub cycles: Option<u32>,
    /// Shear duration of its protocol, s.
    pub shear_duration_s: Option<f64>,
    /// Φ from the gap, when the sample metadata allow it.
    pub phi: Option<PhiGeometry>,
    /// Why the log ends early, if it does (a truncated file, or one still being written).
    pub truncated: Option<String>,
}

/// One logged message as a record with its time; None for topics playback does not use.
pub fn decode_record(source: &str, topic: &str, d: &[u8]) -> Result<Option<(f64, Record)>> {
    let r = match topic {
        DISPLACEMENT => Record::Displacement(decode(source, d)?),
        STAGE_POSITION => Record::Gap(decode(source, d)?),
        PRESSURE => Record::Pressure(decode(source, d)?),
        PROTOCOL_PHASE => Record::Phase(decode(source, d)?),
        RIG_STATE => Record::Rig(decode(source, d)?),
        SHEAR_DRIVE => Record::Drive(decode(source, d)?),
        SIM_PARTICLES => Record::Particles(decode(source, d)?),
        SIM_DIAGNOSTICS => Record::Diagnostics(decode(source, d)?),
        _ => return Ok(None),
    };
    let t = match &r {
        Record::Displacement(b) => b.t_s,
        Record::Gap(g) => g.t_s,
        Record::Pressure(p) => p.t_s,
        Record::Phase(e) => e.t_s,
        Record::Rig(s) => s.t_s,
        Record::Drive(s) => s.t_s,
        Record::Particles(p) => p.t_s,
        Record::Diagnostics(d) => d.t_s,
    };
    Ok(Some((t, r)))
}

impl Timeline {
    /// The records of `log` (read from `source`), in time order.
    pub fn from_log(log: &Log, source: &str) -> Result<Timeline> {
        let mut records = Vec::with_capacity(log.messages.len());
        for m in &log.messages {
            records.extend(decode_record(source, &m.topic, &m.data)?);
        }
        // Stable: records of one instant keep the order they were written in.
        records.sort_by(|a, b| a.0.total_cmp(&b.0));
        let end_s = records.last().map_or(0.0, |r| r.0);
        // What playback shows of the protocol and the sample, where the records give it: a
        // record that does not read costs its fields, not the replay.
        let protocol = log
            .metadata(PROTOCOL)
            .and_then(|m| m.get("text"))
            .and_then(|t| parse_spec(t).ok());
        let phi = log
            .record::<SampleMeta>()
            .and_then(|r| r.ok())
            .and_then(|s| s.phi_geometry());
        Ok(Timeline {
            source: source.to_string(),
            records,
            end_s,
            cycles: protocol.as_ref().map(|p| p.training.cycles),
            shear_duration_s: protocol.as_ref().map(|p| p.shear.duration_s),
            phi,
            truncated: log.truncated.clone(),
        })
    }

    /// Times of the protocol's phase starts, with their phase and cycle.
    pub fn phase_starts(&self) -> Vec<(f64, String, u32)> {
        self.records
            .iter()
            .filter_map(|(t, r)| match r {
                Record::Phase(e) if e.event == PhaseEvent::Start => {
                    Some((*t, e.phase.to_string(), e.cycle))
                }
                _ => None,
            })
            .collect()
    }
}
