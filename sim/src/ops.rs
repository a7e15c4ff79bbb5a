//! What a protocol asks of the engine: run for a while, relax to mechanical equilibrium, set the
//! piston's pressure, move the stage, drive the shear.

use crate::error::{Result, SimError};
use crate::state::{BodyMotion, WallRole};
use crate::world::World;

/// How a relaxation ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relaxed {
    /// Simulated time it took.
    pub duration: f64,
    /// Kinetic energy per grain at the end, m g d.
    pub kinetic_energy_per_grain: f64,
    /// Whether the criterion was met before `max_duration`.
    pub converged: bool,
}

impl World {
    /// Run for `duration` (rounded to whole steps). With `dt_from_load` dt can tighten on the
    /// way (it never grows within a run), so the steps left are counted again until none are.
    pub fn run_for(&mut self, duration: f64) -> Result<()> {
        let end = self.time() + duration;
        let steps = (duration / self.dt()).round().max(0.0) as u64;
        self.run_steps(steps)?;
        if self.config.dt_from_load.is_none() {
            return Ok(());
        }
        loop {
            let left = ((end - self.time()) / self.dt()).round().max(0.0) as u64;
            if left == 0 {
                return Ok(());
            }
            self.run_steps(left)?;
        }
    }

    /// Run until the kinetic energy per grain falls below `ke_per_grain` (checked every
    /// `check_every` of simulated time), for at most `max_duration`. The criterion of mechanical
    /// equilibrium: with contact damping, a pack whose grains barely move is at rest. The
    /// energy counted is the grains' plus the walls' (a heavy piston rings long after the grains).
    pub fn relax(
        &mut self,
        ke_per_grain: f64,
        check_every: f64,
        max_duration: f64,
    ) -> Result<Relaxed> {
        let t0 = self.time();
        let n = self.state.particles.n_grains.max(1) as f64;
        loop {
            // At least one step per check, so that time advances whatever `check_every` is
            // (counted at the dt of now: with `dt_from_load` it can change between checks).
            let steps = ((check_every / self.dt()).round() as u64).max(1);
            self.run_steps(steps)?;
            let ke = self.total_kinetic_energy() / n;
            let duration = self.time() - t0;
            if ke < ke_per_grain || duration >= max_duration {
                return Ok(Relaxed {
                    duration,
                    kinetic_energy_per_grain: ke,
                    converged: ke < ke_per_grain,
                });
            }
        }
    }

    /// Kinetic energy of the grains and the free walls, m g d: what an equilibrium check counts
    /// (a heavy piston rings long after the grains).
    pub fn total_kinetic_energy(&self) -> f64 {
        self.kinetic_energy() + self.wall_kinetic_energy()
    }

    /// Kinetic energy of the free walls (pistons), m g d.
    pub fn wall_kinetic_energy(&self) -> f64 {
        self.state
            .bodies
            .iter()
            .map(|b| match b.motion {
                BodyMotion::Piston { mass, .. } => 0.5 * mass * b.vy * b.vy,
                _ => 0.0,
            })
            .sum()
    }

    /// Set the pressure on the piston, m g / d.
    pub fn set_piston_pressure(&mut self, pressure: f64) -> Result<()> {
        if !(pressure.is_finite() && pressure >= 0.0) {
            return Err(SimError::invalid(
                "<protocol>",
                "pressure",
                format!("expected a finite number ≥ 0, got {pressure}"),
            ));
        }
        match self.state.body_mut(WallRole::Top) {
            Some(body) => match &mut body.motion {
                BodyMotion::Piston { pressure: p, .. } => {
                    *p = pressure;
                    Ok(())
                }
                _ => Err(SimError::invalid(
                    "<protocol>",
                    "pressure",
                    "the top wall is not a piston",
                )),
            },
            None => Err(SimError::invalid(
                "<protocol>",
                "pressure",
                "the scene has no top wall",
            )),
        }
    }

    /// Send the stage to `target_y` (its centre line) at its speed.
    pub fn set_stage_target(&mut self, target_y: f64) -> Result<()> {
        match self.state.body_mut(WallRole::Top).map(|b| &mut b.motion) {
            Some(BodyMotion::Stage { target_y: t, .. }) => {
                *t = target_y;
                Ok(())
            }
            _ => Err(SimError::invalid(
                "<protocol>",
                "stage",
                "the top wall is not a stage",
            )),
        }
    }

    /// Change how a wall moves (clamping holds it `Fixed`, at rest); returns how it moved before.
    pub fn set_wall_motion(&mut self, wall: WallRole, motion: BodyMotion) -> Result<BodyMotion> {
        match self.state.body_mut(wall) {
            Some(body) => {
                if motion == BodyMotion::Fixed {
                    body.vy = 0.0;
                    body.ay = 0.0;
                }
                if let BodyMotion::Stage { .. } = motion {
                    body.vy = 0.0;
                }
                Ok(std::mem::replace(&mut body.motion, motion))
            }
            None => Err(SimError::invalid(
                "<protocol>",
                "clamp",
                format!("the scene has no {wall:?} wall"),
            )),
        }
    }

    /// Set the horizontal speed of the top or bottom wall (the shear drive).
    pub fn set_shear_velocity(&mut self, wall: WallRole, velocity: f64) -> Result<()> {
        match self.state.body_mut(wall) {
            Some(body) => {
                body.vx = velocity;
                Ok(())
            }
            None => Err(SimError::invalid(
                "<protocol>",
                "shear",
                format!("the scene has no {wall:?} wall"),
            )),
        }
    }

    /// Re-evaluate forces after the state was edited in place (tests, protocol surgery); the
    /// neighbour list is rebuilt, tangential history carried. Only the peer benchmark's scene
    /// edits a world so.
    #[cfg(any(test, feature = "peer-bench"))]
    pub(crate) fn recompute_forces(&mut self) -> Result<()> {
        if let Some(l) = self.config.period_x() {
            let p = &mut self.state.particles;
            for x in &mut p.x[..p.n_grains] {
                *x = x.rem_euclid(l);
            }
        }
        crate::walls::place_wall_particles(&mut self.state, self.config.period_x());
        self.list.invalidate();
        self.zero_all_forces();
        self.evaluate_forces(true)
    }
}
