//! What the dashboard shows, folded from the records up to the playback position, in bounded
//! memory: the last [`WINDOW_S`] of δ (min/max per [`BUCKET_S`]), of the gauge and of the gap;
//! the P–Φ loops of the current and previous cycles; protocol progress; rig state; the latest
//! δ samples for a live spectrum; D so far; the latest packing and diagnostics.

use std::collections::VecDeque;

use shearcell_format::messages::{RigState, SimDiagnostics, SimParticles};
use shearcell_format::{PhaseEvent, PhaseKind, PhiGeometry};

use crate::timeline::Record;

/// How much history the charts keep, s.
pub const WINDOW_S: f64 = 30.0;
/// Width of a δ bucket, s.
pub const BUCKET_S: f64 = 0.01;
/// δ samples kept for the live spectrum.
pub const SPECTRUM_SAMPLES: usize = 1 << 14;

/// The dashboard's state at one instant.
#[derive(Debug, Clone, Default)]
pub struct State {
    /// (bucket start, min δ, max δ), m.
    pub delta: VecDeque<(f64, f64, f64)>,
    /// The newest δ samples, m, and their rate.
    pub recent_delta: VecDeque<f64>,
    /// Their rate, Hz.
    pub delta_rate_hz: f64,
    displacement_zero: Option<f64>,
    /// (t, P), N/m.
    pub pressure: VecDeque<(f64, f64)>,
    /// (t, L_y), m.
    pub gap: VecDeque<(f64, f64)>,
    /// (P, Φ) of the current cycle.
    pub loop_now: Vec<(f64, f64)>,
    /// (P, Φ) of the previous cycle.
    pub loop_before: Vec<(f64, f64)>,
    /// The current phase, its cycle, and when it started.
    pub phase: Option<(String, u32, f64)>,
    /// Steps held so far.
    pub steps: usize,
    /// Steps that timed out.
    pub unsettled: usize,
    /// Whether the compression boundary is clamped.
    pub clamped: bool,
    /// The rig's last state report (interlock, link counters).
    pub rig: RigState,
    /// Shear drive speed, m/s.
    pub drive_m_per_s: f64,
    /// Φ when shear started, and the running mean of Φ since.
    shear_phi: Option<(f64, f64, usize)>,
    /// The newest picture of the packing.
    pub particles: Option<SimParticles>,
    /// The newest diagnostics.
    pub diagnostics: Option<SimDiagnostics>,
    /// The time of the newest record applied, s.
    pub t_s: f64,
    /// Whether the log gives the sample geometry Φ needs (the P–Φ loops and D need it).
    pub phi_known: bool,
}

fn trim<T>(q: &mut VecDeque<(f64, T)>, now: f64)
where
    T: Copy,
{
    while q.front().is_some_and(|(t, _)| *t < now - WINDOW_S) {
        q.pop_front();
    }
}

impl State {
    /// D = Φ(shear start)/⟨Φ⟩ − 1 so far in the shear.
    pub fn dilatancy(&self) -> Option<f64> {
        self.shear_phi
            .filter(|s| s.2 > 0)
            .map(|(before, sum, n)| shearcell_format::phi::dilatancy(before, sum / n as f64))
    }

    fn last_gap(&self) -> Option<f64> {
        self.gap.back().map(|g| g.1)
    }

    /// Apply one record.
    pub fn apply(&mut self, t: f64, record: &Record, phi: Option<&PhiGeometry>) {
        self.t_s = t;
        self.phi_known = phi.is_some();
        match record {
            Record::Displacement(b) => {
                self.delta_rate_hz = b.sample_rate_hz;
                for (k, v) in b.displacement_m.iter().enumerate() {
                    let ts = b.t_s + k as f64 / b.sample_rate_hz;
                    let zero = *self.displacement_zero.get_or_insert(*v);
                    let d = v - zero;
                    let bucket = (ts / BUCKET_S).floor() * BUCKET_S;
                    match self.delta.back_mut() {
                        Some(last) if last.0 == bucket => {
                            last.1 = last.1.min(d);
                            last.2 = last.2.max(d);
                        }
                        _ => self.delta.push_back((bucket, d, d)),
                    }
                    self.recent_delta.push_back(d);
                }
                while self.recent_delta.len() > SPECTRUM_SAMPLES {
                    self.recent_delta.pop_front();
                }
                while self.delta.front().is_some_and(|b| b.0 < t - WINDOW_S) {
                    self.delta.pop_front();
                }
            }
            Record::Gap(g) => {
                self.gap.push_back((g.t_s, g.position_m));
                trim(&mut self.gap, t);
                if let (Some((_, sum, n)), Some(f)) = (
                    self.shear_phi.as_mut(),
                    phi.and_then(|s| s.phi(g.position_m)),
                ) {
                    *sum += f;
                    *n += 1;
                }
            }
            Record::Pressure(p) => {
                self.pressure.push_back((p.t_s, p.pressure_n_per_m));
                trim(&mut self.pressure, t);
                let in_training = self
                    .phase
                    .as_ref()
                    .is_some_and(|(ph, _, _)| ph == "compress" || ph == "decompress");
                if let (true, Some(f)) = (
                    in_training,
                    self.last_gap().and_then(|g| phi.and_then(|s| s.phi(g))),
                ) {
                    self.loop_now.push((p.pressure_n_per_m, f));
                }
            }
            Record::Phase(e) => match e.event {
                PhaseEvent::Start => {
                    if e.phase == PhaseKind::Compress {
                        self.loop_before = std::mem::take(&mut self.loop_now);
                    }
                    if e.phase == PhaseKind::Shear {
                        // The sensor reads δ from the shear's start.
                        self.displacement_zero = None;
                        let before = self.last_gap().and_then(|g| phi.and_then(|s| s.phi(g)));
                        self.shear_phi = before.map(|b| (b, 0.0, 0));
                    }
                    self.phase = Some((e.phase.to_string(), e.cycle, e.t_s));
                }
                PhaseEvent::Step => {
                    self.steps += 1;
                    self.unsettled += usize::from(!e.settled);
                }
                PhaseEvent::End => {}
            },
            Record::Rig(s) => {
                self.clamped = s.compression_clamped;
                self.rig = s.clone();
            }
            Record::Drive(s) => self.drive_m_per_s = s.speed_m_per_s,
            Record::Particles(p) => self.particles = Some(p.clone()),
            Record::Diagnostics(d) => self.diagnostics = Some(*d),
        }
    }
}
