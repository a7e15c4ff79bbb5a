//! The analytic simulated rig: a cheap phenomenological pack, for tests and demonstrations that
//! need the physics' shape without paying for the DEM (a whole protocol runs in milliseconds).
//!
//! The model, in the engine's units (d, m, √(d/g); pressures in m g/d), for the grains of the
//! scene in its cell:
//! - The gauge pressure P relaxes to the target with time constant [`RELAX_T`] (the boundary's
//!   response), and the gap follows the pack's packing fraction, L_y = A_grains / (L_x Φ).
//! - Φ(P) = Φ_p (1 + P / K): elastic, with K = [`BULK_MODULUS`]; Φ_p, the plastic part, starts at
//!   [`PHI_LOOSE`] and grows only while P rises: with c the loading done so far in units of the
//!   scene's P_max (one full compression adds 1), dΦ_p = dc / (C (1 + c)), C = [`C_TRAINING`].
//!   Compression and decompression therefore trace open loops that close as n grows, and
//!   Φ_{n+1} − Φ_n = ln((n+2)/(n+1))/C ≈ 1/(C (n + 3/2)) at P_max: the paper's 1/n law at large
//!   n (over the first ten cycles its log-log slope is nearer 0.7).
//! - Under shear at V = γ̇ L_y(0) the pack dilates to the steady state Φ* = Φ_loose(P) / (1 + D_γ̇),
//!   D_γ̇ = [`D_SHEAR`] √(V / 0.1) × 1.5 / (1 + μ) (more dilation at higher rate, less with more
//!   friction; non-analytic as γ̇ → 0, as the paper observes), with a transient over a strain of
//!   [`TRANSIENT_STRAIN`]; so D_n = Φ_n(P_w)/Φ* − 1 grows with training. On top: a fluctuation at
//!   the grain-passing frequency V/d and the sensor's 1 µm noise (seeded by the scene's seed).
//! - The kinetic energy per grain is that of a linear velocity profile, m (dL_y/dt)² / 6.
//!
//! Clamping holds the gap and the gauge where they are. None of the constants is fitted to the
//! paper: they give loops, compaction and dilation of the size the DEM demo shows.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearcell_sim::Scene;

use crate::error::Result;
use crate::run::protocol::{Criterion, Sampling};
use crate::run::rig::{DisplacementBatcher, Rig, Sample};
use shearcell_format::messages::{Pressure, StagePosition};

/// Response time of the boundary, √(d/g).
pub const RELAX_T: f64 = 2.0;
/// Bulk modulus of the elastic part, m g/d.
pub const BULK_MODULUS: f64 = 3000.0;
/// Packing fraction of the loose, untrained pack at zero pressure.
pub const PHI_LOOSE: f64 = 0.80;
/// The training constant C of X_n ≈ 1/(C n).
pub const C_TRAINING: f64 = 150.0;
/// Shear dilation at V = 0.1 √(dg) and μ = 0.5.
pub const D_SHEAR: f64 = 0.01;
/// Strain over which the shear dilation builds up.
pub const TRANSIENT_STRAIN: f64 = 0.03;
/// Relative amplitude of the shear fluctuation (of L_y).
pub const FLUCTUATION: f64 = 2e-4;
/// The displacement sensor's noise, m (the lab's 1 µm precision).
pub const SENSOR_NOISE_M: f64 = 1e-6;

/// The analytic rig's state.
#[derive(Debug, Clone)]
pub struct AnalyticRig {
    scene: Scene,
    sampling: Sampling,
    /// Rig time, √(d/g).
    t: f64,
    /// Area of the grains, d².
    area: f64,
    width: f64,
    /// P_max of the scene (the loading unit of `c`), m g/d.
    p_ref: f64,
    mu: f64,
    /// Gauge pressure and its target, m g/d.
    p: f64,
    target: f64,
    /// Plastic packing fraction and the loading done so far.
    phi_p: f64,
    loading: f64,
    /// Shear: speed (√(dg)), start time, the gap when it started.
    shear_v: f64,
    shear_t0: f64,
    shear_gap: f64,
    clamped: bool,
    /// The gap, d, and its rate of change, √(dg).
    gap: f64,
    gap_rate: f64,
    sensor_zero: f64,
    next: [u64; 2],
    batcher: DisplacementBatcher,
    noise: ChaCha8Rng,
}

impl AnalyticRig {
    /// The rig for the grains and cell of `scene`, sampled at `sampling`.
    pub fn new(scene: Scene, sampling: Sampling) -> AnalyticRig {
        let particles = &scene.state.particles;
        let area: f64 = particles.radius[..particles.n_grains]
            .iter()
            .map(|r| std::f64::consts::PI * r * r)
            .sum();
        let width = scene.config.width;
        let p_ref = scene.spec.integration.max_pressure.unwrap_or(100.0);
        let mu = scene.config.law.mu;
        let noise = ChaCha8Rng::seed_from_u64(scene.spec.seed);
        let mut rig = AnalyticRig {
            t: 0.0,
            area,
            width,
            p_ref,
            mu,
            p: 0.0,
            target: 0.0,
            phi_p: PHI_LOOSE,
            loading: 0.0,
            shear_v: 0.0,
            shear_t0: 0.0,
            shear_gap: 0.0,
            clamped: false,
            gap: 0.0,
            gap_rate: 0.0,
            sensor_zero: 0.0,
            next: [0; 2],
            batcher: DisplacementBatcher::new(sampling.displacement_hz),
            noise,
            scene,
            sampling,
        };
        rig.gap = rig.static_gap();
        rig.sensor_zero = rig.gap;
        rig
    }

    /// Φ of the pack at rest at the gauge pressure.
    fn static_phi(&self) -> f64 {
        self.phi_p * (1.0 + self.p / BULK_MODULUS)
    }

    /// Φ now: at rest, or moving towards the sheared steady state.
    fn phi(&self) -> f64 {
        let at_rest = self.static_phi();
        if self.shear_v == 0.0 {
            return at_rest;
        }
        let rate = self.shear_v / self.shear_gap.max(f64::MIN_POSITIVE);
        let strain = rate * (self.t - self.shear_t0);
        let dilation = D_SHEAR * (self.shear_v / 0.1).sqrt() * 1.5 / (1.0 + self.mu);
        let steady = PHI_LOOSE * (1.0 + self.p / BULK_MODULUS) / (1.0 + dilation);
        let approach = 1.0 - (-strain / TRANSIENT_STRAIN).exp();
        at_rest + (steady - at_rest) * approach
    }

    fn static_gap(&self) -> f64 {
        self.area / (self.width * self.static_phi())
    }

    /// Advance the state by `dt` (√(d/g)).
    fn evolve(&mut self, dt: f64) {
        self.t += dt;
        if self.clamped {
            self.gap_rate = 0.0;
            return;
        }
        let p_new = self.target + (self.p - self.target) * (-dt / RELAX_T).exp();
        if p_new > self.p {
            // Plastic compaction while loading: dΦ_p = dc / (C (1 + c)), integrated exactly.
            let c_new = self.loading + (p_new - self.p) / self.p_ref;
            self.phi_p += ((1.0 + c_new) / (1.0 + self.loading)).ln() / C_TRAINING;
            self.loading = c_new;
        }
        self.p = p_new;
        let mut gap = self.area / (self.width * self.phi());
        if self.shear_v != 0.0 {
            let phase = std::f64::consts::TAU * self.shear_v * (self.t - self.shear_t0);
            gap *= 1.0 + FLUCTUATION * phase.sin();
        }
        // A sliver of a step (advancing to the exact end time) tells nothing of the rate.
        if dt > 1e-6 {
            self.gap_rate = (gap - self.gap) / dt;
        }
        self.gap = gap;
    }

    fn sample_time(&self, k: usize) -> f64 {
        let rate = [self.sampling.displacement_hz, self.sampling.stage_hz][k];
        self.next[k] as f64 / rate
    }
}

impl Rig for AnalyticRig {
    fn time_s(&self) -> f64 {
        self.scene.spec.units.t_s(self.t)
    }

    fn gap_m(&self) -> f64 {
        self.scene.spec.units.length_m(self.gap)
    }

    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()> {
        if !self.clamped {
            self.target = self
                .scene
                .spec
                .units
                .pressure_from_n_per_m(pressure_n_per_m);
        }
        Ok(())
    }

    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        self.clamped = clamped;
        Ok(())
    }

    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        let v = speed_m_per_s / self.scene.spec.units.velocity_m_per_s(1.0);
        if self.shear_v == 0.0 && v != 0.0 {
            self.shear_t0 = self.t;
            self.shear_gap = self.gap;
        }
        if v == 0.0 && self.shear_v != 0.0 {
            // Sheared, the pack keeps its dilated state at rest.
            self.phi_p = self.phi() / (1.0 + self.p / BULK_MODULUS);
        }
        self.shear_v = v;
        Ok(())
    }

    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let u = self.scene.spec.units;
        let end_s = self.time_s() + duration_s.max(0.0);
        loop {
            // The next sample of either stream, unless it is past the end.
            let k = usize::from(self.sample_time(1) < self.sample_time(0));
            let t_s = self.sample_time(k);
            if t_s > end_s {
                break;
            }
            let dt = t_s / u.time_s() - self.t;
            if dt > 0.0 {
                self.evolve(dt);
            }
            if k == 0 {
                let noise = SENSOR_NOISE_M
                    * (-2.0 * (1.0 - self.noise.gen::<f64>()).ln()).sqrt()
                    * (std::f64::consts::TAU * self.noise.gen::<f64>()).cos();
                let reading = u.length_m(self.gap - self.sensor_zero) + noise;
                if let Some(batch) = self.batcher.push(t_s, reading) {
                    sink(&Sample::Displacement(batch))?;
                }
            } else {
                sink(&Sample::Pressure(Pressure {
                    t_s,
                    pressure_n_per_m: u.pressure_n_per_m(self.p),
                }))?;
                sink(&Sample::Stage(StagePosition {
                    t_s,
                    position_m: u.length_m(self.gap),
                }))?;
            }
            self.next[k] += 1;
        }
        let dt = end_s / u.time_s() - self.t;
        if dt > 0.0 {
            self.evolve(dt);
        }
        Ok(())
    }

    fn packing_fraction(&self) -> Option<f64> {
        Some(self.phi())
    }

    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        self.batcher.flush(sink)
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        let u = self.scene.spec.units;
        match *criterion {
            Criterion::KineticEnergy { per_grain_j } => {
                u.energy_j(self.gap_rate * self.gap_rate / 6.0) < per_grain_j
            }
            Criterion::ForceStable {
                tolerance_n_per_m, ..
            } => u.pressure_n_per_m((self.p - self.target).abs()) < tolerance_n_per_m,
        }
    }
}
