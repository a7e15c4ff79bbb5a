//! The protocol file's schema (TOML, SI units): one type, which the station parses a protocol
//! file into, writes into a log's `protocol` record, and every reader of a log reads back. Its
//! checks and its plan (the phases the executor drives) are the station's, in
//! `daq::run::protocol`.

use serde::{Deserialize, Serialize};

/// A protocol file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Free-text name.
    #[serde(default)]
    pub name: String,
    /// Before training.
    pub preparation: Preparation,
    /// The compression–decompression cycles.
    pub training: Training,
    /// When a step is at rest.
    pub equilibrium: Equilibrium,
    /// The shear measurement after training.
    pub shear: Shear,
    /// Sampling rates.
    #[serde(default)]
    pub sampling: Sampling,
}

/// Before training: a small pressure to close the cell, then settling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preparation {
    /// The small initial pressure, N/m.
    pub initial_pressure_n_per_m: f64,
}

/// The training cycles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Training {
    /// Number of full compression–decompression cycles (n − 1 for the paper's measurement n).
    pub cycles: u32,
    /// P_max, N/m.
    pub max_pressure_n_per_m: f64,
    /// How the compression boundary is driven.
    pub control: Control,
}

/// How the compression boundary reaches each pressure step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Control {
    /// The paper's simulation: a free piston under a prescribed pressure, raised and lowered in
    /// steps of `step_n_per_m`.
    PressureSteps {
        /// Pressure step, N/m.
        step_n_per_m: f64,
    },
    /// The lab: the stage moves in steps of `step_m` (1 µm) under force feedback until the gauge
    /// reads the next pressure target, `pressure_step_n_per_m` apart.
    StageSteps {
        /// Stage step, m.
        step_m: f64,
        /// Stage speed, m/s.
        speed_m_per_s: f64,
        /// Spacing of the pressure targets at which the stage holds for equilibrium, N/m.
        pressure_step_n_per_m: f64,
    },
}

/// When a step counts as relaxed to mechanical equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Equilibrium {
    /// The criterion.
    pub criterion: Criterion,
    /// How often it is checked, s.
    pub check_interval_s: f64,
    /// Longest wait for it; a step that times out is logged as such and the protocol goes on, s.
    pub timeout_s: f64,
}

/// Equilibrium criteria.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Criterion {
    /// Simulation: kinetic energy per grain below `per_grain_j`.
    KineticEnergy {
        /// Threshold, J per grain.
        per_grain_j: f64,
    },
    /// Lab: the gauge stays within `tolerance_n_per_m` of its mean over `window_s`.
    ForceStable {
        /// Tolerance, N/m.
        tolerance_n_per_m: f64,
        /// Window, s.
        window_s: f64,
    },
}

/// The shear measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shear {
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
    /// γ̇, 1/s.
    pub rate_per_s: f64,
    /// How long the shear lasts, s.
    pub duration_s: f64,
    /// The window of ⟨δ⟩ and its spectrum, s after shear start.
    #[serde(deserialize_with = "exactly_two")]
    pub averaging_window_s: [f64; 2],
    /// Clamp the compression boundary before shearing (the lab's electromagnetic clamps). Default false.
    #[serde(default)]
    pub clamp_compression_boundary: bool,
}

/// Sampling rates, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sampling {
    /// Displacement sensor. Default 10 000.
    #[serde(default = "default_displacement_hz")]
    pub displacement_hz: f64,
    /// Stage position. Default 100.
    #[serde(default = "default_slow_hz")]
    pub stage_hz: f64,
    /// Force gauge. Default 100.
    #[serde(default = "default_slow_hz")]
    pub pressure_hz: f64,
    /// Simulated rigs: record every particle on `/sim/particles` this often, s (for pictures
    /// of the packing). Default: never.
    #[serde(default)]
    pub particles_interval_s: Option<f64>,
    /// The largest log this protocol may write, GB (10⁹ bytes), as projected from its rates
    /// and longest duration before anything runs. Default 8.
    #[serde(default = "default_max_log_gb")]
    pub max_log_gb: f64,
}

fn default_displacement_hz() -> f64 {
    10_000.0
}
fn default_slow_hz() -> f64 {
    100.0
}
fn default_max_log_gb() -> f64 {
    8.0
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            displacement_hz: default_displacement_hz(),
            stage_hz: default_slow_hz(),
            pressure_hz: default_slow_hz(),
            particles_interval_s: None,
            max_log_gb: default_max_log_gb(),
        }
    }
}

/// A protocol record's text (or a protocol file's) as the schema; the error is TOML's (line,
/// column, the field and what it expected).
pub fn parse_spec(text: &str) -> Result<ProtocolSpec, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

/// `deserialize_with` for a `[f64; 2]` written as a TOML array of exactly two numbers (serde's
/// array impl would take the first two of a longer one and drop the rest without a word).
fn exactly_two<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v: Vec<f64> = serde::Deserialize::deserialize(d)?;
    match v[..] {
        [a, b] => Ok([a, b]),
        _ => Err(serde::de::Error::invalid_length(
            v.len(),
            &"two numbers, [start, end]",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field set, the lab's control and criterion.
    const LAB: &str = r#"
name = "lab"
[preparation]
initial_pressure_n_per_m = 0.1
[training]
cycles = 3
max_pressure_n_per_m = 100.0
control = { kind = "stage_steps", step_m = 1e-6, speed_m_per_s = 1e-5, pressure_step_n_per_m = 5.0 }
[equilibrium]
criterion = { kind = "force_stable", tolerance_n_per_m = 0.01, window_s = 2.0 }
check_interval_s = 0.5
timeout_s = 60.0
[shear]
working_pressure_n_per_m = 5.0
rate_per_s = 0.068
duration_s = 22.3
averaging_window_s = [6.4, 22.3]
clamp_compression_boundary = true
[sampling]
displacement_hz = 10000.0
stage_hz = 50.0
pressure_hz = 20.0
particles_interval_s = 0.5
max_log_gb = 2.0
"#;

    #[test]
    fn a_protocol_written_into_a_log_reads_back_as_the_same_protocol() {
        let spec = parse_spec(LAB).unwrap();
        assert_eq!(spec.shear.averaging_window_s, [6.4, 22.3]);
        // What a campaign's recorder writes: the spec serialised.
        let written = toml::to_string(&spec).unwrap();
        assert_eq!(parse_spec(&written).unwrap(), spec);
        // A protocol of before `max_log_gb` and `particles_interval_s` reads with their defaults.
        let older = LAB
            .replace("particles_interval_s = 0.5\n", "")
            .replace("max_log_gb = 2.0\n", "");
        let s = parse_spec(&older).unwrap().sampling;
        assert_eq!((s.particles_interval_s, s.max_log_gb), (None, 8.0));
    }

    #[test]
    fn a_protocol_that_does_not_fit_the_schema_is_refused_by_field() {
        let e = parse_spec(&LAB.replace("[6.4, 22.3]", "[6.4, 22.3, 30.0]")).unwrap_err();
        assert!(
            e.contains("averaging_window_s") && e.contains("two numbers"),
            "{e}"
        );
        let e = parse_spec(&LAB.replace("rate_per_s", "rate")).unwrap_err();
        assert!(e.contains("rate"), "{e}");
    }
}
