//! Observables sampled during a run.
//!
//! Packing fraction: Φ = Σ_grains π R² / (w h), where h is the free height between the walls,
//! from the bottom wall's centre line plus its mean particle radius to the top wall's centre line
//! minus its mean particle radius (without a wall: the lowest grain bottom / highest grain top),
//! and w the free width: L_x when periodic, between the side walls' inner faces otherwise.
//! The wall gap L_y is the distance between the two walls' centre lines, the quantity the
//! paper's δ(t) = L_y(t) − L_y(0) is built from.

use serde::Serialize;

use crate::state::WallRole;
use crate::world::World;

/// One sample of the observables, dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Observables {
    /// Time.
    pub t: f64,
    /// Wall gap L_y between the walls' centre lines (None without a top wall).
    pub wall_gap: Option<f64>,
    /// Force per length the grains exert on the top wall, m g / d.
    pub top_pressure: Option<f64>,
    /// Force per length the grains exert on the bottom wall, m g / d.
    pub bottom_pressure: Option<f64>,
    /// Packing fraction Φ (see the module doc).
    pub packing_fraction: f64,
    /// Kinetic energy of the grains, translational plus rotational, m g d.
    pub kinetic_energy: f64,
    /// Number of contacts (grain–grain and grain–wall).
    pub contacts: usize,
    /// Coordination number Z = (2 N_gg + N_gw) / N_grains.
    pub coordination: f64,
    /// Largest overlap, d.
    pub max_overlap: f64,
}

impl World {
    /// Kinetic energy of the grains, translational plus rotational, m g d: the one observable an
    /// equilibrium check needs, without the passes of [`World::observe`].
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.state.particles;
        let mut ke = 0.0;
        for i in p.grains() {
            ke += 0.5 * p.mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i]);
        }
        if self.config.effects.rotation {
            for i in p.grains() {
                ke += 0.5 * p.omega[i] * p.omega[i] / p.inv_inertia[i];
            }
        }
        ke
    }

    /// The observables now.
    pub fn observe(&self) -> Observables {
        let s = &self.state;
        let p = &s.particles;
        let width = self.config.width;
        let mut area = 0.0;
        let (mut lowest, mut highest) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in p.grains() {
            area += std::f64::consts::PI * p.radius[i] * p.radius[i];
            lowest = lowest.min(p.y[i] - p.radius[i]);
            highest = highest.max(p.y[i] + p.radius[i]);
        }
        let top = s.body(WallRole::Top);
        let bottom = s.body(WallRole::Bottom);
        let floor = bottom.map_or(lowest, |b| b.y + b.mean_radius);
        let ceiling = top.map_or(highest, |b| b.y - b.mean_radius);
        // With side walls the free width is between the columns' inner faces.
        let free_width = match (s.body(WallRole::Left), s.body(WallRole::Right)) {
            (Some(l), Some(r)) => (r.x - r.mean_radius) - (l.x + l.mean_radius),
            _ => width,
        };
        let stats = self.stats;
        Observables {
            t: s.time,
            wall_gap: match (top, bottom) {
                (Some(t), Some(b)) => Some(t.y - b.y),
                (Some(t), None) => Some(t.y),
                _ => None,
            },
            top_pressure: top.map(|b| b.contact_fy / width),
            // (+ 0.0 turns −0 into 0 for an unloaded wall.)
            bottom_pressure: bottom.map(|b| -b.contact_fy / width + 0.0),
            packing_fraction: if ceiling > floor && free_width > 0.0 {
                area / (free_width * (ceiling - floor))
            } else {
                0.0
            },
            kinetic_energy: self.kinetic_energy(),
            contacts: stats.grain_grain + stats.grain_wall,
            coordination: if p.n_grains > 0 {
                (2 * stats.grain_grain + stats.grain_wall) as f64 / p.n_grains as f64
            } else {
                0.0
            },
            max_overlap: stats.max_overlap,
        }
    }
}

impl Observables {
    /// One human-readable line, with the pressures also in SI.
    pub fn summary(&self, units: &crate::units::Scales) -> String {
        let pressure = |p: Option<f64>| match p {
            Some(p) => format!("{p:.4} m g/d ({:.4} N/m)", units.pressure_n_per_m(p)),
            None => "-".to_string(),
        };
        format!(
            "t = {:.4}: L_y = {}, Φ = {:.4}, top pressure {}, bottom pressure {}, KE = {:.3e} m g d, {} contacts, Z = {:.3}, largest overlap {:.3e} d",
            self.t,
            self.wall_gap.map_or("-".to_string(), |g| format!("{g:.4} d")),
            self.packing_fraction,
            pressure(self.top_pressure),
            pressure(self.bottom_pressure),
            self.kinetic_energy,
            self.contacts,
            self.coordination,
            self.max_overlap
        )
    }

    /// Column names of [`Observables::csv_row`].
    pub const CSV_HEADER: &'static str =
        "t,wall_gap,top_pressure,bottom_pressure,packing_fraction,kinetic_energy,contacts,coordination,max_overlap";

    /// One CSV row (empty cells for absent walls).
    pub fn csv_row(&self) -> String {
        let opt = |v: Option<f64>| v.map(|v| format!("{v:.10e}")).unwrap_or_default();
        format!(
            "{:.10e},{},{},{},{:.10e},{:.10e},{},{:.6},{:.6e}",
            self.t,
            opt(self.wall_gap),
            opt(self.top_pressure),
            opt(self.bottom_pressure),
            self.packing_fraction,
            self.kinetic_energy,
            self.contacts,
            self.coordination,
            self.max_overlap
        )
    }
}
