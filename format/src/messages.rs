//! The log's topics and their messages (the contract between daq, replay and analysis; see
//! docs/log-format.md). Messages are JSON (MCAP message encoding `json`), each channel with the
//! JSON Schema generated from its type here ([`Topic::channel_schema`]), which Foxglove and the
//! python `mcap` package decode without generated code. Every message carries the device time
//! `t_s`, seconds since run start, and SI units in its field names.

use schemars::JsonSchema;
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
/// The same pictures as a Foxglove `foxglove.SceneUpdate` of disks, for its 3D panel.
pub const SIM_PARTICLES_SCENE: &str = "/sim/particles/scene";

/// `/shear/drive`: the shear boundary's commanded speed, on change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ShearDrive {
    /// Device time, s.
    pub t_s: f64,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
}

/// `/rig/state`: clamps, the interlock that tripped (if any) and the link's fault counters, on
/// change. The counters are cumulative since the run started (the simulated rig in process has
/// no link: they stay 0).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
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

/// What a protocol phase does (`phase` of `/protocol/phase`; also the protocol file's phase
/// kinds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PhaseKind {
    /// Close the cell at the initial pressure and settle.
    Prepare,
    /// Raise the pressure step by step to P_max.
    Compress,
    /// Lower it step by step to 0.
    Decompress,
    /// Raise it to P_w for the shear.
    CompressToWorking,
    /// Clamp the compression boundary.
    Clamp,
    /// Shear at the prescribed rate.
    Shear,
}

/// What happened in a phase (`event` of `/protocol/phase`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PhaseEvent {
    /// The phase starts.
    Start,
    /// A pressure target held to equilibrium (or its timeout).
    Step,
    /// The phase ends (its `reason` says why).
    End,
}

/// The names as logged, and comparisons with them (`event == "step"`).
macro_rules! names {
    ($ty:ty { $($variant:ident => $name:literal),* $(,)? }) => {
        impl $ty {
            /// The name as logged.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(<$ty>::$variant => $name),*
                }
            }
        }
        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
        impl PartialEq<str> for $ty {
            fn eq(&self, other: &str) -> bool {
                self.as_str() == other
            }
        }
        impl PartialEq<&str> for $ty {
            fn eq(&self, other: &&str) -> bool {
                self.as_str() == *other
            }
        }
    };
}

names!(PhaseKind {
    Prepare => "prepare",
    Compress => "compress",
    Decompress => "decompress",
    CompressToWorking => "compress_to_working",
    Clamp => "clamp",
    Shear => "shear",
});
names!(PhaseEvent {
    Start => "start",
    Step => "step",
    End => "end",
});

/// `/protocol/phase`: a phase starts, or one of its pressure steps ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProtocolPhase {
    /// Device time, s.
    pub t_s: f64,
    /// Training cycle (1-based; 0 outside training).
    pub cycle: u32,
    /// The phase.
    pub phase: PhaseKind,
    /// `start` of the phase, `step` (a pressure target held to equilibrium), or `end`.
    pub event: PhaseEvent,
    /// The pressure target of a step, N/m (0 otherwise).
    #[serde(default)]
    pub target_pressure_n_per_m: f64,
    /// For a step: whether the equilibrium criterion was met before the timeout.
    #[serde(default)]
    pub settled: bool,
    /// For an `end`: why the phase ended, `completed` or the error that ended the run (an
    /// interlock, ctrl-c, a lost device); empty otherwise, and in logs written before it.
    #[serde(default)]
    pub reason: String,
}

/// `/sensor/displacement`: `displacement_m[k]` was sampled at `t_s + k / sample_rate_hz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DisplacementBatch {
    /// Device time of the first sample, s.
    pub t_s: f64,
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// The samples, m.
    pub displacement_m: Vec<f64>,
}

impl DisplacementBatch {
    /// Each sample with its device time, s.
    pub fn samples(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.displacement_m
            .iter()
            .enumerate()
            .map(|(k, &d)| (self.t_s + k as f64 / self.sample_rate_hz, d))
    }
}

/// `/stage/position`: the compression boundary (for the simulated cell: the top wall's centre
/// line above the bottom wall's, i.e. the wall gap L_y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StagePosition {
    /// Device time, s.
    pub t_s: f64,
    /// Position, m.
    pub position_m: f64,
}

/// `/sensor/pressure`: force on the compression boundary per unit length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pressure {
    /// Device time, s.
    pub t_s: f64,
    /// Line pressure, N/m.
    pub pressure_n_per_m: f64,
}

/// `/sim/diagnostics`: what the engine saw at this time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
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
    /// Timestep in use when sampled, s (it changes in a run whose scene has `dt_from_load`).
    pub dt_s: f64,
}

/// `/sim/particles`: every particle at this time, grains first (particle k is `x_m[k]`,
/// `y_m[k]`, `radius_m[k]`, `kind[k]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
    #[schemars(inner(range(min = 0, max = 1)))]
    pub kind: Vec<u8>,
}

impl SimParticles {
    /// The radius between a bidisperse packing's small and large grains (kind 0; walls are 1):
    /// the midpoint of the grains' smallest and largest radius, m. The plots and the dashboard
    /// colour the two sizes by it.
    pub fn size_split_m(&self) -> f64 {
        let (lo, hi) = self
            .radius_m
            .iter()
            .zip(&self.kind)
            .filter(|(_, k)| **k == 0)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (r, _)| {
                (lo.min(*r), hi.max(*r))
            });
        0.5 * (lo + hi)
    }
}

/// A message type that can be logged on its topic.
pub trait Topic: Serialize {
    /// The topic it goes on.
    const TOPIC: &'static str;
    /// The schema name (`shearcell.*`, or a Foxglove well-known schema's).
    const SCHEMA_NAME: &'static str;
    /// Its JSON Schema, as the channel records it.
    fn channel_schema() -> Vec<u8>;
    /// Device time, s.
    fn t_s(&self) -> f64;
    /// Whether every number in it is finite (JSON has no NaN: it would be written as null).
    fn is_finite(&self) -> bool;
}

/// The JSON Schema of `T`, generated from its type (field names, types, which are required,
/// the doc comments as descriptions).
pub fn generated_schema<T: JsonSchema>() -> Vec<u8> {
    serde_json::to_vec(&schemars::schema_for!(T)).unwrap_or_default()
}

macro_rules! topic {
    ($ty:ty, $topic:expr, $name:expr, |$m:ident| $finite:expr) => {
        impl Topic for $ty {
            const TOPIC: &'static str = $topic;
            const SCHEMA_NAME: &'static str = $name;
            fn channel_schema() -> Vec<u8> {
                generated_schema::<$ty>()
            }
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
    |m| m.t_s.is_finite()
        && m.sample_rate_hz.is_finite()
        && m.displacement_m.iter().all(|d| d.is_finite())
);
topic!(
    StagePosition,
    STAGE_POSITION,
    "shearcell.StagePosition",
    |m| m.t_s.is_finite() && m.position_m.is_finite()
);
topic!(Pressure, PRESSURE, "shearcell.Pressure", |m| m
    .t_s
    .is_finite()
    && m.pressure_n_per_m.is_finite());
topic!(
    SimDiagnostics,
    SIM_DIAGNOSTICS,
    "shearcell.SimDiagnostics",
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
topic!(ShearDrive, SHEAR_DRIVE, "shearcell.ShearDrive", |m| m
    .t_s
    .is_finite()
    && m.speed_m_per_s.is_finite());
topic!(RigState, RIG_STATE, "shearcell.RigState", |m| m
    .t_s
    .is_finite());
topic!(
    ProtocolPhase,
    PROTOCOL_PHASE,
    "shearcell.ProtocolPhase",
    |m| m.t_s.is_finite() && m.target_pressure_n_per_m.is_finite()
);
topic!(SimParticles, SIM_PARTICLES, "shearcell.SimParticles", |m| m
    .t_s
    .is_finite()
    && [&m.x_m, &m.y_m, &m.radius_m]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite())));

/// Decode a logged message of type `T` (`source` and its topic name it in the error).
pub fn decode<T: Topic + serde::de::DeserializeOwned>(
    source: &str,
    data: &[u8],
) -> crate::Result<T> {
    serde_json::from_slice(data).map_err(|e| crate::LogError::Message {
        path: source.to_string(),
        topic: T::TOPIC.to_string(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_as_logged() {
        let json = serde_json::to_string(&PhaseKind::CompressToWorking).unwrap();
        assert_eq!(json, format!("\"{}\"", PhaseKind::CompressToWorking));
        assert!(PhaseEvent::Step == "step");
        let schema: serde_json::Value =
            serde_json::from_slice(&ProtocolPhase::channel_schema()).unwrap();
        assert!(schema["properties"]["t_s"].is_object());
    }
}
