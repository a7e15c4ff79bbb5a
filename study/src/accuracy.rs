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
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::record::{create_run_log, ProtocolSource};
use shearcell_sim::scene::spec::{EffectSpec, SceneSpec};
use shearcell_sim::{Scene, World};

use crate::error::{Result, StudyError};
use crate::paired::{realizations_for, PairedError, Reading};

/// The base scene (200 disks: the demo campaign's scene when the study was made, kept beside it
/// so that the committed report stays reproducible) and the demo's protocol: the base every
/// setting changes one knob of.
const BASE_SCENE: &str = include_str!("../base-scene.toml");
const BASE_PROTOCOL: &str = include_str!("../../campaigns/demo/protocol.toml");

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

fn toml_ser_error<'a>(
    run: &'a str,
    what: &'static str,
) -> impl FnOnce(toml::ser::Error) -> StudyError + 'a {
    move |source| StudyError::Toml {
        run: run.to_string(),
        what,
        source,
    }
}

/// The values each knob takes.
struct Grid {
    /// 1 / (dt as a fraction of the collision time), coarse to fine.
    dt: &'static [f64],
    /// Kinetic energy per grain, m g d, loose to tight.
    tolerance: &'static [f64],
    /// Margins of dt from the load (the fixed dt is this knob's reference).
    load_margin: &'static [f64],
    /// Verlet skin, d.
    skin: &'static [f64],
    /// Disks per size.
    grains: &'static [usize],
    /// The seeds every setting runs (K realizations, shared: the errors are paired).
    seeds: &'static [u64],
}

/// The full study: 15 values × 12 seeds, about 100 CPU-minutes (an hour with `--jobs 2` on 2
/// cores, from the one-seed study's run times); 12 pairs resolve an error of about 0.8 of the
/// seed-to-seed spread (2 √(2/12)).
const FULL: Grid = Grid {
    dt: &[10.0, 20.0, 50.0, 100.0, 200.0],
    tolerance: &[1e-6, 1e-7, 1e-8, 1e-9, 1e-10],
    load_margin: &[1.0, 2.0],
    skin: &[0.1, 0.3, 1.0],
    grains: &[50, 100, 200],
    seeds: &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
};

const QUICK: Grid = Grid {
    dt: &[20.0, 50.0],
    tolerance: &[1e-7, 1e-9],
    load_margin: &[2.0],
    skin: &[0.1, 0.3],
    grains: &[10, 20],
    seeds: &[1, 2],
};

/// The base setting, at the first seed: the defaults (dt = t_c/50, 1e-9 m g d, skin 0.3, the
/// fixed dt) on the base size.
fn base_setting(quick: bool) -> Setting {
    let grid = if quick { &QUICK } else { &FULL };
    Setting {
        knob: Knob::Dt,
        label: String::new(),
        dt_fraction: 1.0 / 50.0,
        tolerance_mgd: 1e-9,
        skin: 0.3,
        load_margin: None,
        grains: if quick { 20 } else { 100 },
        seed: grid.seeds[0],
    }
}

/// The settings of a study: every knob's values, each at every seed.
fn settings(quick: bool) -> Vec<Setting> {
    let base = base_setting(quick);
    let grid = if quick { &QUICK } else { &FULL };
    let mut values = Vec::new();
    for &d in grid.dt {
        values.push(Setting {
            knob: Knob::Dt,
            label: format!("1/{d}"),
            dt_fraction: 1.0 / d,
            ..base.clone()
        });
    }
    for &t in grid.tolerance {
        values.push(Setting {
            knob: Knob::Tolerance,
            label: format!("{t:.0e}"),
            tolerance_mgd: t,
            ..base.clone()
        });
    }
    // The reference first: the fixed dt.
    values.push(Setting {
        knob: Knob::LoadDt,
        label: "fixed".into(),
        ..base.clone()
    });
    for &m in grid.load_margin {
        values.push(Setting {
            knob: Knob::LoadDt,
            label: format!("{m}"),
            load_margin: Some(m),
            ..base.clone()
        });
    }
    for &s in grid.skin {
        values.push(Setting {
            knob: Knob::Skin,
            label: format!("{s}"),
            skin: s,
            ..base.clone()
        });
    }
    for &g in grid.grains {
        values.push(Setting {
            knob: Knob::Grains,
            label: format!("{g}"),
            grains: g,
            ..base.clone()
        });
    }
    values
        .into_iter()
        .flat_map(|v| {
            grid.seeds
                .iter()
                .map(move |&seed| Setting { seed, ..v.clone() })
        })
        .collect()
}

/// Run one setting, or read what an earlier study measured for it (runs/ID.json).
fn measure(s: &Setting, runs: &Path, quick: bool) -> Result<Measured> {
    let id = s.id();
    let summary = runs.join(format!("{id}.json"));
    if let Ok(text) = std::fs::read_to_string(&summary) {
        if let Ok(m) = serde_json::from_str::<Measured>(&text) {
            return Ok(m);
        }
    }
    let scene_spec = s.scene()?;
    let scene_text = toml::to_string(&scene_spec).map_err(toml_ser_error(&id, "scene"))?;
    let measured = match shearcell_sim::scene::build::build(scene_spec, &id) {
        Err(e) => Measured::refused(&id, 0.0, e.to_string()),
        Ok(scene) => run_protocol(&id, scene, &scene_text, &s.protocol(quick)?, runs)?,
    };
    let text = serde_json::to_string_pretty(&measured).map_err(json_error(&summary))?;
    std::fs::write(&summary, text).map_err(write_error(&summary))?;
    Ok(measured)
}

fn run_protocol(
    id: &str,
    scene: Scene,
    scene_text: &str,
    spec: &ProtocolSpec,
    runs: &Path,
) -> Result<Measured> {
    let protocol_text = toml::to_string(spec).map_err(toml_ser_error(id, "protocol"))?;
    let protocol = protocol::from_spec(spec.clone(), "study").map_err(daq_error(id))?;
    let path = runs.join(format!("{id}.mcap"));
    let partial = shearcell_daq::output::partial(&path);
    let source = ProtocolSource {
        source: "study",
        text: &protocol_text,
    };
    let mut log =
        create_run_log(&partial, &scene, scene_text, Some(&source)).map_err(daq_error(id))?;
    let mut rig = DemRig::new(
        scene,
        protocol.spec.sampling,
        protocol.spec.training.control,
    )
    .map_err(daq_error(id))?;
    // The thread's CPU time: what the run costs, whatever else the machine runs (`--jobs`, other
    // work); the engine runs on one thread here.
    let clock = shearcell_daq::clock::Clock::start(1);
    let run = shearcell_daq::run::executor::execute(&protocol, &mut rig, &mut log);
    let cpu_s = clock.elapsed_s();
    log.finish()
        .map_err(|e| daq_error(id)(shearcell_daq::DaqError::from(e)))?;
    if let Err(e) = run {
        // An unstable run is a result of the study, not its failure.
        return Ok(Measured::refused(id, cpu_s, e.to_string()));
    }
    shearcell_daq::output::commit(&path).map_err(daq_error(id))?;
    let loaded = shearcell_analysis::load_run(&path, None).map_err(|source| StudyError::Load {
        path: path.clone(),
        source: Box::new(source),
    })?;
    let r = loaded.run;
    let shear = r.shear.as_ref();
    Ok(Measured {
        id: id.to_string(),
        cpu_s,
        phi_max: r.phi_at_max.iter().find(|(n, _)| *n == 1).map(|(_, p)| *p),
        mean_dilation_m: shear.map(|s| s.mean_dilation_m),
        dilatancy: shear.map(|s| s.dilatancy()),
        refused: None,
    })
}

/// The restitution of a head-on collision of two unit disks at unit speed, the demo's contact
/// law, dt = `dt_fraction` × the collision time.
fn restitution(dt_fraction: f64) -> Result<f64> {
    let text = format!(
        "cell = {{ width = 20.0, height = 20.0 }}\n[grains]\nkind = \"list\"\n\
         disks = [ {{ x = 8.9, y = 10.0, vx = 0.5 }}, {{ x = 10.1, y = 10.0, vx = -0.5 }} ]\n\
         [integration]\ndt_fraction = {dt_fraction}\n"
    );
    let engine = |source| StudyError::Collision {
        dt_fraction,
        source: Box::new(source),
    };
    let scene = Scene::from_toml(&text, "collision").map_err(engine)?;
    let mut w = World::new(&scene).map_err(engine)?;
    let gap = |w: &World| {
        let p = &w.state().particles;
        p.x[1] - p.x[0] - 1.0
    };
    let mut touched = false;
    while !(touched && gap(&w) > 0.0) {
        touched |= gap(&w) <= 0.0;
        w.step().map_err(engine)?;
        if w.time() > 5.0 {
            return Err(StudyError::NeverSeparated { dt_fraction });
        }
    }
    let p = &w.state().particles;
    Ok(p.vx[1] - p.vx[0])
}

fn spread(values: &[f64]) -> f64 {
    shearcell_analysis::stats::sample_sd(values).unwrap_or(f64::NAN)
}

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

/// Each row's statistics over its seeds, and its errors against its knob's reference: the
/// finest dt and tolerance, the fixed dt, the default skin.
fn fill_errors(rows: &mut [Row]) {
    type Pick = fn(&Measured) -> Option<f64>;
    let picks: [Pick; 3] = [|m| m.phi_max, |m| m.mean_dilation_m, |m| m.dilatancy];
    for r in rows.iter_mut() {
        let ok: Vec<&Measured> = r.runs.iter().filter(|m| m.refused.is_none()).collect();
        r.cpu_s =
            (!ok.is_empty()).then(|| ok.iter().map(|m| m.cpu_s).sum::<f64>() / ok.len() as f64);
        for (k, pick) in picks.iter().enumerate() {
            let v: Vec<f64> = ok.iter().filter_map(|m| pick(m)).collect();
            let o = Observable {
                mean: (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64),
                spread: (v.len() > 1).then(|| spread(&v)),
                error: None,
            };
            match k {
                0 => r.phi = o,
                1 => r.dilation = o,
                _ => r.dilatancy = o,
            }
        }
    }
    for knob in [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin] {
        let reference = rows
            .iter()
            .find(|r| r.knob == knob && is_reference(rows, r))
            .cloned();
        let Some(reference) = reference else { continue };
        for r in rows.iter_mut().filter(|r| r.knob == knob) {
            r.restitution_error = r
                .restitution
                .zip(reference.restitution)
                .map(|(a, b)| (a - b).abs());
            for (k, pick) in picks.iter().enumerate() {
                // Pairs by seed (every row holds its runs in the grid's seed order), where both
                // runs finished.
                let pairs: Vec<(f64, f64)> = r
                    .runs
                    .iter()
                    .zip(&reference.runs)
                    .filter_map(|(m, twin)| Some((pick(m)?, pick(twin)?)))
                    .collect();
                let (scale, target) = match k {
                    0 => (Some(1.0), &mut r.phi),
                    1 => (reference.dilation.mean.map(f64::abs), &mut r.dilation),
                    _ => (reference.dilatancy.mean.map(f64::abs), &mut r.dilatancy),
                };
                target.error = scale
                    .filter(|s| *s > 0.0)
                    .and_then(|s| PairedError::from_pairs(&pairs, s));
            }
        }
    }
}

fn size_rows(
    settings: &[Setting],
    lookup: &dyn Fn(&str) -> Result<Measured>,
) -> Result<Vec<SizeRow>> {
    let mut sizes: Vec<usize> = settings
        .iter()
        .filter(|s| s.knob == Knob::Grains)
        .map(|s| s.grains)
        .collect();
    sizes.dedup();
    let mut out = Vec::new();
    for g in sizes {
        let mut ms = Vec::new();
        for s in settings
            .iter()
            .filter(|s| s.knob == Knob::Grains && s.grains == g)
        {
            ms.push(lookup(&s.id())?);
        }
        let ok: Vec<&Measured> = ms.iter().filter(|m| m.refused.is_none()).collect();
        let d: Vec<f64> = ok.iter().filter_map(|m| m.dilatancy).collect();
        let delta: Vec<f64> = ok.iter().filter_map(|m| m.mean_dilation_m).collect();
        let phi: Vec<f64> = ok.iter().filter_map(|m| m.phi_max).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let cpu_s: f64 = ms.iter().map(|m| m.cpu_s).sum();
        let se = spread(&d) / (d.len() as f64).sqrt();
        out.push(SizeRow {
            grains: g,
            runs: ms.len(),
            refused: ms.len() - ok.len(),
            cpu_s,
            dilatancy_mean: mean(&d),
            dilatancy_se: se,
            dilatancy_se_per_cpu_hour: se * (cpu_s / 3600.0).sqrt(),
            spread: [
                spread(&phi),
                spread(&delta) / mean(&delta).abs(),
                spread(&d) / mean(&d).abs(),
            ],
        });
    }
    Ok(out)
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.digits$e}"),
        _ => "-".to_string(),
    }
}

/// An error as the table says it: `ref`, `0`, `3.1e-3 ± 8.0e-4`, or `< 4.2e-3` (not resolved).
fn error_cell(e: Option<PairedError>, reference: bool) -> String {
    if reference {
        return "ref".into();
    }
    match e.map(|e| e.reading()) {
        None => "-".into(),
        Some(Reading::Zero) => "0".into(),
        Some(Reading::Resolved { value, se }) => format!("{value:.1e} ± {se:.0e}"),
        Some(Reading::Below(b)) if b.is_finite() => format!("< {b:.1e}"),
        Some(Reading::Below(_)) => "not resolved".into(),
    }
}

/// Whether `r` is its knob's reference: the default skin, the fixed dt, or the last (finest)
/// value of dt and tolerance, which are listed coarse to fine.
fn is_reference(rows: &[Row], r: &Row) -> bool {
    match r.knob {
        Knob::Skin => r.setting == "0.3",
        Knob::LoadDt => r.setting == "fixed",
        Knob::Grains => false,
        k => rows
            .iter()
            .rev()
            .find(|x| x.knob == k)
            .is_some_and(|x| x.setting == r.setting),
    }
}

/// What one effect costs per step on one scene.
#[derive(Debug, Clone, Serialize)]
pub struct EffectRow {
    /// The scene.
    pub scene: String,
    /// The effect.
    pub effect: &'static str,
    /// Whether the scene has it.
    pub present: bool,
    /// ns per particle-step of the scene as it is.
    pub as_is_ns: f64,
    /// With the effect switched (off where present, on where absent).
    pub switched_ns: f64,
    /// (with − without)/without: the median over adjacent pairs of segments.
    pub cost_fraction: f64,
    /// Its quartiles over the pairs: the machine's noise.
    pub cost_fraction_quartiles: [f64; 2],
}

/// The effect costs on the peer scene (settled once and cached under `out`) and on the base
/// scene (settled under its piston): full, the paper-size peer pack; quick, small packs.
fn effect_rows(settings: &[Setting], out: &Path, quick: bool) -> Result<Vec<EffectRow>> {
    use shearcell_sim::bench_scene;
    let engine = |scene: &str| {
        let scene = scene.to_string();
        move |source| StudyError::Effects {
            scene: scene.clone(),
            source: Box::new(source),
        }
    };
    let (per_species, steps, segments) = if quick {
        (50, 100, 3)
    } else {
        (2000, 2000, 11)
    };
    let peer_name = format!("peer ({} disks)", 2 * per_species);
    let cache = out.join(format!("peer-settled-{}.snap", 2 * per_species));
    eprintln!("study: effect costs on the {peer_name} scene…");
    let peer =
        bench_scene::settled_world(per_species, 1, Some(&cache)).map_err(engine(&peer_name))?;
    let mut rows = Vec::new();
    let mut push = |scene: &str, costs: Vec<bench_scene::EffectCost>| {
        for c in costs {
            rows.push(EffectRow {
                scene: scene.to_string(),
                effect: c.effect,
                present: c.present,
                as_is_ns: c.as_is_ns,
                switched_ns: c.switched_ns,
                cost_fraction: c.cost_fraction(),
                cost_fraction_quartiles: [c.cost_fraction[0], c.cost_fraction[2]],
            });
        }
    };
    push(
        &peer_name,
        bench_scene::effect_costs(&peer, steps, segments).map_err(engine(&peer_name))?,
    );
    if let Some(base) = settings.iter().find(|s| s.knob == Knob::Dt) {
        let base = Setting {
            dt_fraction: 1.0 / 50.0,
            ..base.clone()
        };
        let name = format!("base ({} disks)", 2 * base.grains);
        eprintln!("study: effect costs on the {name} scene…");
        let scene = Scene::from_spec(base.scene()?).map_err(engine(&name))?;
        let mut world = World::new(&scene).map_err(engine(&name))?;
        world.relax(1e-8, 1.0, 100.0).map_err(engine(&name))?;
        let steps = steps * per_species as u64 / (2 * base.grains as u64).max(1);
        push(
            &name,
            bench_scene::effect_costs(&world, steps.max(100), segments).map_err(engine(&name))?,
        );
    }
    Ok(rows)
}

/// The targets the budget table answers: D relative to its magnitude, Φ_1(P_max) absolute.
const D_TARGETS: [f64; 3] = [0.3, 0.1, 0.03];
const PHI_TARGETS: [f64; 3] = [1e-3, 3e-4, 1e-4];

/// A setting at R realizations, and what they cost.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The setting, as `knob = value`.
    pub setting: String,
    /// The systematic error it was charged.
    pub bias: f64,
    /// Realizations.
    pub realizations: u64,
    /// Their CPU time, s.
    pub cpu_s: f64,
}

/// What a target uncertainty costs.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// D (relative) or Φ_1(P_max).
    pub observable: &'static str,
    /// The standard uncertainty asked for.
    pub target: f64,
    /// The cheapest setting whose systematic error, as far as the study bounds it, leaves room
    /// for the target; None where every setting's bound exceeds it.
    pub certified: Option<Plan>,
    /// The smallest systematic error the study can certify for any setting.
    pub least_bias: f64,
    /// The cheapest setting if systematic errors are left out (what statistics alone cost; a
    /// lower bound where nothing is certified).
    pub statistics_only: Option<Plan>,
}

/// For each target, the setting that reaches it at the least CPU time: R realizations of
/// spread s reach √(b² + s²/R) ≤ u with b the setting's systematic error at most.
///
/// b is charged against the finest value of every knob, in quadrature: the setting's own knob's
/// paired error (its value + 2 se, or its bound), and on each other knob the base setting's
/// (every setting is the base but for one knob, so it shares the base's error there). A knob's
/// reference is charged 0 on its own knob only: the finest tolerance still runs at the base dt.
/// The sizes are charged the base's errors and nothing for their size: theirs is physics
/// (finite size, docs/results/convergence), not discretisation.
fn budgets(study: &Study) -> Vec<Budget> {
    let mut out = Vec::new();
    type Pick = fn(&Row) -> &Observable;
    let observables: [(&'static str, Pick, &[f64]); 2] = [
        ("D (relative)", |r: &Row| &r.dilatancy, &D_TARGETS),
        ("Φ_1(P_max)", |r: &Row| &r.phi, &PHI_TARGETS),
    ];
    let rows = &study.rows;
    for (name, pick, targets) in observables {
        let relative = name.starts_with('D');
        let own_bias = |r: &Row| -> f64 {
            if is_reference(rows, r) {
                0.0
            } else {
                pick(r).error.map_or(f64::INFINITY, |e| e.at_most())
            }
        };
        // The base setting's systematic error on each knob the study turns (unknown: infinite).
        let base_bias: Vec<(Knob, f64)> = [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin]
            .into_iter()
            .filter(|&k| rows.iter().any(|r| r.knob == k))
            .map(|k| {
                let b = rows
                    .iter()
                    .find(|r| r.knob == k && r.runs.first().is_some_and(|m| m.id == study.base_id))
                    .map_or(f64::INFINITY, own_bias);
                (k, b)
            })
            .collect();
        let elsewhere = |knob: Option<Knob>| -> f64 {
            base_bias
                .iter()
                .filter(|(k, _)| Some(*k) != knob)
                .map(|(_, b)| b * b)
                .sum()
        };
        // (setting, b, spread, CPU s of a run), every candidate.
        let mut candidates: Vec<(String, f64, f64, f64)> = Vec::new();
        for r in rows.iter().filter(|r| r.refused().is_none()) {
            let o = pick(r);
            let (Some(spread), Some(run_cpu_s), Some(mean)) = (o.spread, r.cpu_s, o.mean) else {
                continue;
            };
            let scale = if relative { mean.abs() } else { 1.0 };
            let bias = (own_bias(r).powi(2) + elsewhere(Some(r.knob))).sqrt();
            candidates.push((
                format!("{} = {}", r.knob.name(), r.setting),
                bias,
                spread / scale,
                run_cpu_s,
            ));
        }
        for s in &study.sizes {
            // The sizes' spread of D is relative already.
            let spread = if relative { s.spread[2] } else { s.spread[0] };
            if s.runs > s.refused && spread.is_finite() {
                candidates.push((
                    format!("{} disks per size", s.grains),
                    elsewhere(None).sqrt(),
                    spread,
                    s.cpu_s / s.runs as f64,
                ));
            }
        }
        let least_bias = candidates.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        for &u in targets {
            let cheapest = |charged: &dyn Fn(f64) -> f64| -> Option<Plan> {
                candidates
                    .iter()
                    .filter_map(|(setting, bias, spread, run_cpu_s)| {
                        let b = charged(*bias);
                        let r = realizations_for(u, b, *spread)?;
                        Some(Plan {
                            setting: setting.clone(),
                            bias: b,
                            realizations: r,
                            cpu_s: r as f64 * run_cpu_s,
                        })
                    })
                    .min_by(|a, b| a.cpu_s.total_cmp(&b.cpu_s))
            };
            out.push(Budget {
                observable: name,
                target: u,
                certified: cheapest(&|b| b),
                least_bias,
                statistics_only: cheapest(&|_| 0.0),
            });
        }
    }
    out
}

/// accuracy.md, accuracy.csv (a row per setting), accuracy_runs.csv (a row per run),
/// accuracy.json and the plots.
fn write(study: &mut Study, out: &Path) -> Result<()> {
    let seeds = study.rows.first().map_or(0, |r| r.runs.len());
    let mut md = format!(
        "# What accuracy costs\n\n`shearcell study accuracy`: study/base-scene.toml (200 disks) and the demo campaign's protocol \
         (one training cycle to P_max = 100 m g/d, then the shear at P_w = 5), one knob turned at a \
         time, every setting at the same {seeds} seeds. Errors are mean paired differences against the \
         knob's reference (the finest dt and tolerance, the fixed dt, the default skin 0.3) with their \
         standard error over the seeds; one below twice its standard error is not resolved and is \
         given as an upper bound, `< bound`. Restitution: the head-on collision of two disks at \
         unit speed (deterministic: one run). CPU time: the mean of a run, on its thread (`--jobs` and other work do not inflate it).\n\n\
         | knob | setting | runs | CPU [s] | e | \\|Δe\\| | Φ_1(P_max) | \\|ΔΦ\\| | ⟨δ⟩ [m] | \\|Δ⟨δ⟩\\|/⟨δ⟩ | D | \\|ΔD\\|/D |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "knob,setting,runs,refused,cpu_s,restitution,restitution_error,\
         phi_max,phi_spread,phi_error,phi_error_se,\
         mean_dilation_m,dilation_spread_m,dilation_error,dilation_error_se,\
         dilatancy,dilatancy_spread,dilatancy_error,dilatancy_error_se\n",
    );
    let mut runs_csv =
        String::from("knob,setting,id,cpu_s,phi_max,mean_dilation_m,dilatancy,refused\n");
    let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in &study.rows {
        let reference = is_reference(&study.rows, r);
        let refused = r.runs.iter().filter(|m| m.refused.is_some()).count();
        if let Some(why) = r.refused() {
            md.push_str(&format!(
                "| {} | {} | {} | - | {} | - | refused: {} | | | | | |\n",
                r.knob.name(),
                r.setting,
                r.runs.len(),
                fmt(r.restitution, 4),
                why.replace('|', "/")
            ));
        } else {
            md.push_str(&format!(
                "| {} | {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.knob.name(),
                r.setting,
                r.runs.len() - refused,
                if refused > 0 {
                    format!(" ({refused} refused)")
                } else {
                    String::new()
                },
                r.cpu_s.map_or("-".into(), |w| format!("{w:.1}")),
                fmt(r.restitution, 4),
                if reference && r.knob == Knob::Dt {
                    "ref".into()
                } else {
                    fmt(r.restitution_error, 1)
                },
                fmt(r.phi.mean, 5),
                error_cell(r.phi.error, reference),
                fmt(r.dilation.mean, 3),
                error_cell(r.dilation.error, reference),
                fmt(r.dilatancy.mean, 3),
                error_cell(r.dilatancy.error, reference),
            ));
        }
        let e = |x: &Observable| (o(x.error.map(|e| e.mean)), o(x.error.map(|e| e.se)));
        let (pe, pse) = e(&r.phi);
        let (de, dse) = e(&r.dilation);
        let (ke, kse) = e(&r.dilatancy);
        csv.push_str(&format!(
            "{:?},{},{},{refused},{},{},{},{},{},{pe},{pse},{},{},{de},{dse},{},{},{ke},{kse}\n",
            r.knob,
            r.setting,
            r.runs.len(),
            o(r.cpu_s),
            o(r.restitution),
            o(r.restitution_error),
            o(r.phi.mean),
            o(r.phi.spread),
            o(r.dilation.mean),
            o(r.dilation.spread),
            o(r.dilatancy.mean),
            o(r.dilatancy.spread),
        ));
        for m in &r.runs {
            runs_csv.push_str(&format!(
                "{:?},{},{},{},{},{},{},\"{}\"\n",
                r.knob,
                r.setting,
                m.id,
                m.cpu_s,
                o(m.phi_max),
                o(m.mean_dilation_m),
                o(m.dilatancy),
                m.refused.clone().unwrap_or_default().replace('"', "'")
            ));
        }
    }
    if let Some([phi, delta, d]) = study.floor {
        md.push_str(&format!(
            "\nSeed-to-seed spread at the base size: Φ_1(P_max) {phi:.1e}, ⟨δ⟩ {delta:.1e} \
             (relative), D {d:.1e} (relative). A paired error is resolved only where the setting \
             moves the mean by about {:.1} spreads or more ({seeds} seeds: 2 √(2/{seeds}), the \
             pairs' own spread being up to √2 of the seeds' once the runs decorrelate).\n",
            2.0 * (2.0 / seeds.max(1) as f64).sqrt()
        ));
    }
    md.push_str(
        "\n| disks per size | runs (seeds) | refused | CPU [s] | D (mean) | se(D) | se(D) for 1 CPU-hour |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for s in &study.sizes {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.3e} | {:.1e} | {:.1e} |\n",
            s.grains,
            s.runs,
            s.refused,
            s.cpu_s,
            s.dilatancy_mean,
            s.dilatancy_se,
            s.dilatancy_se_per_cpu_hour
        ));
    }
    study.budgets = budgets(study);
    md.push_str(
        "\n## What a target uncertainty costs\n\nFor each target standard uncertainty, the setting \
         that reaches it at the least CPU time: R realizations with √(b² + s²/R) ≤ target, s the \
         setting's seed-to-seed spread and b the most systematic error the study allows it, in \
         quadrature over the knobs: its own knob's paired error (value + 2 se, or the bound), and \
         on every other knob the base setting's, which it shares. A knob's reference is charged 0 \
         on its own knob only. Sizes are charged the base's errors and nothing for their size \
         (finite size is physics, not discretisation). Where no setting's b leaves room for the \
         target, nothing is certified at this study's resolution; the last columns then give what \
         statistics alone would cost (b left out), a lower bound.\n\n\
         | observable | target | certified: cheapest setting | b charged | realizations | CPU [s] | smallest b of any setting | statistics alone: cheapest setting | realizations | CPU [s] |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let sci = |v: f64| {
        if v == 0.0 {
            "0".to_string()
        } else if v.is_finite() {
            format!("{v:.1e}")
        } else {
            "unknown".to_string()
        }
    };
    for b in &study.budgets {
        let certified = b.certified.as_ref().map_or_else(
            || "none | | | ".to_string(),
            |p| {
                format!(
                    "{} | {} | {} | {:.0}",
                    p.setting,
                    sci(p.bias),
                    p.realizations,
                    p.cpu_s
                )
            },
        );
        let alone = b.statistics_only.as_ref().map_or_else(
            || "- | | ".to_string(),
            |p| format!("{} | {} | {:.0}", p.setting, p.realizations, p.cpu_s),
        );
        md.push_str(&format!(
            "| {} | {:.0e} | {certified} | {} | {alone} |\n",
            b.observable,
            b.target,
            sci(b.least_bias),
        ));
    }
    md.push_str(
        "\n## What each effect costs\n\nThe step on the same pack with one effect switched (off \
         where the scene has it, on where not), alternated segment by segment with the pack as it \
         is; wall clock, ns per particle-step, medians. The pack is held still (dt = 0), so every \
         stage does its full work on the same contacts in both: what is timed is the effect's \
         arithmetic, not the pack's response to losing it (a pack without its weight or its \
         friction opens and closes contacts). The cost is (with − without)/without over each \
         adjacent pair of segments: the median, and in brackets the quartiles, which are the \
         machine's noise. An absent effect is not computed at all: its cost is what switching \
         it on adds. Walls, the piston and the periodic boundary are geometry, counted in the \
         particles.\n\n\
         | scene | effect | in the scene | as is [ns] | switched [ns] | the effect costs [quartiles] |\n\
         |---|---|---|---|---|---|\n",
    );
    for e in &study.effects {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.1} | {:+.1}% [{:+.1}, {:+.1}] |\n",
            e.scene,
            e.effect,
            if e.present { "yes" } else { "no" },
            e.as_is_ns,
            e.switched_ns,
            100.0 * e.cost_fraction,
            100.0 * e.cost_fraction_quartiles[0],
            100.0 * e.cost_fraction_quartiles[1],
        ));
    }
    md.push_str(
        "\nPrecision: the engine computes in f64 only (no single-precision build to compare).\n",
    );
    let json_path = out.join("accuracy.json");
    let json = serde_json::to_string_pretty(&*study).map_err(json_error(&json_path))?;
    let files = [
        (out.join("accuracy.md"), md),
        (out.join("accuracy.csv"), csv),
        (out.join("accuracy_runs.csv"), runs_csv),
        (json_path, json),
    ];
    for (path, text) in &files {
        std::fs::write(path, text).map_err(write_error(path))?;
        study.files.push(path.clone());
    }
    type PickError = fn(&Row) -> Option<PairedError>;
    for (name, y, pick, floor) in [
        (
            "accuracy",
            "|ΔD| / D",
            (|r: &Row| r.dilatancy.error) as PickError,
            study.floor.map(|f| f[2]),
        ),
        (
            "accuracy_phi",
            "|ΔΦ_1(P_max)|",
            |r: &Row| r.phi.error,
            study.floor.map(|f| f[0]),
        ),
    ] {
        let series = tradeoff_series(study, |r| pick(r).map(|e| e.reading()));
        let plots = write_tradeoff_plot(&series, floor, y, out, name)
            .map_err(|message| StudyError::Plot { name, message })?;
        study.files.extend(plots);
    }
    // The restitution is deterministic: every nonzero error is resolved.
    let series = tradeoff_series(study, |r| {
        r.restitution_error.map(|e| {
            if e == 0.0 {
                Reading::Zero
            } else {
                Reading::Resolved { value: e, se: 0.0 }
            }
        })
    });
    let name = "accuracy_restitution";
    let plots = write_tradeoff_plot(&series, None, "|Δe| (head-on collision)", out, name)
        .map_err(|message| StudyError::Plot { name, message })?;
    study.files.extend(plots);
    Ok(())
}

/// Each knob's (CPU time, error) points for the trade-off plots; the references and exact
/// zeros are left out (a log axis cannot show 0).
fn tradeoff_series(
    study: &Study,
    reading: impl Fn(&Row) -> Option<Reading>,
) -> Vec<TradeoffSeries> {
    [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin]
        .iter()
        .map(|&k| TradeoffSeries {
            label: k.name().to_string(),
            points: study
                .rows
                .iter()
                .filter(|r| r.knob == k && r.refused().is_none() && !is_reference(&study.rows, r))
                .filter_map(|r| {
                    let cpu_s = r.cpu_s?;
                    let (error, se, resolved) = match reading(r)? {
                        Reading::Zero => return None,
                        Reading::Resolved { value, se } => (value, se, true),
                        Reading::Below(b) if b.is_finite() => (b, 0.0, false),
                        Reading::Below(_) => return None,
                    };
                    Some(TradeoffPoint {
                        cpu_s,
                        error,
                        se,
                        resolved,
                        label: r.setting.clone(),
                    })
                })
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect()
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
