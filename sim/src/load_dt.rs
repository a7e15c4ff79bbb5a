//! dt from the current load (`[integration.dt_from_load]`): a scene's fixed dt resolves a
//! collision at the largest force it expects (P_max, or an impact), but the collision time grows
//! as t_c ∝ F^(-1/6) when the load drops, so steps at low pressure (decompression, P_w, the
//! shear) can be longer for the same resolution. The formulas are [`crate::timestep`]'s, only
//! evaluated at the load of now: the largest contact force seen since the last re-derivation or
//! the static estimate at the protocol's new target, whichever is larger, times the margin.
//!
//! Changing dt between steps is exact for velocity Verlet (each step is a kick–drift–kick of its
//! own length) and for the tangential spring, which integrates v_t dt with the dt of its step.

use crate::state::BodyMotion;
use crate::timestep::{self, LoadTimestep, TimestepInfo};
use crate::world::World;

impl World {
    /// Re-derive dt at a protocol step whose pressure target is `pressure` (m g/d, on the piston
    /// or the stage's feedback), from margin × the largest of: the largest contact force since the
    /// last re-derivation, the static estimate at `pressure` (as the scene's dt estimates P_max)
    /// and the floor force; a new window of the load starts here. Returns the timestep in use;
    /// without `dt_from_load` nothing changes.
    pub fn retime(&mut self, pressure: f64) -> TimestepInfo {
        let Some(load) = self.config.dt_from_load else {
            return self.config.timestep;
        };
        let law = &self.config.law;
        let pairs = &self.config.pair_kinds;
        let seen = timestep::force_at_overlap(
            law,
            pairs,
            self.load_peak_overlap.max(self.stats.max_overlap),
        );
        let force = seen
            .max(self.static_force(pressure))
            .max(timestep::floor_force(law, pairs));
        self.time_for(load, force);
        self.load_peak_overlap = self.stats.max_overlap;
        self.config.timestep
    }

    /// After each step (with `dt_from_load`): the window's largest overlap, and dt tightened at
    /// once, to margin × the force now, where a contact carries more than dt was chosen for (a
    /// transient the estimate missed: a landing piston, a pressure jump).
    pub(crate) fn follow_load(&mut self) {
        let Some(load) = self.config.dt_from_load else {
            return;
        };
        let overlap = self.stats.max_overlap;
        self.load_peak_overlap = self.load_peak_overlap.max(overlap);
        let force = timestep::force_at_overlap(&self.config.law, &self.config.pair_kinds, overlap);
        if force > self.config.timestep.max_force {
            self.time_for(load, force);
        }
    }

    /// dt for `load.margin` × `force`.
    fn time_for(&mut self, load: LoadTimestep, force: f64) {
        self.config.timestep = timestep::at_load(
            &self.config.law,
            &self.config.pair_kinds,
            load.margin * force,
            self.config.effects.rotation,
            load.dt_fraction,
        );
    }

    /// The static load estimate at `pressure` ([`timestep::static_force`]) from the grains and
    /// pistons of now, as the scene's dt is estimated at P_max.
    fn static_force(&self, pressure: f64) -> f64 {
        let g = self
            .config
            .effects
            .gravity
            .map_or(0.0, |[gx, gy]| gx.hypot(gy));
        let p = &self.state.particles;
        let grains = p.grains();
        let d_max = p.radius[grains.clone()]
            .iter()
            .map(|r| 2.0 * r)
            .fold(0.0, f64::max);
        let m_max = p.mass[grains.clone()].iter().copied().fold(0.0, f64::max);
        let pistons: f64 = self
            .state
            .bodies
            .iter()
            .map(|b| match b.motion {
                BodyMotion::Piston { mass, .. } => mass,
                _ => 0.0,
            })
            .sum();
        let weight = (p.mass[grains].iter().sum::<f64>() + pistons) * g;
        timestep::static_force(d_max, pressure, weight, self.config.width, m_max * g)
    }
}
