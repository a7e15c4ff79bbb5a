//! The scene file as written (TOML, serde). Unknown fields are errors; every optional field
//! states its default. `build` checks a spec (with `validate`) and turns it into a
//! [`super::Scene`] the engine can step.

use serde::{Deserialize, Serialize};

use crate::units::Scales;

/// The effects' specs live with their effects (`effects/`), one file each.
pub use crate::cell::{CellSpec, RowSpec};
pub use crate::effects::{EffectSpec, WallSide};

/// A scene: the cell, the grains, the contact law, the effects and the run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Free-text name, for logs.
    #[serde(default)]
    pub name: String,
    /// Seed of every random choice (placement, wall diameters). Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// SI scales of the dimensionless units. Default: the lab's disks (d = 1 cm, m = 1 g).
    #[serde(default)]
    pub units: Scales,
    /// The cell's extent, in d.
    pub cell: CellSpec,
    /// The mobile grains.
    pub grains: GrainsSpec,
    /// The contact law. Default: the paper's constants.
    #[serde(default)]
    pub contact: ContactSpec,
    /// The effects the engine simulates; nothing else is computed.
    #[serde(default, rename = "effect")]
    pub effects: Vec<EffectSpec>,
    /// Timestep and neighbour-search knobs.
    #[serde(default)]
    pub integration: IntegrationSpec,
    /// How long to run and how often to sample, for `shearcell sim`.
    #[serde(default)]
    pub run: RunSpec,
}

fn default_seed() -> u64 {
    1
}

/// How the grains are made: `kind = "random"` with `species`, or `kind = "list"` with `disks`.
/// (A plain struct rather than a tagged enum, so that errors inside it keep their field path
/// and line.)
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrainsSpec {
    /// Which way.
    pub kind: GrainsKind,
    /// For `random`: the species, placed largest first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub species: Option<Vec<SpeciesSpec>>,
    /// For `list`: the disks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disks: Option<Vec<DiskSpec>>,
}

/// The ways of making grains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GrainsKind {
    /// Random sequential addition without overlap inside the cell.
    Random,
    /// An explicit list (validation scenes).
    List,
}

impl GrainsSpec {
    /// Random placement of these species.
    pub fn random(species: Vec<SpeciesSpec>) -> GrainsSpec {
        GrainsSpec {
            kind: GrainsKind::Random,
            species: Some(species),
            disks: None,
        }
    }
    /// Exactly these disks.
    pub fn list(disks: Vec<DiskSpec>) -> GrainsSpec {
        GrainsSpec {
            kind: GrainsKind::List,
            species: None,
            disks: Some(disks),
        }
    }
}

/// One species of a random packing.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeciesSpec {
    /// Diameter, in d.
    pub diameter: f64,
    /// Mass, in m. Default 1 (the paper: both sizes have m = 1).
    #[serde(default = "one")]
    pub mass: f64,
    /// How many.
    pub count: usize,
}

/// One explicitly placed disk.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiskSpec {
    /// Centre x, in d.
    pub x: f64,
    /// Centre y, in d.
    pub y: f64,
    /// Diameter, in d. Default 1.
    #[serde(default = "one")]
    pub diameter: f64,
    /// Mass, in m. Default 1.
    #[serde(default = "one")]
    pub mass: f64,
    /// Initial velocity x, in √(dg). Default 0.
    #[serde(default)]
    pub vx: f64,
    /// Initial velocity y. Default 0.
    #[serde(default)]
    pub vy: f64,
    /// Initial angular velocity (counter-clockwise positive), in √(g/d). Needs `rotation`. Default 0.
    #[serde(default)]
    pub omega: f64,
}

fn one() -> f64 {
    1.0
}

/// The contact law's constants (paper, Section III.A). Dimensionless.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// k_n′, Hertz normal stiffness. Default 2×10⁵.
    #[serde(default = "default_kn")]
    pub kn: f64,
    /// k_t′ / k_n′, Mindlin tangential stiffness ratio. Default 2/7.
    #[serde(default = "default_kt_ratio")]
    pub kt_over_kn: f64,
    /// γ_n′, normal damping. Default 50.
    #[serde(default = "default_gamma")]
    pub gamma_n: f64,
    /// γ_t′, tangential damping. Default 50.
    #[serde(default = "default_gamma")]
    pub gamma_t: f64,
}

fn default_kn() -> f64 {
    2.0e5
}
fn default_kt_ratio() -> f64 {
    2.0 / 7.0
}
fn default_gamma() -> f64 {
    50.0
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            kn: default_kn(),
            kt_over_kn: default_kt_ratio(),
            gamma_n: default_gamma(),
            gamma_t: default_gamma(),
        }
    }
}

/// Timestep and neighbour search.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationSpec {
    /// Explicit timestep, in √(d/g). Default: `dt_fraction` × the Hertz collision time at the
    /// largest expected contact force. Refused when beyond the stable bound.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Fraction of the collision time used as the default dt. Default 1/50.
    #[serde(default = "default_dt_fraction")]
    pub dt_fraction: f64,
    /// Largest expected contact force, in m g. Default: estimated from the pressures, the weight
    /// and the impact speeds of the scene (see `timestep`).
    #[serde(default)]
    pub max_expected_force: Option<f64>,
    /// Largest pressure the run will apply (a protocol's P_max), in m g / d. Default: the piston's.
    #[serde(default)]
    pub max_pressure: Option<f64>,
    /// Verlet skin, in d. Default 0.3.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Worker threads for the force loop. Default 1 (bit-reproducible).
    #[serde(default = "default_threads")]
    pub threads: usize,
    /// dt from the current load instead of fixed at the largest expected force: re-derived at
    /// each protocol step (and tightened at once when a contact exceeds the force it was chosen
    /// for). Default: off (dt fixed for the whole run). Not with an explicit `dt`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_from_load: Option<DtFromLoadSpec>,
}

/// `[integration.dt_from_load]`: dt = `dt_fraction` × the collision time at `margin` × the
/// largest of the contact force seen since the last protocol step and the static load estimate
/// at the new target, never above the stable bound there.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DtFromLoadSpec {
    /// Factor on the load dt is chosen for, at least 1. Default 2 (dt ∝ F^(-1/6), so the margin
    /// costs 2^(1/6) − 1 ≈ 12% more steps; the static estimate itself is already 3× the mean).
    #[serde(default = "default_load_margin")]
    pub margin: f64,
}

fn default_load_margin() -> f64 {
    2.0
}

fn default_dt_fraction() -> f64 {
    1.0 / 50.0
}
fn default_skin() -> f64 {
    0.3
}
fn default_threads() -> usize {
    1
}

impl Default for IntegrationSpec {
    fn default() -> Self {
        IntegrationSpec {
            dt: None,
            dt_fraction: default_dt_fraction(),
            max_expected_force: None,
            max_pressure: None,
            skin: default_skin(),
            threads: default_threads(),
            dt_from_load: None,
        }
    }
}

/// What `shearcell sim` runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated duration, in √(d/g). Default 10.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Sampling interval of the observables, in √(d/g). Default 0.1.
    #[serde(default = "default_sample_interval")]
    pub sample_interval: f64,
}

fn default_duration() -> f64 {
    10.0
}
fn default_sample_interval() -> f64 {
    0.1
}

impl Default for RunSpec {
    fn default() -> Self {
        RunSpec {
            duration: default_duration(),
            sample_interval: default_sample_interval(),
        }
    }
}
