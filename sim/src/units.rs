//! The one place that converts the engine's dimensionless units to SI.
//!
//! Inside `sim` lengths are in small-disk diameters d, masses in the disk mass m, times in
//! √(d/g) and forces in m g. The cell is two-dimensional, so a "pressure" on a wall is a force
//! per unit length, in units of m g / d (SI: N/m).

use serde::{Deserialize, Serialize};

/// The SI values of the engine's unit length, mass and acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scales {
    /// The small-disk diameter d, m. Default 0.01 (the lab's disks).
    #[serde(default = "default_diameter_m")]
    pub diameter_m: f64,
    /// The disk mass m, kg. Default 1 g.
    #[serde(default = "default_mass_kg")]
    pub mass_kg: f64,
    /// Gravitational acceleration g, m/s². Default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity_m_per_s2: f64,
}

fn default_diameter_m() -> f64 {
    0.01
}
fn default_mass_kg() -> f64 {
    0.001
}
fn default_gravity() -> f64 {
    9.81
}

impl Default for Scales {
    fn default() -> Self {
        Scales {
            diameter_m: default_diameter_m(),
            mass_kg: default_mass_kg(),
            gravity_m_per_s2: default_gravity(),
        }
    }
}

impl Scales {
    /// The unit of time √(d/g), s.
    pub fn time_s(&self) -> f64 {
        (self.diameter_m / self.gravity_m_per_s2).sqrt()
    }
    /// SI length of a dimensionless length.
    pub fn length_m(&self, length: f64) -> f64 {
        length * self.diameter_m
    }
    /// SI time of a dimensionless time.
    pub fn t_s(&self, t: f64) -> f64 {
        t * self.time_s()
    }
    /// SI velocity of a dimensionless velocity.
    pub fn velocity_m_per_s(&self, v: f64) -> f64 {
        v * self.diameter_m / self.time_s()
    }
    /// SI line pressure (force per length) of a dimensionless pressure (unit m g / d).
    pub fn pressure_n_per_m(&self, pressure: f64) -> f64 {
        pressure * self.mass_kg * self.gravity_m_per_s2 / self.diameter_m
    }
    /// Dimensionless pressure of an SI line pressure.
    pub fn pressure_from_n_per_m(&self, pressure_n_per_m: f64) -> f64 {
        pressure_n_per_m * self.diameter_m / (self.mass_kg * self.gravity_m_per_s2)
    }
    /// SI energy of a dimensionless energy (unit m g d).
    pub fn energy_j(&self, energy: f64) -> f64 {
        energy * self.mass_kg * self.gravity_m_per_s2 * self.diameter_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_round_trips_and_lab_time_unit() {
        let s = Scales::default();
        let p = 5.0;
        assert!((s.pressure_from_n_per_m(s.pressure_n_per_m(p)) - p).abs() < 1e-12);
        // d = 1 cm, g = 9.81: √(d/g) = 31.9 ms.
        assert!((s.time_s() - 0.031_928).abs() < 1e-5);
        // 1 m g / d with m = 1 g, d = 1 cm is 0.981 N/m.
        assert!((s.pressure_n_per_m(1.0) - 0.981).abs() < 1e-12);
    }
}
