//! `shearcell check`: which kind of input a TOML file is (scene, protocol, campaign or rig.toml),
//! read from the one table that tells them apart, validated as that kind, and what a user needs to
//! know before running it (sizes, bounds, steps).

use std::fmt;
use std::path::Path;

use shearcell_sim::Scene;

use crate::Campaign;
use shearcell_daq::error::{DaqError, Result};
use shearcell_daq::run::protocol;
use shearcell_daq::serial::config::RigConfig;

/// The table that marks each kind of file, in the order they are told apart (a campaign names
/// a scene's tables too).
const KINDS: [&str; 5] = ["axes", "link", "training", "rig", "cell"];

/// A file that passed its checks, with what `check` reports of it.
#[derive(Debug, Clone, PartialEq)]
pub enum Checked {
    /// A campaign: its tasks.
    Campaign {
        /// Training trajectories.
        trajectories: usize,
        /// Shear measurements.
        measurements: usize,
    },
    /// A rig.toml: the cell's ports and safety settings.
    Rig {
        /// The port paths.
        ports: Vec<String>,
        /// The watchdog, ms.
        watchdog_ms: u64,
        /// The over-pressure margin, N/m.
        over_pressure_margin_n_per_m: f64,
        /// Whether it gives the sample's geometry (needed for Φ).
        has_sample: bool,
    },
    /// A protocol: its plan and the bounds it is checked against.
    Protocol {
        /// Training cycles.
        cycles: u32,
        /// P_max, N/m.
        max_pressure_n_per_m: f64,
        /// P_w, N/m.
        working_pressure_n_per_m: f64,
        /// Shear duration, s.
        shear_duration_s: f64,
        /// Phases in the plan.
        phases: usize,
        /// Pressure steps in the plan.
        steps: usize,
        /// The longest rig time (every step to its time-out), s.
        rig_time_s: f64,
        /// The largest log, bytes.
        log_bytes: f64,
        /// The log's limit, GB.
        max_log_gb: f64,
    },
    /// A simulated rig's file: its fidelity, and its scene where it has one.
    SimulatedRig {
        /// The fidelity its `[rig]` table names.
        fidelity: shearcell_daq::simulated::Fidelity,
        /// The scene it runs (none for the kinematic rig).
        scene: Option<Box<Checked>>,
    },
    /// A scene: its particles and its timestep.
    Scene {
        /// Grains.
        grains: usize,
        /// Wall particles.
        wall_particles: usize,
        /// The timestep and where it comes from.
        timestep: shearcell_sim::timestep::TimestepInfo,
        /// The steps `shearcell sim` runs.
        sim_steps: f64,
        /// `[integration.dt_from_load]`'s margin, where dt follows the load at protocol steps.
        dt_from_load_margin: Option<f64>,
    },
}

/// Read `file`, tell its kind and validate it as that kind.
pub fn check_file(file: &Path) -> Result<Checked> {
    let name = file.display().to_string();
    let text = shearcell_daq::simulated::cell::read_input(file)?;
    let table = shearcell_daq::simulated::cell::parse_table(&text, &name)?;
    let Some(key) = KINDS.iter().find(|key| table.contains_key(**key)) else {
        let found = if table.is_empty() {
            "no table at all".to_string()
        } else {
            let keys: Vec<String> = table.keys().map(|k| format!("`{k}`")).collect();
            keys.join(", ")
        };
        return Err(DaqError::Invalid {
            file: name.clone(),
            field: "(top level)".to_string(),
            message: format!(
                "not a file `check` knows: expected a scene (with a [cell] table), a protocol \
                 ([training]), a campaign ([axes]) or a rig.toml ([link]); found {found}"
            ),
        });
    };
    Ok(match *key {
        "axes" => {
            let c = Campaign::load(file)?;
            Checked::Campaign {
                trajectories: c.trajectories.len(),
                measurements: c.measurements.len(),
            }
        }
        "link" => {
            let c = RigConfig::parse(&text, &name)?;
            Checked::Rig {
                ports: c.ports().into_iter().map(|p| p.path).collect(),
                watchdog_ms: c.safety.watchdog_ms,
                over_pressure_margin_n_per_m: c.safety.over_pressure_margin_n_per_m,
                has_sample: c.sample.is_some(),
            }
        }
        "training" => {
            let p = protocol::parse(&text, &name)?;
            Checked::Protocol {
                cycles: p.spec.training.cycles,
                max_pressure_n_per_m: p.spec.training.max_pressure_n_per_m,
                working_pressure_n_per_m: p.spec.shear.working_pressure_n_per_m,
                shear_duration_s: p.spec.shear.duration_s,
                phases: p.plan.len(),
                steps: p.bounds.steps,
                rig_time_s: p.bounds.rig_time_s,
                log_bytes: p.bounds.log_bytes,
                max_log_gb: p.spec.sampling.max_log_gb,
            }
        }
        "rig" => {
            let cell = shearcell_daq::simulated::cell::parse(&text, &name)?;
            Checked::SimulatedRig {
                fidelity: cell.fidelity(),
                scene: cell.scene().map(|s| Box::new(scene_summary(s))),
            }
        }
        _ => {
            let scene = Scene::from_toml(&text, &name).map_err(DaqError::Scene)?;
            scene_summary(&scene)
        }
    })
}

fn scene_summary(scene: &Scene) -> Checked {
    let p = &scene.state.particles;
    let timestep = scene.config.timestep;
    Checked::Scene {
        grains: p.n_grains,
        wall_particles: p.len() - p.n_grains,
        timestep,
        sim_steps: scene.spec.run.duration / timestep.dt,
        dt_from_load_margin: scene.config.dt_from_load.map(|l| l.margin),
    }
}

impl fmt::Display for Checked {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Checked::Campaign {
                trajectories,
                measurements,
            } => write!(
                f,
                "campaign: {trajectories} training trajectories, {measurements} shear measurements"
            ),
            Checked::Rig {
                ports,
                watchdog_ms,
                over_pressure_margin_n_per_m,
                has_sample,
            } => write!(
                f,
                "rig: {} port{} ({}), watchdog {watchdog_ms} ms, over-pressure margin {over_pressure_margin_n_per_m} N/m{}",
                ports.len(),
                if ports.len() == 1 { "" } else { "s" },
                ports.join(", "),
                if *has_sample {
                    ", sample geometry for Φ"
                } else {
                    ", no sample geometry (no Φ)"
                }
            ),
            Checked::Protocol {
                cycles,
                max_pressure_n_per_m,
                working_pressure_n_per_m,
                shear_duration_s,
                phases,
                steps,
                rig_time_s,
                log_bytes,
                max_log_gb,
            } => write!(
                f,
                "protocol: {cycles} training cycles to P_max = {max_pressure_n_per_m} N/m, then shear at P_w = {working_pressure_n_per_m} N/m for {shear_duration_s} s; {phases} phases, {steps} pressure steps; \
                 at most {rig_time_s:.0} s of rig time (every step to its time-out) and a log of at most {:.1} MB (limit sampling.max_log_gb = {max_log_gb} GB)",
                log_bytes / 1e6
            ),
            Checked::SimulatedRig { fidelity, scene } => match scene {
                Some(scene) => write!(f, "simulated rig ({}): {scene}", fidelity.backend()),
                None => write!(f, "simulated rig ({}): no pack", fidelity.backend()),
            },
            Checked::Scene {
                grains,
                wall_particles,
                timestep: t,
                sim_steps,
                dt_from_load_margin,
            } => {
                write!(
                    f,
                    "{grains} grains, {wall_particles} wall particles; dt = {:.4e} (collision time {:.4e}, stable bound {:.4e}, F_max = {:.4e} m g)",
                    t.dt, t.collision_time, t.stable_dt, t.max_force
                )?;
                if let Some(margin) = dt_from_load_margin {
                    write!(
                        f,
                        ", re-derived from {margin} × the load at each protocol step (dt_from_load)"
                    )?;
                }
                write!(f, "; `sim` runs {sim_steps:.3e} steps")
            }
        }
    }
}
