//! `shearcell study accuracy`: what each accuracy knob costs in CPU time and buys in error, on
//! the paper's protocol (study/base-scene.toml, 200 disks, and the demo campaign's protocol: one
//! training cycle then the shear) and on the head-on collision:
//! - dt as a fraction of the collision time (1/10 … 1/200): restitution, Φ_1(P_max), ⟨δ⟩, D;
//! - the equilibrium tolerance (kinetic energy per grain, 1e-6 … 1e-10 m g d);
//! - dt from the current load (`[integration.dt_from_load]`, two margins) against the fixed dt;
//! - the Verlet skin (a correct skin changes the time, never the result: the errors are 0);
//! - the number of disks: the statistical error of D per CPU-hour, over seeds;
//! - the precision: the engine computes in f64 only, so there is nothing to compare.
//!
//! Every setting runs the same K seeds, and its error against its knob's reference (the finest
//! dt and tolerance, the fixed dt, the default skin) is the mean paired difference with its
//! standard error ([`crate::paired`]): a DEM pack is chaotic, so one run per setting measures
//! the realization, not the setting. An error below twice its standard error is reported as
//! an upper bound. The report ends with what the user asks: for a target uncertainty of D and
//! of Φ_1(P_max), which setting and how many realizations reach it at the least CPU time; and
//! with what each effect (friction, rotation, gravity, damping) costs per step on the LAMMPS
//! peer scene and on the base scene.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shearcell_analysis::plot::{write_tradeoff_plot, TradeoffPoint, TradeoffSeries};
use shearcell_daq::run::protocol::{self, Criterion, ProtocolSpec};
use shearcell_daq::simulated::recording::{Recording, RigStart};
use shearcell_sim::scene::spec::{EffectSpec, SceneSpec};
use shearcell_sim::{Scene, World};

use crate::error::{Result, StudyError};
use crate::paired::{realizations_for, PairedError, Reading};

/// The base scene (200 disks: the demo campaign's scene when the study was made, kept beside it
/// so that the committed report stays reproducible) and the demo's protocol: the base every
/// setting changes one knob of.
const BASE_SCENE: &str = include_str!("../../base-scene.toml");
const BASE_PROTOCOL: &str = include_str!("../../../campaigns/demo/protocol.toml");

/// m g d of the base scene's units (d = 1 cm, m = 1 g, g = 9.81), J: the tolerance's unit.
const MGD_J: f64 = 0.001 * 9.81 * 0.01;

/// How big a study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyOptions {
    /// A small study (20 + 20 disks, two settings a knob, a short shear) that runs in a minute:
    /// for the tests and for trying the command.
    pub quick: bool,
    /// Runs at once (each run is timed on its own thread's CPU clock).
    pub jobs: usize,
}

/// A knob of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knob {
    /// dt as a fraction of the collision time.
    Dt,
    /// The equilibrium tolerance: kinetic energy per grain, m g d.
    Tolerance,
    /// dt from the current load, with a margin, against the fixed dt of P_max.
    LoadDt,
    /// The Verlet skin, d.
    Skin,
    /// Disks per species (the seed varies too).
    Grains,
}

impl Knob {
    fn name(self) -> &'static str {
        match self {
            Knob::Dt => "dt / t_c",
            Knob::Tolerance => "KE per grain [m g d]",
            Knob::LoadDt => "dt from load (margin)",
            Knob::Skin => "skin [d]",
            Knob::Grains => "disks per size",
        }
    }
}

/// One setting: the base with one knob turned.
#[derive(Debug, Clone)]
struct Setting {
    knob: Knob,
    label: String,
    dt_fraction: f64,
    tolerance_mgd: f64,
    skin: f64,
    /// `[integration.dt_from_load] margin`, or the fixed dt.
    load_margin: Option<f64>,
    grains: usize,
    seed: u64,
}

impl Setting {
    /// A name that says every value, so that runs shared by knobs are run once.
    fn id(&self) -> String {
        let load = self
            .load_margin
            .map_or_else(String::new, |m| format!("-load{m}"));
        format!(
            "dt{:.4}-ke{:.0e}-skin{}{load}-g{}-s{}",
            self.dt_fraction, self.tolerance_mgd, self.skin, self.grains, self.seed
        )
    }

    fn scene(&self) -> Result<SceneSpec> {
        let mut spec: SceneSpec = shearcell_sim::toml_input::parse_toml(BASE_SCENE)
            .map_err(base_error("study/base-scene.toml"))?;
        // The demo's 100 + 100 disks in 16 × 30; other sizes keep the cell's shape and the
        // piston's mass per width. The grains are placed in a quarter more height than the
        // demo's, so that small packs place too (they settle in the preparation anyway).
        let scale = (self.grains as f64 / 100.0).sqrt();
        spec.seed = self.seed;
        spec.cell.width *= scale;
        spec.cell.height *= 1.25 * scale;
        if let Some(species) = spec.grains.species.as_mut() {
            for s in species {
                s.count = self.grains;
            }
        }
        for e in spec.effects.iter_mut() {
            if let EffectSpec::Piston(piston) = e {
                piston.mass *= scale;
            }
        }
        spec.integration.dt_fraction = self.dt_fraction;
        spec.integration.skin = self.skin;
        spec.integration.dt_from_load = self
            .load_margin
            .map(|margin| shearcell_sim::scene::spec::DtFromLoadSpec { margin });
        Ok(spec)
    }

    fn protocol(&self, quick: bool) -> Result<ProtocolSpec> {
        let mut spec: ProtocolSpec = shearcell_sim::toml_input::parse_toml(BASE_PROTOCOL)
            .map_err(base_error("campaigns/demo/protocol.toml"))?;
        spec.training.cycles = 1;
        spec.equilibrium.criterion = Criterion::KineticEnergy {
            per_grain_j: self.tolerance_mgd * MGD_J,
        };
        spec.sampling.particles_interval_s = None;
        if quick {
            // 30 time units of shear, averaged over the last 20.
            spec.shear.duration_s = 0.957;
            spec.shear.averaging_window_s = [0.319, 0.957];
        }
        Ok(spec)
    }
}

/// What one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// The run's id (its log is runs/ID.mcap).
    pub id: String,
    /// CPU time of the protocol run on its thread, s (the wall time where Linux's per-thread
    /// clock is missing): what the run costs, not what else the machine ran beside it.
    pub cpu_s: f64,
    /// Φ_1 at P_max.
    pub phi_max: Option<f64>,
    /// ⟨δ⟩ over the averaging window, m.
    pub mean_dilation_m: Option<f64>,
    /// D = Φ_before / Φ* − 1.
    pub dilatancy: Option<f64>,
    /// Why the setting could not run (a dt beyond the stable bound), if it could not.
    pub refused: Option<String>,
}

impl Measured {
    /// A setting that could not run (or did not finish) after `cpu_s`, and why.
    fn refused(id: &str, cpu_s: f64, why: String) -> Measured {
        Measured {
            id: id.to_string(),
            cpu_s,
            phi_max: None,
            mean_dilation_m: None,
            dilatancy: None,
            refused: Some(why),
        }
    }
}

/// One observable of a setting over its seeds, and its error against the knob's reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Observable {
    /// Mean over the seeds that finished.
    pub mean: Option<f64>,
    /// Seed-to-seed standard deviation.
    pub spread: Option<f64>,
    /// The paired error against the reference (absolute for Φ, relative to |the reference's
    /// mean| for ⟨δ⟩ and D).
    pub error: Option<PairedError>,
}

/// One row of the study: a setting, what its seeds measured, its errors against its knob's
/// reference.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The knob turned.
    pub knob: Knob,
    /// The setting, as the table says it.
    pub setting: String,
    /// Its runs, one per seed.
    pub runs: Vec<Measured>,
    /// Mean CPU time of its runs that finished, s.
    pub cpu_s: Option<f64>,
    /// The head-on collision's restitution at this dt (the dt rows; deterministic).
    pub restitution: Option<f64>,
    /// |e − e_ref|.
    pub restitution_error: Option<f64>,
    /// Φ_1(P_max).
    pub phi: Observable,
    /// ⟨δ⟩, m.
    pub dilation: Observable,
    /// D.
    pub dilatancy: Observable,
}

impl Row {
    /// Why the row could not run, where every one of its runs was refused (the first's reason).
    fn refused(&self) -> Option<&str> {
        self.runs
            .iter()
            .all(|m| m.refused.is_some())
            .then(|| self.runs.first().and_then(|m| m.refused.as_deref()))
            .flatten()
    }
}

/// The statistics of one system size over its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct SizeRow {
    /// Disks per size.
    pub grains: usize,
    /// Runs (seeds).
    pub runs: usize,
    /// Runs that could not run (a pack that did not place, an unstable run).
    pub refused: usize,
    /// Their total CPU time, s.
    pub cpu_s: f64,
    /// Mean D.
    pub dilatancy_mean: f64,
    /// Its standard error over the seeds.
    pub dilatancy_se: f64,
    /// The standard error of D that one CPU-hour of such runs would give: se √(cpu / 1 h).
    pub dilatancy_se_per_cpu_hour: f64,
    /// The seed-to-seed spread (standard deviation) of Φ_1(P_max), ⟨δ⟩/|mean| and D/|mean|.
    pub spread: [f64; 3],
}

/// The whole study.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// dt, tolerance, load-dt and skin rows.
    pub rows: Vec<Row>,
    /// One row per system size.
    pub sizes: Vec<SizeRow>,
    /// The seed-to-seed spread at the base size: Φ (absolute), ⟨δ⟩ and D (relative).
    pub floor: Option<[f64; 3]>,
    /// The base setting's first run (every knob's row that holds it is the base on that knob).
    pub base_id: String,
    /// The cheapest way to each target uncertainty.
    pub budgets: Vec<Budget>,
    /// What each effect costs per step, on the peer scene and on the base scene.
    pub effects: Vec<EffectRow>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn base_error(
    file: &'static str,
) -> impl FnOnce(shearcell_sim::toml_input::TomlError) -> StudyError {
    move |e| StudyError::Base {
        file,
        field: e.field,
        message: e.message,
    }
}

fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Write {
        path: path.to_path_buf(),
        source,
    }
}

fn json_error(path: &Path) -> impl FnOnce(serde_json::Error) -> StudyError + '_ {
    move |source| StudyError::Json {
        path: path.to_path_buf(),
        source,
    }
}

fn daq_error(run: &str) -> impl FnOnce(shearcell_daq::DaqError) -> StudyError + '_ {
    move |source| StudyError::Daq {
        run: run.to_string(),
        source: Box::new(source),
    }
}

mod budget;
mod grid;
mod report;
mod runner;
mod stats;

use budget::*;
pub use budget::{Budget, Plan};
use grid::*;
use report::*;
pub use runner::EffectRow;
use runner::*;
use stats::*;

/// Run the study into `out` (runs/ holds each run's log and summary: a study run again only
/// runs what is missing), write accuracy.md, accuracy.csv, accuracy.json and the plots.
pub fn run(out: &Path, options: StudyOptions) -> Result<Study> {
    std::fs::create_dir_all(out).map_err(|source| StudyError::OutputFolder {
        path: out.to_path_buf(),
        source,
    })?;
    let runs = out.join("runs");
    std::fs::create_dir_all(&runs).map_err(write_error(&runs))?;
    let settings = settings(options.quick);
    // Each distinct run once, `jobs` at a time.
    let mut distinct: Vec<Setting> = Vec::new();
    for s in &settings {
        if !distinct.iter().any(|d| d.id() == s.id()) {
            distinct.push(s.clone());
        }
    }
    let results = shearcell_campaign::pool::run_each(&distinct, options.jobs, |s| {
        eprintln!("study: {} = {} ({})", s.knob.name(), s.label, s.id());
        measure(s, &runs, options.quick)
    });
    // The first failure in the order of the settings, not of the threads, stops the study.
    let mut measured = std::collections::BTreeMap::new();
    for (s, m) in distinct.iter().zip(results) {
        measured.insert(s.id(), m?);
    }
    let lookup = |id: &str| -> Result<Measured> {
        measured.get(id).cloned().ok_or_else(|| StudyError::NotRun {
            run: id.to_string(),
        })
    };
    // One row per (knob, value), its seeds in order.
    let mut rows: Vec<Row> = Vec::new();
    for s in settings.iter().filter(|s| s.knob != Knob::Grains) {
        let m = lookup(&s.id())?;
        if let Some(r) = rows
            .iter_mut()
            .find(|r| r.knob == s.knob && r.setting == s.label)
        {
            r.runs.push(m);
            continue;
        }
        let restitution = if s.knob == Knob::Dt {
            Some(restitution(s.dt_fraction)?)
        } else {
            None
        };
        let none = Observable {
            mean: None,
            spread: None,
            error: None,
        };
        rows.push(Row {
            knob: s.knob,
            setting: s.label.clone(),
            runs: vec![m],
            cpu_s: None,
            restitution,
            restitution_error: None,
            phi: none,
            dilation: none,
            dilatancy: none,
        });
    }
    fill_errors(&mut rows);
    let sizes = size_rows(&settings, &lookup)?;
    let base = base_setting(options.quick);
    let floor = sizes
        .iter()
        .find(|s| s.grains == base.grains)
        .map(|s| s.spread);
    let effects = effect_rows(&settings, out, options.quick)?;
    let mut study = Study {
        rows,
        sizes,
        floor,
        base_id: base.id(),
        budgets: Vec::new(),
        effects,
        files: Vec::new(),
    };
    write(&mut study, out)?;
    Ok(study)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of `knob` whose runs are `id` at two seeds, its Φ_1 with spread 1e-3 and `error`.
    fn row(knob: Knob, setting: &str, id: &str, cpu_s: f64, error: Option<PairedError>) -> Row {
        let run = |seed: u32| Measured {
            id: format!("{id}-s{seed}"),
            cpu_s,
            phi_max: Some(0.82),
            mean_dilation_m: None,
            dilatancy: None,
            refused: None,
        };
        let none = Observable {
            mean: None,
            spread: None,
            error: None,
        };
        Row {
            knob,
            setting: setting.into(),
            runs: vec![run(1), run(2)],
            cpu_s: Some(cpu_s),
            restitution: None,
            restitution_error: None,
            phi: Observable {
                mean: Some(0.82),
                spread: Some(1e-3),
                error,
            },
            dilation: none,
            dilatancy: none,
        }
    }

    #[test]
    fn a_budget_charges_a_setting_the_base_errors_of_the_knobs_it_does_not_turn() {
        // The base (dt 1/50, tolerance 1e-9) carries a resolved dt error of 1e-3 ± 1e-4 (at most
        // 1.2e-3) and a tolerance bound of 4e-4. The finest tolerance (the cheapest reference)
        // still runs at dt 1/50, so it is charged 1.2e-3 and cannot reach a target of 1e-3; the
        // finest dt is charged the base's tolerance bound, 4e-4, and is the one that can.
        let dt_error = PairedError {
            mean: 1e-3,
            se: 1e-4,
            pairs: 2,
        };
        let tolerance_bound = PairedError {
            mean: 0.0,
            se: 2e-4,
            pairs: 2,
        };
        let study = Study {
            rows: vec![
                row(Knob::Dt, "1/50", "base", 10.0, Some(dt_error)),
                row(Knob::Dt, "1/200", "fine-dt", 40.0, None),
                row(Knob::Tolerance, "1e-9", "base", 10.0, Some(tolerance_bound)),
                row(Knob::Tolerance, "1e-10", "fine-tolerance", 12.0, None),
            ],
            sizes: Vec::new(),
            floor: None,
            base_id: "base-s1".into(),
            budgets: Vec::new(),
            effects: Vec::new(),
            files: Vec::new(),
        };
        let all = budgets(&study);
        let phi: Vec<&Budget> = all
            .iter()
            .filter(|b| b.observable.starts_with('Φ'))
            .collect();
        let at_1e3 = phi.iter().find(|b| b.target == 1e-3).unwrap();
        let certified = at_1e3.certified.as_ref().unwrap();
        assert_eq!(certified.setting, "dt / t_c = 1/200");
        assert!((certified.bias - 4e-4).abs() < 1e-12, "{certified:?}");
        // R = ⌈s² / (u² − b²)⌉ = ⌈1e-6 / (1e-6 − 1.6e-7)⌉ = 2.
        assert_eq!(certified.realizations, 2);
        assert!((at_1e3.least_bias - 4e-4).abs() < 1e-12);
        // Below the smallest bias nothing is certified; statistics alone pick the cheapest run.
        let at_1e4 = phi.iter().find(|b| b.target == 1e-4).unwrap();
        assert!(at_1e4.certified.is_none());
        let alone = at_1e4.statistics_only.as_ref().unwrap();
        assert_eq!(
            (alone.setting.as_str(), alone.realizations),
            ("dt / t_c = 1/50", 100)
        );
    }
}
