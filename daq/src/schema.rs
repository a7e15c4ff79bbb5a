//! The log's topics and their messages (the contract between daq, replay and analysis; see
//! docs/log-format.md). Messages are JSON (MCAP message encoding `json`, schemas in JSON Schema),
//! which Foxglove and the python `mcap` package decode without generated code. Every message
//! carries the device time `t_s`, seconds since run start, and SI units in its field names.

use serde::{Deserialize, Serialize};

/// Capacitive sensor: a batch of consecutive samples of the shear boundary's displacement.
pub const DISPLACEMENT: &str = "/sensor/displacement";
/// Compression boundary position.
pub const STAGE_POSITION: &str = "/stage/position";
/// Force on the compression boundary per unit length.
pub const PRESSURE: &str = "/sensor/pressure";
/// Shear boundary speed.
pub const SHEAR_DRIVE: &str = "/shear/drive";
/// Protocol phase transitions.
pub const PROTOCOL_PHASE: &str = "/protocol/phase";
/// Rig state: clamps, interlocks, faults, counters.
pub const RIG_STATE: &str = "/rig/state";
/// Simulated rig diagnostics.
pub const SIM_DIAGNOSTICS: &str = "/sim/diagnostics";
/// Simulated rig: every particle, for pictures of the packing (on request).
pub const SIM_PARTICLES: &str = "/sim/particles";

/// `/shear/drive`: the shear boundary's commanded speed, on change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShearDrive {
    /// Device time, s.
    pub t_s: f64,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
}

/// `/rig/state`: clamps, the interlock that tripped (if any) and the link's fault counters, on
/// change. The counters are cumulative since the run started (the simulated rig in process has
/// no link: they stay 0).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RigState {
    /// Device time, s.
    pub t_s: f64,
    /// Whether the compression boundary is clamped.
    pub compression_clamped: bool,
    /// The interlock that stopped motion ("" while none has).
    #[serde(default)]
    pub interlock: String,
    /// Frames that failed their CRC.
    #[serde(default)]
    pub crc_errors: u64,
    /// Frames missing by their sequence numbers.
    #[serde(default)]
    pub sequence_gaps: u64,
    /// Times the decoder lost and found the frame boundaries again.
    #[serde(default)]
    pub resyncs: u64,
    /// Times a lost port was opened again.
    #[serde(default)]
    pub reconnects: u64,
    /// Readings outside their device's range (recorded as measured, never clipped).
    #[serde(default)]
    pub out_of_range: u64,
    /// The latest thing the link reported (a port lost or back, an out-of-range reading).
    #[serde(default)]
    pub note: String,
}

/// `/protocol/phase`: a phase starts, or one of its pressure steps ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtocolPhase {
    /// Device time, s.
    pub t_s: f64,
    /// Training cycle (1-based; 0 outside training).
    pub cycle: u32,
    /// `prepare`, `compress`, `decompress`, `compress_to_working`, `clamp`, `shear`, `done`.
    pub phase: String,
    /// `start` of the phase, `step` (a pressure target held to equilibrium), or `end`.
    pub event: String,
    /// The pressure target of a step, N/m (0 otherwise).
    pub target_pressure_n_per_m: f64,
    /// For a step: whether the equilibrium criterion was met before the timeout.
    pub settled: bool,
    /// For an `end`: why the phase ended, `completed` or the error that ended the run (an
    /// interlock, ctrl-c, a lost device); empty otherwise, and in logs written before it.
    #[serde(default)]
    pub reason: String,
}

/// `/sensor/displacement`: `displacement_m[k]` was sampled at `t_s + k / sample_rate_hz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplacementBatch {
    /// Device time of the first sample, s.
    pub t_s: f64,
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// The samples, m.
    pub displacement_m: Vec<f64>,
}

/// `/stage/position`: the compression boundary (for the simulated cell: the top wall's centre
/// line above the bottom wall's, i.e. the wall gap L_y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StagePosition {
    /// Device time, s.
    pub t_s: f64,
    /// Position, m.
    pub position_m: f64,
}

/// `/sensor/pressure`: force on the compression boundary per unit length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pressure {
    /// Device time, s.
    pub t_s: f64,
    /// Line pressure, N/m.
    pub pressure_n_per_m: f64,
}

/// `/sim/diagnostics`: what the engine saw at this time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimDiagnostics {
    /// Device (simulated) time, s.
    pub t_s: f64,
    /// Kinetic energy of the grains, J.
    pub kinetic_energy_j: f64,
    /// Number of contacts.
    pub contacts: u64,
    /// Coordination number.
    pub coordination: f64,
    /// Largest overlap, m.
    pub max_overlap_m: f64,
    /// Packing fraction Φ.
    pub packing_fraction: f64,
    /// Timestep, s.
    pub dt_s: f64,
}

/// `/sim/particles`: every particle at this time, grains first (particle k is `x_m[k]`,
/// `y_m[k]`, `radius_m[k]`, `kind[k]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimParticles {
    /// Device (simulated) time, s.
    pub t_s: f64,
    /// Centre x, m (in [0, L_x) for a periodic cell).
    pub x_m: Vec<f64>,
    /// Centre y, m (the bottom wall's row at 0).
    pub y_m: Vec<f64>,
    /// Radius, m.
    pub radius_m: Vec<f64>,
    /// 0: a grain; 1: a glued wall particle.
    pub kind: Vec<u8>,
}

/// A message type that can be logged on its topic.
pub trait Topic: Serialize {
    /// The topic it goes on.
    const TOPIC: &'static str;
    /// The schema name.
    const SCHEMA_NAME: &'static str;
    /// Its JSON Schema.
    const JSON_SCHEMA: &'static str;
    /// Device time, s.
    fn t_s(&self) -> f64;
    /// Whether every number in it is finite (JSON has no NaN: it would be written as null).
    fn is_finite(&self) -> bool;
}

macro_rules! topic {
    ($ty:ty, $topic:expr, $name:expr, $schema:expr, |$m:ident| $finite:expr) => {
        impl Topic for $ty {
            const TOPIC: &'static str = $topic;
            const SCHEMA_NAME: &'static str = $name;
            const JSON_SCHEMA: &'static str = $schema;
            fn t_s(&self) -> f64 {
                self.t_s
            }
            fn is_finite(&self) -> bool {
                let $m = self;
                $finite
            }
        }
    };
}

topic!(
    DisplacementBatch,
    DISPLACEMENT,
    "shearcell.DisplacementBatch",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"sample_rate_hz":{"type":"number"},"displacement_m":{"type":"array","items":{"type":"number"}}},"required":["t_s","sample_rate_hz","displacement_m"]}"#,
    |m| m.t_s.is_finite()
        && m.sample_rate_hz.is_finite()
        && m.displacement_m.iter().all(|d| d.is_finite())
);
topic!(
    StagePosition,
    STAGE_POSITION,
    "shearcell.StagePosition",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"position_m":{"type":"number"}},"required":["t_s","position_m"]}"#,
    |m| m.t_s.is_finite() && m.position_m.is_finite()
);
topic!(
    Pressure,
    PRESSURE,
    "shearcell.Pressure",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"pressure_n_per_m":{"type":"number"}},"required":["t_s","pressure_n_per_m"]}"#,
    |m| m.t_s.is_finite() && m.pressure_n_per_m.is_finite()
);
topic!(
    SimDiagnostics,
    SIM_DIAGNOSTICS,
    "shearcell.SimDiagnostics",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"kinetic_energy_j":{"type":"number"},"contacts":{"type":"integer"},"coordination":{"type":"number"},"max_overlap_m":{"type":"number"},"packing_fraction":{"type":"number"},"dt_s":{"type":"number"}},"required":["t_s","kinetic_energy_j","contacts","coordination","max_overlap_m","packing_fraction","dt_s"]}"#,
    |m| [
        m.t_s,
        m.kinetic_energy_j,
        m.coordination,
        m.max_overlap_m,
        m.packing_fraction,
        m.dt_s
    ]
    .iter()
    .all(|v| v.is_finite())
);

topic!(
    ShearDrive,
    SHEAR_DRIVE,
    "shearcell.ShearDrive",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"speed_m_per_s":{"type":"number"}},"required":["t_s","speed_m_per_s"]}"#,
    |m| m.t_s.is_finite() && m.speed_m_per_s.is_finite()
);
topic!(
    RigState,
    RIG_STATE,
    "shearcell.RigState",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"compression_clamped":{"type":"boolean"},"interlock":{"type":"string"},"crc_errors":{"type":"integer"},"sequence_gaps":{"type":"integer"},"resyncs":{"type":"integer"},"reconnects":{"type":"integer"},"out_of_range":{"type":"integer"},"note":{"type":"string"}},"required":["t_s","compression_clamped"]}"#,
    |m| m.t_s.is_finite()
);
topic!(
    ProtocolPhase,
    PROTOCOL_PHASE,
    "shearcell.ProtocolPhase",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"cycle":{"type":"integer"},"phase":{"type":"string"},"event":{"type":"string"},"target_pressure_n_per_m":{"type":"number"},"settled":{"type":"boolean"},"reason":{"type":"string"}},"required":["t_s","cycle","phase","event"]}"#,
    |m| m.t_s.is_finite() && m.target_pressure_n_per_m.is_finite()
);
topic!(
    SimParticles,
    SIM_PARTICLES,
    "shearcell.SimParticles",
    r#"{"type":"object","properties":{"t_s":{"type":"number"},"x_m":{"type":"array","items":{"type":"number"}},"y_m":{"type":"array","items":{"type":"number"}},"radius_m":{"type":"array","items":{"type":"number"}},"kind":{"type":"array","items":{"type":"integer","enum":[0,1]}}},"required":["t_s","x_m","y_m","radius_m","kind"]}"#,
    |m| m.t_s.is_finite()
        && [&m.x_m, &m.y_m, &m.radius_m]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_valid_json_naming_t_s() {
        for schema in [
            DisplacementBatch::JSON_SCHEMA,
            StagePosition::JSON_SCHEMA,
            Pressure::JSON_SCHEMA,
            SimDiagnostics::JSON_SCHEMA,
            ProtocolPhase::JSON_SCHEMA,
            ShearDrive::JSON_SCHEMA,
            RigState::JSON_SCHEMA,
            SimParticles::JSON_SCHEMA,
        ] {
            let v: serde_json::Value = serde_json::from_str(schema).unwrap();
            assert!(v["properties"]["t_s"].is_object(), "{schema}");
        }
    }
}
