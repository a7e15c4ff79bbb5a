//! A recorded run as a time-ordered list of records on the rig's clock, for playback.

use shearcell_daq::log::Log;
use shearcell_daq::schema::{
    DisplacementBatch, Pressure, ProtocolPhase, RigState, ShearDrive, SimDiagnostics, SimParticles,
    StagePosition, DISPLACEMENT, PRESSURE, PROTOCOL_PHASE, RIG_STATE, SHEAR_DRIVE, SIM_DIAGNOSTICS,
    SIM_PARTICLES, STAGE_POSITION,
};
use shearcell_daq::sim_record::PhiGeometry;
use shearcell_daq::DaqError;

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

fn decode<T: serde::de::DeserializeOwned>(
    source: &str,
    topic: &str,
    data: &[u8],
) -> Result<T, DaqError> {
    serde_json::from_slice(data).map_err(|e| DaqError::Message {
        path: source.to_string(),
        topic: topic.to_string(),
        message: e.to_string(),
    })
}

/// One logged message as a record with its time; None for topics playback does not use.
pub fn decode_record(
    source: &str,
    topic: &str,
    d: &[u8],
) -> Result<Option<(f64, Record)>, DaqError> {
    let r = match topic {
        DISPLACEMENT => Record::Displacement(decode(source, DISPLACEMENT, d)?),
        STAGE_POSITION => Record::Gap(decode(source, STAGE_POSITION, d)?),
        PRESSURE => Record::Pressure(decode(source, PRESSURE, d)?),
        PROTOCOL_PHASE => Record::Phase(decode(source, PROTOCOL_PHASE, d)?),
        RIG_STATE => Record::Rig(decode(source, RIG_STATE, d)?),
        SHEAR_DRIVE => Record::Drive(decode(source, SHEAR_DRIVE, d)?),
        SIM_PARTICLES => Record::Particles(decode(source, SIM_PARTICLES, d)?),
        SIM_DIAGNOSTICS => Record::Diagnostics(decode(source, SIM_DIAGNOSTICS, d)?),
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
    pub fn from_log(log: &Log, source: &str) -> Result<Timeline, DaqError> {
        let mut records = Vec::with_capacity(log.messages.len());
        for m in &log.messages {
            records.extend(decode_record(source, &m.topic, &m.data)?);
        }
        // Stable: records of one instant keep the order they were written in.
        records.sort_by(|a, b| a.0.total_cmp(&b.0));
        let end_s = records.last().map_or(0.0, |r| r.0);
        let protocol: Option<toml::Table> = log
            .metadata("protocol")
            .and_then(|m| m.get("text"))
            .and_then(|t| t.parse().ok());
        let get = |table: &str, key: &str| {
            protocol
                .as_ref()
                .and_then(|p| p.get(table))
                .and_then(|t| t.get(key))
                .cloned()
        };
        let sample = |key: &str| -> Option<f64> {
            log.metadata("sample")
                .and_then(|m| m.get(key))
                .and_then(|v| v.parse().ok())
        };
        let phi = match (
            sample("grain_area_m2"),
            sample("free_width_m"),
            sample("gap_offset_m"),
        ) {
            (Some(grain_area_m2), Some(free_width_m), Some(gap_offset_m)) => Some(PhiGeometry {
                grain_area_m2,
                free_width_m,
                gap_offset_m,
            }),
            _ => None,
        };
        Ok(Timeline {
            source: source.to_string(),
            records,
            end_s,
            cycles: get("training", "cycles")
                .and_then(|v| v.as_integer())
                .and_then(|v| u32::try_from(v).ok()),
            shear_duration_s: get("shear", "duration_s")
                .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))),
            phi,
            truncated: log.truncated.clone(),
        })
    }

    /// Times of the protocol's phase starts, with their phase and cycle.
    pub fn phase_starts(&self) -> Vec<(f64, String, u32)> {
        self.records
            .iter()
            .filter_map(|(t, r)| match r {
                Record::Phase(e) if e.event == "start" => Some((*t, e.phase.clone(), e.cycle)),
                _ => None,
            })
            .collect()
    }
}
