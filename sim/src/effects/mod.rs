//! Effects: what a scene switches on with `[[effect]]`. Each effect is one file here that owns
//! its spec (the TOML table), its checks, what it adds to the scene being built ([`Plan`]) and
//! its stage hook; [`registry!`] lists them once. What a scene does not list is not computed: no
//! field, no array, no branch in the force loop.
//!
//! Adding an effect is one new file (a spec struct implementing [`Effect`]) and one line in the
//! registry below; docs/engine.md shows an example.

use serde::{Deserialize, Serialize};

use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;
use crate::state::BodyMotion;
use crate::state::GrainChunk;

pub mod bottom_wall;
pub mod damping;
pub mod friction;
pub mod gravity;
pub mod lid;
pub mod periodic_x;
pub mod piston;
pub mod rotation;
pub mod shear;
pub mod side_walls;
pub mod stage;

pub use damping::DampingRates;
pub use shear::WallSide;

/// What an effect does when a scene is validated. Every method but [`Effect::build`] has a
/// default that does nothing, so a simple effect writes only what it needs.
pub(crate) trait Effect {
    /// Check the effect's own fields; `field` is its place in the list, `effect[k]`.
    fn check(&self, _c: &Checker<'_>, _field: &str) -> Result<()> {
        Ok(())
    }
    /// Add the effect to the scene being built.
    fn build(&self, plan: &mut Plan);
    /// Rules against the other effects, checked once all of them are in `plan`.
    fn check_with(&self, _plan: &Plan, _c: &Checker<'_>, _field: &str) -> Result<()> {
        Ok(())
    }
    /// The row of glued particles the effect adds and the row's total length in d, so that the
    /// scene's size is bounded before anything is allocated.
    fn wall_row(&self, _cell: &CellSpec) -> Option<(RowSpec, f64)> {
        None
    }
    /// True for the effects that make the top wall (only one of them may be listed).
    fn is_top_wall(&self) -> bool {
        false
    }
}

/// The registry: one line an effect, `Variant(spec type) = "kind"`. The kind string is written
/// only here; it is serde's tag and what [`EffectSpec::kind`] returns.
macro_rules! registry {
    ($( $(#[$doc:meta])* $variant:ident($spec:ty) = $kind:literal, )+) => {
        /// One effect. A scene lists the effects it needs; the engine builds its step from
        /// exactly those. An unknown `kind` is a parse error.
        #[derive(Debug, Clone, Serialize, Deserialize)]
        #[serde(tag = "kind")]
        pub enum EffectSpec {
            $( $(#[$doc])* #[serde(rename = $kind)] $variant($spec), )+
        }

        impl EffectSpec {
            /// The `kind` of every effect, in registry order.
            pub const KINDS: &'static [&'static str] = &[$($kind),+];

            /// The `kind` string of the effect, as written in the scene.
            pub fn kind(&self) -> &'static str {
                match self {
                    $( EffectSpec::$variant(_) => $kind, )+
                }
            }

            /// The effect's validation hooks.
            pub(crate) fn effect(&self) -> &dyn Effect {
                match self {
                    $( EffectSpec::$variant(e) => e, )+
                }
            }
        }
    };
}

registry! {
    /// Uniform gravity, optionally tilted.
    Gravity(gravity::Gravity) = "gravity",
    /// Coulomb friction with Mindlin tangential springs.
    Friction(friction::Friction) = "friction",
    /// Disk rotation (spins and torques).
    Rotation(rotation::Rotation) = "rotation",
    /// Linear velocity damping.
    Damping(damping::Damping) = "damping",
    /// Periodic boundary in x.
    PeriodicX(periodic_x::PeriodicX) = "periodic_x",
    /// Fixed side columns.
    SideWalls(side_walls::SideWalls) = "side_walls",
    /// Fixed bottom wall.
    BottomWall(bottom_wall::BottomWall) = "bottom_wall",
    /// The top wall as a free piston under pressure.
    Piston(piston::Piston) = "piston",
    /// The top wall as a stage moving to prescribed positions.
    Stage(stage::Stage) = "stage",
    /// The top wall as a fixed lid.
    Lid(lid::Lid) = "lid",
    /// A prescribed horizontal wall speed.
    Shear(shear::Shear) = "shear",
}

/// The effects in force while the engine runs (part of the configuration and of snapshots).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EffectSet {
    /// Gravitational acceleration vector (g_x, g_y), if gravity is on.
    pub gravity: Option<[f64; 2]>,
    /// Friction with tangential history (μ > 0).
    pub friction: bool,
    /// Disk rotation.
    pub rotation: bool,
    /// Velocity damping.
    pub damping: Option<DampingRates>,
    /// Periodic boundary in x.
    pub periodic_x: bool,
}

/// The field-force stage: each field effect the scene has adds its forces on the chunk's grains
/// (gravity first, then damping).
pub fn apply_field_forces(effects: &EffectSet, c: &mut GrainChunk<'_>) {
    if let Some(g) = effects.gravity {
        gravity::add_weight(g, c);
    }
    if let Some(d) = effects.damping {
        damping::add_drag(&d, c);
    }
}

/// The top wall a scene asked for: its row and how it moves.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TopWall {
    /// The row's particles.
    pub row: RowSpec,
    /// Piston, stage or fixed lid.
    pub motion: BodyMotion,
}

/// What the effect list asks the scene builder for, before geometry.
#[derive(Debug)]
pub(crate) struct Plan {
    /// The cell the effects act in.
    pub cell: CellSpec,
    /// The run-time effects.
    pub set: EffectSet,
    /// Friction coefficient μ (0 without friction).
    pub mu: f64,
    /// The bottom wall's row.
    pub bottom: Option<RowSpec>,
    /// The side columns' row.
    pub sides: Option<RowSpec>,
    /// The top wall.
    pub top: Option<TopWall>,
    /// Shear drives: which wall, at what speed.
    pub shear: Vec<(WallSide, f64)>,
}

impl Plan {
    /// Check and resolve the scene's effect list: each effect's own fields, that no effect (and
    /// no top wall) appears twice, then the rules between effects.
    pub fn resolve(c: &Checker<'_>, cell: &CellSpec, effects: &[EffectSpec]) -> Result<Plan> {
        let mut plan = Plan {
            cell: *cell,
            set: EffectSet::default(),
            mu: 0.0,
            bottom: None,
            sides: None,
            top: None,
            shear: Vec::new(),
        };
        // Two effects conflict when they fill the same slot: their kind, or the top wall.
        let slot = |e: &EffectSpec| {
            if e.effect().is_top_wall() {
                "top wall"
            } else {
                e.kind()
            }
        };
        for (k, effect) in effects.iter().enumerate() {
            let field = format!("effect[{k}]");
            if let Some(first) = effects[..k].iter().position(|e| slot(e) == slot(effect)) {
                return Err(c.err(
                    format!("{field}.kind"),
                    format!("`{}` conflicts with effect[{first}] (each effect appears once; the top wall is one of piston, stage, lid)", effect.kind()),
                ));
            }
            effect.effect().check(c, &field)?;
            effect.effect().build(&mut plan);
        }
        // In registry order, so that which rule is reported first does not depend on the list.
        let mut listed: Vec<(usize, &EffectSpec)> = effects.iter().enumerate().collect();
        listed.sort_by_key(|(_, e)| EffectSpec::KINDS.iter().position(|k| *k == e.kind()));
        for (k, effect) in listed {
            effect
                .effect()
                .check_with(&plan, c, &format!("effect[{k}]"))?;
        }
        Ok(plan)
    }
}
