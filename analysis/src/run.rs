//! A recorded run as the analysis sees it, built by streaming the log's records through a
//! [`RunBuilder`] in bounded memory: the phase events and the gap at each, the gap and the
//! dilation only inside the averaging window, and the metadata that say what the run was. The
//! analysis reads only the log contract ([`shearcell_format`]: its topics and messages, the
//! `sample`, `protocol` and `campaign` metadata), never which rig recorded it.
//!
//! Φ comes from the gap L_y (`/stage/position`) and the sample metadata, by the format's one
//! formula ([`PhiGeometry::phi`]).

use std::collections::BTreeMap;

use serde::Serialize;
use shearcell_format::messages::{
    decode, DisplacementBatch, ProtocolPhase, SimParticles, StagePosition, Topic,
};
use shearcell_format::metadata::{CampaignMeta, MetadataRecord, RunMeta, SampleMeta, SourceText};
use shearcell_format::window::ShearWindow;
use shearcell_format::{PhaseEvent, PhaseKind, PhiGeometry};

use crate::error::{AnalysisError, Result};

/// What the protocol metadata says of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProtocolInfo {
    /// Training cycles before the shear (n − 1 for the measurement n).
    pub cycles: u32,
    /// P_max, N/m.
    pub max_pressure_n_per_m: f64,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// The averaging window, s after shear start.
    pub averaging_window_s: [f64; 2],
    /// The shear's duration, s.
    pub shear_duration_s: f64,
}

/// δ(t) over the whole shear, reduced to the extremes of [`TRACE_BUCKETS`] equal time buckets
/// (min/max decimation keeps every excursion visible in a plot, in bounded memory).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// Bucket width, s.
    pub bucket_s: f64,
    /// Per bucket from shear start: (min, max) of δ, m; empty buckets are None.
    pub buckets: Vec<Option<(f64, f64)>>,
}

/// Buckets of a [`Trace`].
pub const TRACE_BUCKETS: usize = 2000;

/// The packing at one instant (`/sim/particles`), for a picture.
pub type Particles = SimParticles;

/// A pressure step at equilibrium: a point of a P–Φ loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopPoint {
    /// Training cycle (0 outside training).
    pub cycle: u32,
    /// Whether the step was on a compression (else a decompression).
    pub compressing: bool,
    /// The pressure held, N/m.
    pub pressure_n_per_m: f64,
    /// Φ then.
    pub packing_fraction: f64,
}

/// The shear of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShearRecord {
    /// L_y(0), m.
    pub gap0_m: f64,
    /// Φ_n(P_w): Φ at the last step before the shear.
    pub phi_before: f64,
    /// Φ*_n: Φ of the mean gap over the window.
    pub phi_sheared: f64,
    /// ⟨δ⟩ over the window, m (from the displacement sensor, zeroed at shear start).
    pub mean_dilation_m: f64,
    /// The displacement sensor's rate, Hz.
    pub sample_rate_hz: f64,
    /// The amplitude spectrum of δ − ⟨δ⟩ on the window (None if the window is incomplete).
    #[serde(skip)]
    pub spectrum: Option<crate::spectrum::Spectrum>,
    /// δ(t) over the whole shear, decimated.
    #[serde(skip)]
    pub trace: Trace,
}

/// A run, reduced to what the analysis uses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedRun {
    /// Its file.
    pub source: String,
    /// The run's id.
    pub id: String,
    /// Which realization (training trajectory) it belongs to: the campaign's trajectory, else the
    /// run itself.
    pub realization: String,
    /// Its campaign seed, where a campaign recorded it.
    pub seed: Option<u64>,
    /// μ of its sample.
    pub friction: Option<f64>,
    /// Its protocol.
    pub protocol: ProtocolInfo,
    /// Φ holding P_max, by training cycle.
    pub phi_at_max: Vec<(u32, f64)>,
    /// Every equilibrium step, in order.
    pub loop_points: Vec<LoopPoint>,
    /// The shear, if the run sheared.
    pub shear: Option<ShearRecord>,
    /// The last picture of the packing, if the run recorded any.
    #[serde(skip)]
    pub particles: Option<Particles>,
}

impl ShearRecord {
    /// D_n = Φ_n(P_w)/Φ*_n − 1 ([`shearcell_format::phi::dilatancy`]).
    pub fn dilatancy(&self) -> f64 {
        shearcell_format::phi::dilatancy(self.phi_before, self.phi_sheared)
    }
}

impl RecordedRun {
    /// The paper's n of its shear: the shear after n − 1 training cycles.
    pub fn n(&self) -> u32 {
        self.protocol.cycles + 1
    }
}

/// Streams a run's records into a [`RecordedRun`].
#[derive(Debug, Default)]
pub struct RunBuilder {
    source: String,
    sample: Option<SampleMeta>,
    run_id: Option<String>,
    trajectory: Option<String>,
    seed: Option<u64>,
    protocol: Option<ProtocolInfo>,
    window_override: Option<[f64; 2]>,
    last_gap_m: Option<f64>,
    /// (cycle, compressing, pressure, gap) of every step.
    steps: Vec<(u32, Option<bool>, f64, f64)>,
    gap0_m: Option<f64>,
    /// The shear's averaging window (from its start): ⟨δ⟩ and the mean gap.
    window: Option<ShearWindow>,
    welch: Option<crate::spectrum::Welch>,
    trace: Vec<Option<(f64, f64)>>,
    rate_hz: f64,
    particles: Option<Particles>,
}

impl RunBuilder {
    /// A builder for the run in `source`; `window_s` overrides the protocol's averaging window.
    pub fn new(source: &str, window_s: Option<[f64; 2]>) -> RunBuilder {
        RunBuilder {
            source: source.to_string(),
            window_override: window_s,
            ..RunBuilder::default()
        }
    }

    fn err(&self, what: impl Into<String>) -> AnalysisError {
        AnalysisError::Run {
            run: self.source.clone(),
            what: what.into(),
        }
    }

    /// A metadata record. The `protocol`, `sample`, `run` and `campaign` records are read as
    /// the format types them; any other is not the analysis's business.
    pub fn metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        let typed = |e: shearcell_format::MetadataError| self.err(e.to_string());
        match name {
            shearcell_format::metadata::PROTOCOL => {
                if !entries.contains_key("text") {
                    return Err(self.err("the protocol metadata record has no text"));
                }
                let text = SourceText::from_entries(entries).text;
                let p = shearcell_format::protocol::parse_spec(&text)
                    .map_err(|e| self.err(format!("the protocol metadata does not parse: {e}")))?;
                self.protocol = Some(ProtocolInfo {
                    cycles: p.training.cycles,
                    max_pressure_n_per_m: p.training.max_pressure_n_per_m,
                    working_pressure_n_per_m: p.shear.working_pressure_n_per_m,
                    shear_rate_per_s: p.shear.rate_per_s,
                    averaging_window_s: self.window_override.unwrap_or(p.shear.averaging_window_s),
                    shear_duration_s: p.shear.duration_s,
                });
            }
            SampleMeta::NAME => {
                self.sample = Some(SampleMeta::from_entries(entries).map_err(typed)?)
            }
            RunMeta::NAME => {
                let id = RunMeta::from_entries(entries).map_err(typed)?.id;
                self.run_id = (!id.is_empty()).then_some(id);
            }
            CampaignMeta::NAME => {
                let c = CampaignMeta::from_entries(entries).map_err(typed)?;
                self.seed = entries.contains_key("seed").then_some(c.seed);
                self.trajectory = (!c.trajectory.is_empty()).then_some(c.trajectory);
            }
            _ => {}
        }
        Ok(())
    }

    fn bucket_s(&self) -> Option<f64> {
        let d = self.protocol?.shear_duration_s;
        (d > 0.0).then(|| d / TRACE_BUCKETS as f64)
    }

    /// A message on `topic` (JSON, as logged). Topics the analysis does not use are skipped.
    pub fn message(&mut self, topic: &str, data: &[u8]) -> Result<()> {
        match topic {
            StagePosition::TOPIC => {
                let g: StagePosition = self.decode(data)?;
                self.last_gap_m = Some(g.position_m);
                if let Some(w) = self.window.as_mut() {
                    w.gap(g.t_s, g.position_m);
                }
            }
            ProtocolPhase::TOPIC => {
                let e: ProtocolPhase = self.decode(data)?;
                if e.event == PhaseEvent::Step {
                    let gap = self
                        .last_gap_m
                        .ok_or_else(|| self.err("a pressure step before any /stage/position"))?;
                    let compressing = match e.phase {
                        PhaseKind::Compress => Some(true),
                        PhaseKind::Decompress => Some(false),
                        _ => None,
                    };
                    let cycle = if compressing.is_some() { e.cycle } else { 0 };
                    self.steps
                        .push((cycle, compressing, e.target_pressure_n_per_m, gap));
                } else if e.phase == PhaseKind::Shear && e.event == PhaseEvent::Start {
                    let Some(protocol) = self.protocol else {
                        return Err(self.err(
                            "the shear starts before the protocol metadata record: cannot place its averaging window",
                        ));
                    };
                    self.window = Some(ShearWindow::new(e.t_s, protocol.averaging_window_s));
                    self.gap0_m = self.last_gap_m;
                }
            }
            SimParticles::TOPIC => {
                self.particles = Some(self.decode(data)?);
            }
            DisplacementBatch::TOPIC => {
                let Some(start) = self.window.as_ref().map(ShearWindow::start_s) else {
                    return Ok(());
                };
                let b: DisplacementBatch = self.decode(data)?;
                self.rate_hz = b.sample_rate_hz;
                if let (None, Some(p)) = (&self.welch, self.protocol) {
                    // One segment for a window up to MAX_SEGMENT samples, so that every run of a
                    // measurement shares the grid: the fewest samples the window can hold, from
                    // its width alone (not from its edges, whose rounding depends on the start).
                    let [w0, w1] = p.averaging_window_s;
                    let samples = ((w1 - w0) * b.sample_rate_hz - 1e-6).floor() as usize;
                    let segment = samples.clamp(8, crate::spectrum::MAX_SEGMENT);
                    self.welch = Some(crate::spectrum::Welch::new(segment, b.sample_rate_hz));
                }
                let bucket_s = self.bucket_s();
                let Some(window) = self.window.as_mut() else {
                    return Ok(());
                };
                for (t, v) in b.samples() {
                    let Some(d) = window.displacement(t, v) else {
                        continue;
                    };
                    let delta = d.delta_m;
                    if d.in_window {
                        if let Some(w) = self.welch.as_mut() {
                            w.push(delta).map_err(|e| AnalysisError::Run {
                                run: self.source.clone(),
                                what: e.to_string(),
                            })?;
                        }
                    }
                    let bucket = bucket_s.map(|w| ((t - start) / w) as usize);
                    if let Some(k) = bucket.filter(|&k| k < TRACE_BUCKETS) {
                        if self.trace.len() <= k {
                            self.trace.resize(k + 1, None);
                        }
                        let b = self.trace[k].get_or_insert((delta, delta));
                        b.0 = b.0.min(delta);
                        b.1 = b.1.max(delta);
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// A message of type `T`, decoded (the error names the run and the topic).
    fn decode<T: Topic + serde::de::DeserializeOwned>(&self, data: &[u8]) -> Result<T> {
        decode(&self.source, data).map_err(|e| match e {
            shearcell_format::LogError::Message { topic, message, .. } => {
                self.err(format!("{topic}: {message}"))
            }
            e => self.err(e.to_string()),
        })
    }

    /// Φ's geometry from the sample record; the error names the first field missing.
    fn phi_geometry(&self) -> Result<PhiGeometry> {
        let sample = self.sample.clone().unwrap_or_default();
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| self.err(format!("no sample.{key} in the metadata")))
        };
        Ok(PhiGeometry {
            grain_area_m2: need(sample.grain_area_m2, "grain_area_m2")?,
            free_width_m: need(sample.free_width_m, "free_width_m")?,
            gap_offset_m: need(sample.gap_offset_m, "gap_offset_m")?,
        })
    }

    /// The run, with Φ computed from the gaps.
    pub fn finish(self) -> Result<RecordedRun> {
        let protocol = self
            .protocol
            .ok_or_else(|| self.err("no protocol metadata record: not a protocol run"))?;
        let geometry = self.phi_geometry()?;
        let phi = |gap: f64| -> Result<f64> {
            geometry.phi(gap).ok_or_else(|| {
                self.err(format!(
                    "cannot compute Φ: gap {gap} m, offset {} m, width {} m, grain area {} m²",
                    geometry.gap_offset_m, geometry.free_width_m, geometry.grain_area_m2
                ))
            })
        };
        let mut loop_points = Vec::with_capacity(self.steps.len());
        let mut phi_at_max: BTreeMap<u32, f64> = BTreeMap::new();
        let mut phi_before = None;
        for &(cycle, compressing, pressure, gap) in &self.steps {
            let f = phi(gap)?;
            loop_points.push(LoopPoint {
                cycle,
                compressing: compressing.unwrap_or(true),
                pressure_n_per_m: pressure,
                packing_fraction: f,
            });
            match compressing {
                // The last compression step of a cycle holds P_max.
                Some(true) => {
                    phi_at_max.insert(cycle, f);
                }
                Some(false) => {}
                None => phi_before = Some(f),
            }
        }
        let shear = match (&self.window, self.gap0_m) {
            (Some(window), Some(gap0_m)) => {
                let (Some(mean_gap_m), Some(mean_dilation_m)) =
                    (window.mean_gap_m(), window.mean_dilation_m())
                else {
                    return Err(self.err(format!(
                        "no sample in the averaging window {:?} s after shear start (a run cut short?)",
                        protocol.averaging_window_s
                    )));
                };
                let phi_before = phi_before
                    .ok_or_else(|| self.err("no pressure step before the shear: no Φ_n(P_w)"))?;
                let bucket_s = self.bucket_s().unwrap_or(0.0);
                Some(ShearRecord {
                    gap0_m,
                    phi_before,
                    phi_sheared: phi(mean_gap_m)?,
                    mean_dilation_m,
                    sample_rate_hz: self.rate_hz,
                    spectrum: self.welch.as_ref().and_then(|w| w.finish()),
                    trace: Trace {
                        bucket_s,
                        buckets: self.trace,
                    },
                })
            }
            _ => None,
        };
        let id = self.run_id.unwrap_or_else(|| self.source.clone());
        Ok(RecordedRun {
            realization: self.trajectory.unwrap_or_else(|| id.clone()),
            seed: self.seed,
            friction: self.sample.and_then(|s| s.friction_coefficient),
            id,
            protocol,
            phi_at_max: phi_at_max.into_iter().collect(),
            loop_points,
            shear,
            particles: self.particles,
            source: self.source,
        })
    }
}
