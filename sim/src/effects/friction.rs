//! Friction: Coulomb friction with Mindlin tangential springs, whose history (one spring a
//! neighbour-list entry) lives only in a scene that has friction with μ > 0. The tangential
//! force itself is the contact law's ([`crate::contact::ContactLaw::tangential_force`]), which
//! the contact loop calls only when this effect is on.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::check::Checker;
use crate::error::Result;

/// `kind = "friction"`: Coulomb friction with Mindlin tangential springs (history from first
/// contact).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// μ. 0 switches friction off (no tangential history is stored).
    pub coefficient: f64,
}

impl Effect for Friction {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.non_negative(&format!("{field}.coefficient"), self.coefficient)
    }
    fn build(&self, plan: &mut Plan) {
        plan.mu = self.coefficient;
        plan.set.friction = self.coefficient > 0.0;
    }
}
