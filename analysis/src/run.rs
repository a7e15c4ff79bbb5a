//! A recorded run as the analysis sees it, built by streaming the log's records through a
//! [`RunBuilder`] in bounded memory: the phase events and the gap at each, the gap and the
//! dilation only inside the averaging window, and the metadata that say what the run was. The
//! analysis reads only the log contract (topics and fields of docs/log-format.md, the `sample`,
//! `protocol` and `campaign` metadata), never which rig recorded it.
//!
//! Φ comes from the gap L_y (`/stage/position`) and the sample metadata:
//! Φ = grain_area_m2 / (free_width_m × (L_y − gap_offset_m)).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Time, s.
    pub t_s: f64,
    /// Centres x, m.
    pub x_m: Vec<f64>,
    /// Centres y, m.
    pub y_m: Vec<f64>,
    /// Radii, m.
    pub radius_m: Vec<f64>,
    /// 0 grain, 1 wall particle.
    pub kind: Vec<u8>,
}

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

impl RecordedRun {
    /// The paper's n of its shear: the shear after n − 1 training cycles.
    pub fn n(&self) -> u32 {
        self.protocol.cycles + 1
    }
}

/// The protocol fields the analysis reads.
#[derive(Deserialize)]
struct ProtocolText {
    training: TrainingText,
    shear: ShearText,
}

#[derive(Deserialize)]
struct TrainingText {
    cycles: u32,
    max_pressure_n_per_m: f64,
}

#[derive(Deserialize)]
struct ShearText {
    working_pressure_n_per_m: f64,
    duration_s: f64,
    rate_per_s: f64,
    averaging_window_s: [f64; 2],
}

#[derive(Deserialize)]
struct Event {
    t_s: f64,
    cycle: u32,
    phase: String,
    event: String,
    #[serde(default)]
    target_pressure_n_per_m: f64,
}

#[derive(Deserialize)]
struct Gap {
    t_s: f64,
    position_m: f64,
}

#[derive(Deserialize)]
struct Batch {
    t_s: f64,
    sample_rate_hz: f64,
    displacement_m: Vec<f64>,
}

/// Streams a run's records into a [`RecordedRun`].
#[derive(Debug, Default)]
pub struct RunBuilder {
    source: String,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    protocol: Option<ProtocolInfo>,
    window_override: Option<[f64; 2]>,
    last_gap_m: Option<f64>,
    /// (cycle, compressing, pressure, gap) of every step.
    steps: Vec<(u32, Option<bool>, f64, f64)>,
    shear_start_s: Option<f64>,
    gap0_m: Option<f64>,
    /// Gap sum and count inside the window.
    window_gap: (f64, usize),
    displacement_zero: Option<f64>,
    /// Sum and count of δ inside the window.
    dilation: (f64, usize),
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

    /// A metadata record.
    pub fn metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        if name == "protocol" {
            let text = entries
                .get("text")
                .ok_or_else(|| self.err("the protocol metadata record has no text"))?;
            let p: ProtocolText = toml::from_str(text)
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
        self.metadata.insert(name.to_string(), entries.clone());
        Ok(())
    }

    fn bucket_s(&self) -> Option<f64> {
        let d = self.protocol?.shear_duration_s;
        (d > 0.0).then(|| d / TRACE_BUCKETS as f64)
    }

    fn window(&self) -> Option<(f64, f64)> {
        let start = self.shear_start_s?;
        let [w0, w1] = self.protocol?.averaging_window_s;
        Some((start + w0, start + w1))
    }

    /// A message on `topic` (JSON, as logged). Topics the analysis does not use are skipped.
    pub fn message(&mut self, topic: &str, data: &[u8]) -> Result<()> {
        let decode_err = |e: serde_json::Error| self.err(format!("{topic}: {e}"));
        match topic {
            "/stage/position" => {
                let g: Gap = serde_json::from_slice(data).map_err(decode_err)?;
                self.last_gap_m = Some(g.position_m);
                if let Some((from, to)) = self.window() {
                    if (from..=to).contains(&g.t_s) {
                        self.window_gap.0 += g.position_m;
                        self.window_gap.1 += 1;
                    }
                }
            }
            "/protocol/phase" => {
                let e: Event = serde_json::from_slice(data).map_err(decode_err)?;
                if e.event == "step" {
                    let gap = self
                        .last_gap_m
                        .ok_or_else(|| self.err("a pressure step before any /stage/position"))?;
                    let compressing = match e.phase.as_str() {
                        "compress" => Some(true),
                        "decompress" => Some(false),
                        _ => None,
                    };
                    let cycle = if compressing.is_some() { e.cycle } else { 0 };
                    self.steps
                        .push((cycle, compressing, e.target_pressure_n_per_m, gap));
                } else if e.phase == "shear" && e.event == "start" {
                    if self.protocol.is_none() {
                        return Err(self.err(
                            "the shear starts before the protocol metadata record: cannot place its averaging window",
                        ));
                    }
                    self.shear_start_s = Some(e.t_s);
                    self.gap0_m = self.last_gap_m;
                }
            }
            "/sim/particles" => {
                self.particles = Some(serde_json::from_slice(data).map_err(decode_err)?);
            }
            "/sensor/displacement" => {
                let Some(start) = self.shear_start_s else {
                    return Ok(());
                };
                let b: Batch = serde_json::from_slice(data).map_err(decode_err)?;
                self.rate_hz = b.sample_rate_hz;
                let Some((from, to)) = self.window() else {
                    return Ok(());
                };
                if let (None, Some(p)) = (&self.welch, self.protocol) {
                    // One segment for a window up to MAX_SEGMENT samples, so that every run of a
                    // measurement shares the grid: the fewest samples the window can hold, from
                    // its width alone (not from its edges, whose rounding depends on the start).
                    let [w0, w1] = p.averaging_window_s;
                    let samples = ((w1 - w0) * b.sample_rate_hz - 1e-6).floor() as usize;
                    let segment = samples.clamp(8, crate::spectrum::MAX_SEGMENT);
                    self.welch = Some(crate::spectrum::Welch::new(segment, b.sample_rate_hz));
                }
                for (k, v) in b.displacement_m.iter().enumerate() {
                    let t = b.t_s + k as f64 / b.sample_rate_hz;
                    if t < start {
                        continue;
                    }
                    let zero = *self.displacement_zero.get_or_insert(*v);
                    let delta = v - zero;
                    if (from..=to).contains(&t) {
                        self.dilation.0 += delta;
                        self.dilation.1 += 1;
                        if let Some(w) = self.welch.as_mut() {
                            w.push(delta).map_err(|e| AnalysisError::Run {
                                run: self.source.clone(),
                                what: e.to_string(),
                            })?;
                        }
                    }
                    let bucket = self.bucket_s().map(|w| ((t - start) / w) as usize);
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

    fn number(&self, record: &str, key: &str) -> Result<f64> {
        let text = self
            .metadata
            .get(record)
            .and_then(|m| m.get(key))
            .ok_or_else(|| self.err(format!("no {record}.{key} in the metadata")))?;
        text.parse()
            .map_err(|_| self.err(format!("{record}.{key} = {text:?} is not a number")))
    }

    /// The run, with Φ computed from the gaps.
    pub fn finish(self) -> Result<RecordedRun> {
        let protocol = self
            .protocol
            .ok_or_else(|| self.err("no protocol metadata record: not a protocol run"))?;
        let area = self.number("sample", "grain_area_m2")?;
        let width = self.number("sample", "free_width_m")?;
        let offset = self.number("sample", "gap_offset_m")?;
        let phi = |gap: f64| -> Result<f64> {
            let free = gap - offset;
            if !(free > 0.0 && width > 0.0 && area > 0.0) {
                return Err(self.err(format!(
                    "cannot compute Φ: gap {gap} m, offset {offset} m, width {width} m, grain area {area} m²"
                )));
            }
            Ok(area / (width * free))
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
        let shear = match (self.shear_start_s, self.gap0_m) {
            (Some(_), Some(gap0_m)) => {
                let (sum, count) = self.window_gap;
                if count == 0 || self.dilation.1 == 0 {
                    return Err(self.err(format!(
                        "no sample in the averaging window {:?} s after shear start (a run cut short?)",
                        protocol.averaging_window_s
                    )));
                }
                let phi_before = phi_before
                    .ok_or_else(|| self.err("no pressure step before the shear: no Φ_n(P_w)"))?;
                let mean_dilation_m = self.dilation.0 / self.dilation.1 as f64;
                let bucket_s = self.bucket_s().unwrap_or(0.0);
                Some(ShearRecord {
                    gap0_m,
                    phi_before,
                    phi_sheared: phi(sum / count as f64)?,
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
        let meta =
            |record: &str, key: &str| self.metadata.get(record).and_then(|m| m.get(key)).cloned();
        let id = meta("run", "id").unwrap_or_else(|| self.source.clone());
        Ok(RecordedRun {
            realization: meta("campaign", "trajectory").unwrap_or_else(|| id.clone()),
            friction: meta("sample", "friction_coefficient").and_then(|v| v.parse().ok()),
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
