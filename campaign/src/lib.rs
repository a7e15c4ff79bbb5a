//! Simulation campaigns: the paper's numerics as a set of independent tasks on the DEM rig.
//!
//! A campaign file ([`spec`]) names a scene, a protocol and the axes realizations × n × γ̇ × μ ×
//! P_w. Each (realization, μ) is one training trajectory: preparation and max(n) − 1 training
//! cycles, recorded, with a snapshot after the preparation and after each decompression. Each
//! (trajectory, n, γ̇, P_w) is one shear measurement that branches from the snapshot after n − 1
//! cycles: compression to P_w and shear, recorded in its own log. Tasks run in parallel
//! ([`schedule`]), locally or as a Slurm job array ([`slurm`]); every output is written beside its
//! final name and renamed when complete, so a rerun skips what is finished and redoes the rest.
//!
//! [`inspect`] is `shearcell check`: it knows every kind of input (scene, protocol, rig.toml,
//! campaign), so it sits in the crate above all of them.

pub mod bench;
pub mod checkpoint;
pub mod cost;
pub mod demo;
pub mod inspect;
pub mod layout;
pub mod pool;
pub mod schedule;
pub mod slurm;
pub mod spec;
pub mod task;

use std::path::{Path, PathBuf};

use shearcell_daq::simulated::Fidelity;
use shearcell_sim::scene::spec::EffectSpec;
use shearcell_sim::{Scene, SceneSpec};

use shearcell_daq::error::{DaqError, Result};
use shearcell_daq::run::protocol::{self, Protocol, ProtocolSpec};
pub use spec::CampaignSpec;

/// A training trajectory: one realization at one μ.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Its name, used for its files: `r003` or `r003-mu0.5`.
    pub id: String,
    /// Realization index, from 0.
    pub realization: u32,
    /// The scene's seed for it.
    pub seed: u64,
    /// μ, where the campaign sets it.
    pub friction: Option<f64>,
    /// Training cycles to run (the largest n − 1).
    pub cycles: u32,
    /// The cycles after whose decompression a snapshot is kept (0: after the preparation).
    pub snapshot_cycles: Vec<u32>,
}

/// A shear measurement, branching from a trajectory's snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Its name, used for its log: `r003-mu0.5-n04-rate0.0313-pw4.905`.
    pub id: String,
    /// Index of its trajectory in [`Campaign::trajectories`].
    pub trajectory: usize,
    /// The paper's n: the shear after n − 1 training cycles.
    pub n: u32,
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
}

/// A validated campaign and its tasks.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// As written.
    pub spec: CampaignSpec,
    /// The campaign file, as named.
    pub file: PathBuf,
    /// The scene file, resolved.
    pub scene_file: PathBuf,
    /// Its text.
    pub scene_text: String,
    /// Its spec, before the campaign's edits.
    pub scene_spec: SceneSpec,
    /// The protocol file, resolved.
    pub protocol_file: PathBuf,
    /// The protocol as written (validated).
    pub protocol: Protocol,
    /// Its text.
    pub protocol_text: String,
    /// Training tasks.
    pub trajectories: Vec<Trajectory>,
    /// Measurement tasks.
    pub measurements: Vec<Measurement>,
}

/// Compact, file-name-safe text of a parameter value.
fn value_tag(v: f64) -> String {
    format!("{v}")
}

/// Read a TOML file of the campaign's (the campaign, a cost file) into `T`; errors name the file
/// and the field.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let name = path.display().to_string();
    let text = shearcell_sim::toml_input::read_text(path).map_err(|source| DaqError::Io {
        path: name.clone(),
        source,
    })?;
    shearcell_sim::toml_input::parse_toml(&text)
        .map_err(|e| DaqError::invalid(&name, e.field, e.message))
}

impl Campaign {
    /// Read and validate a campaign file, its scene and its protocol.
    pub fn load(path: &Path) -> Result<Campaign> {
        let name = path.display().to_string();
        let spec: CampaignSpec = read_toml(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        let scene_file = base.join(&spec.scene);
        let protocol_file = base.join(&spec.protocol);
        let read = |file: &Path, field: &str| {
            shearcell_sim::toml_input::read_text(file).map_err(|e| {
                DaqError::invalid(&name, field, format!("cannot read {}: {e}", file.display()))
            })
        };
        let scene_text = read(&scene_file, "scene")?;
        let protocol_text = read(&protocol_file, "protocol")?;
        let scene_source = scene_file.display().to_string();
        // A scene file may name its simulated rig's fidelity ([rig]): campaigns run the DEM rig.
        let (fidelity, scene_text) =
            shearcell_daq::simulated::cell::split_rig(&scene_text, &scene_source)
                .map_err(|e| DaqError::invalid(&name, "scene", e.to_string()))?;
        if fidelity != Fidelity::Dem {
            return Err(DaqError::invalid(
                &name,
                "scene",
                format!(
                    "{scene_source}: campaigns branch measurements from snapshots of the DEM rig: \
                     expected rig.fidelity = \"dem\""
                ),
            ));
        }
        let scene_spec = shearcell_sim::scene::parse(&scene_text, &scene_source)
            .map_err(|e| DaqError::invalid(&name, "scene", e.to_string()))?;
        let protocol_source = protocol_file.display().to_string();
        let protocol = protocol::parse(&protocol_text, &protocol_source)?;
        let mut campaign = Campaign {
            spec,
            file: path.to_path_buf(),
            scene_file,
            scene_text,
            scene_spec,
            protocol_file,
            protocol,
            protocol_text,
            trajectories: Vec::new(),
            measurements: Vec::new(),
        };
        campaign.plan_tasks(&name)?;
        for o in &campaign.spec.slurm.sbatch_options {
            slurm::check_sbatch_option(o)
                .map_err(|m| DaqError::invalid(&name, "slurm.sbatch_options", m))?;
        }
        shearcell_daq::simulated::check_protocol_pressure(
            &campaign.scene_spec,
            &campaign.protocol,
            &protocol_source,
        )?;
        Ok(campaign)
    }

    /// Check the axes and list the tasks.
    fn plan_tasks(&mut self, file: &str) -> Result<()> {
        let s = &self.spec;
        let invalid = |field: &str, message: String| DaqError::invalid(file, field, message);
        if s.realizations == 0 || s.realizations > 100_000 {
            return Err(invalid(
                "realizations",
                format!("expected 1 to 100000, got {}", s.realizations),
            ));
        }
        if s.axes.n.is_empty() {
            return Err(invalid("axes.n", "expected at least one n".to_string()));
        }
        if let Some(&bad) = s.axes.n.iter().find(|&&n| n == 0 || n > 10_001) {
            return Err(invalid(
                "axes.n",
                format!("expected n from 1 to 10001 (the shear after n − 1 cycles), got {bad}"),
            ));
        }
        let finite = |field: &str, values: &[f64], min_exclusive: bool| match values
            .iter()
            .find(|v| !v.is_finite() || **v < 0.0 || (min_exclusive && **v == 0.0))
        {
            Some(bad) => Err(invalid(
                field,
                format!(
                    "expected finite numbers {} 0, got {bad}",
                    if min_exclusive { ">" } else { "≥" }
                ),
            )),
            None => Ok(()),
        };
        finite("axes.shear_rate_per_s", &s.axes.shear_rate_per_s, false)?;
        finite("axes.friction", &s.axes.friction, false)?;
        finite(
            "axes.working_pressure_n_per_m",
            &s.axes.working_pressure_n_per_m,
            true,
        )?;
        for (field, values) in [
            ("axes.n", s.axes.n.iter().map(|&n| f64::from(n)).collect()),
            ("axes.shear_rate_per_s", s.axes.shear_rate_per_s.clone()),
            ("axes.friction", s.axes.friction.clone()),
            (
                "axes.working_pressure_n_per_m",
                s.axes.working_pressure_n_per_m.clone(),
            ),
        ] {
            let values: Vec<f64> = values;
            if (1..values.len()).any(|i| values[..i].contains(&values[i])) {
                return Err(invalid(field, "a value is listed twice".to_string()));
            }
        }
        let has_friction = self
            .scene_spec
            .effects
            .iter()
            .any(|e| matches!(e, EffectSpec::Friction(_)));
        if !s.axes.friction.is_empty() && !has_friction {
            return Err(invalid(
                "axes.friction",
                format!(
                    "the scene {} declares no friction effect to vary",
                    self.scene_file.display()
                ),
            ));
        }
        let cycles = s.axes.n.iter().max().map_or(0, |n| n - 1);
        let mut snapshot_cycles: Vec<u32> = s.axes.n.iter().map(|n| n - 1).collect();
        snapshot_cycles.sort_unstable();
        let frictions: Vec<Option<f64>> = if s.axes.friction.is_empty() {
            vec![None]
        } else {
            s.axes.friction.iter().copied().map(Some).collect()
        };
        let rates = if s.axes.shear_rate_per_s.is_empty() {
            vec![self.protocol.spec.shear.rate_per_s]
        } else {
            s.axes.shear_rate_per_s.clone()
        };
        let pressures = if s.axes.working_pressure_n_per_m.is_empty() {
            vec![self.protocol.spec.shear.working_pressure_n_per_m]
        } else {
            s.axes.working_pressure_n_per_m.clone()
        };
        let mut n_sorted = s.axes.n.clone();
        n_sorted.sort_unstable();
        for realization in 0..s.realizations {
            for &friction in &frictions {
                let id = match friction {
                    Some(mu) => format!("r{realization:03}-mu{}", value_tag(mu)),
                    None => format!("r{realization:03}"),
                };
                let t = self.trajectories.len();
                for &n in &n_sorted {
                    for &rate in &rates {
                        for &pw in &pressures {
                            self.measurements.push(Measurement {
                                id: format!(
                                    "{id}-n{n:02}-rate{}-pw{}",
                                    value_tag(rate),
                                    value_tag(pw)
                                ),
                                trajectory: t,
                                n,
                                shear_rate_per_s: rate,
                                working_pressure_n_per_m: pw,
                            });
                        }
                    }
                }
                self.trajectories.push(Trajectory {
                    id,
                    realization,
                    seed: self.scene_spec.seed.wrapping_add(u64::from(realization)),
                    friction,
                    cycles,
                    snapshot_cycles: snapshot_cycles.clone(),
                });
            }
        }
        // Every μ must make a valid scene (μ = 0 with rotation is refused, for one): find out now,
        // not an hour into the campaign.
        for (k, &friction) in frictions.iter().enumerate() {
            let t = Trajectory {
                friction,
                ..self.trajectories[k].clone()
            };
            self.scene(&t).map_err(|e| {
                DaqError::invalid(
                    file,
                    if friction.is_some() {
                        "axes.friction"
                    } else {
                        "scene"
                    },
                    e.to_string(),
                )
            })?;
        }
        // And every measurement's protocol.
        for m in self.measurements.iter().take(rates.len() * pressures.len()) {
            self.measurement_protocol(m)
                .map_err(|e| DaqError::invalid(file, "axes", e.to_string()))?;
        }
        Ok(())
    }

    /// The scene of a trajectory: the campaign's scene with its seed and μ.
    pub fn scene_spec(&self, t: &Trajectory) -> SceneSpec {
        let mut spec = self.scene_spec.clone();
        spec.seed = t.seed;
        if let Some(mu) = t.friction {
            for e in &mut spec.effects {
                if let EffectSpec::Friction(friction) = e {
                    friction.coefficient = mu;
                }
            }
        }
        spec
    }

    /// The built scene of a trajectory.
    pub fn scene(&self, t: &Trajectory) -> Result<Scene> {
        let source = format!("{} ({})", self.scene_file.display(), t.id);
        shearcell_sim::scene::build::build(self.scene_spec(t), &source)
            .map_err(|e| DaqError::invalid(&source, "scene", e.to_string()))
    }

    /// The protocol a trajectory's training runs: the campaign's, with its cycles.
    pub(crate) fn training_protocol(&self, t: &Trajectory) -> Result<Protocol> {
        let mut spec = self.protocol.spec.clone();
        spec.training.cycles = t.cycles;
        protocol::from_spec(spec, &self.protocol_file.display().to_string())
    }

    /// The protocol a measurement runs (from its branch point on, see [`Self::branch_phase`]).
    pub fn measurement_protocol(&self, m: &Measurement) -> Result<Protocol> {
        let mut spec: ProtocolSpec = self.protocol.spec.clone();
        spec.training.cycles = m.n - 1;
        spec.shear.rate_per_s = m.shear_rate_per_s;
        spec.shear.working_pressure_n_per_m = m.working_pressure_n_per_m;
        protocol::from_spec(spec, &self.protocol_file.display().to_string())
    }

    /// Index in a plan of the first phase after `cycles` training cycles: the preparation is
    /// phase 0, then a compression and a decompression per cycle.
    pub(crate) fn branch_phase(cycles: u32) -> usize {
        1 + 2 * cycles as usize
    }
}
