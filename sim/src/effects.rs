//! The effects a scene switched on, resolved from its `[[effect]]` list. What is not here is not
//! computed: no field, no array, no branch in the force loop.

use serde::{Deserialize, Serialize};

use crate::integrate::GrainChunk;

/// Linear velocity damping (the paper's equilibration aid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Damping {
    /// a = −rate · v.
    pub rate: f64,
    /// dω/dt = −angular_rate · ω.
    pub angular_rate: f64,
}

/// The effects in force.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EffectSet {
    /// Gravitational acceleration vector (g_x, g_y), if gravity is on.
    pub gravity: Option<[f64; 2]>,
    /// Friction with tangential history (μ > 0).
    pub friction: bool,
    /// Disk rotation.
    pub rotation: bool,
    /// Velocity damping.
    pub damping: Option<Damping>,
    /// Periodic boundary in x.
    pub periodic_x: bool,
}

impl EffectSet {
    /// True when some field force (gravity, damping) acts on the grains.
    pub fn has_field_forces(&self) -> bool {
        self.gravity.is_some() || self.damping.is_some()
    }
}

/// Add the field forces (gravity, damping) on the chunk's grains, and the damping torques.
pub fn apply_field_forces(effects: &EffectSet, c: &mut GrainChunk<'_>) {
    if let Some([gx, gy]) = effects.gravity {
        for ((fx, fy), m) in c.fx.iter_mut().zip(c.fy.iter_mut()).zip(c.mass) {
            *fx += m * gx;
            *fy += m * gy;
        }
    }
    if let Some(d) = effects.damping {
        let n = c.len();
        for i in 0..n {
            c.fx[i] -= d.rate * c.mass[i] * c.vx[i];
            c.fy[i] -= d.rate * c.mass[i] * c.vy[i];
        }
        if d.angular_rate > 0.0 {
            for ((t, w), ii) in c.torque.iter_mut().zip(c.omega.iter()).zip(c.inv_inertia) {
                *t -= d.angular_rate * w / ii;
            }
        }
    }
}
