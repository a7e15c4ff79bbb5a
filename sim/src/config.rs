//! The engine's configuration: what a validated scene fixes for the whole run.

use serde::{Deserialize, Serialize};

use crate::contact::ContactLaw;
use crate::effects::EffectSet;
use crate::timestep::{LoadTimestep, PairKind, TimestepInfo};

/// Everything the step needs besides the state. Built once, by validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngineConfig {
    /// The contact law (μ = 0 when friction is off).
    pub law: ContactLaw,
    /// The effects in force.
    pub effects: EffectSet,
    /// How the timestep in use was chosen (with `dt_from_load`, at the last re-derivation).
    pub timestep: TimestepInfo,
    /// Whether and how dt follows the load (`[integration.dt_from_load]`); None: fixed.
    pub dt_from_load: Option<LoadTimestep>,
    /// Verlet skin.
    pub skin: f64,
    /// Worker threads of the force loop.
    pub threads: usize,
    /// Cell width L_x.
    pub width: f64,
    /// Cell height (the top wall's initial centre line).
    pub height: f64,
    /// The kinds of contact the scene can make.
    pub pair_kinds: Vec<PairKind>,
}

impl EngineConfig {
    /// The periodic length in x, if the scene is periodic.
    pub(crate) fn period_x(&self) -> Option<f64> {
        self.effects.periodic_x.then_some(self.width)
    }
    /// The timestep.
    pub fn dt(&self) -> f64 {
        self.timestep.dt
    }
}
