//! `shearcell study accuracy`: what each accuracy knob costs in wall time and buys in error, on
//! the paper's protocol (study/base-scene.toml, 200 disks, and the demo campaign's protocol: one
//! training cycle then the shear) and on the head-on collision:
//! - dt as a fraction of the collision time (1/10 … 1/200): restitution, Φ_1(P_max), ⟨δ⟩, D;
//! - the equilibrium tolerance (kinetic energy per grain, 1e-6 … 1e-10 m g d);
//! - the Verlet skin (a correct skin changes the time, never the result: the errors are 0);
//! - the number of disks: the statistical error of D per CPU-hour, over seeds;
//! - the precision: the engine computes in f64 only, so there is nothing to compare.
//!
//! Errors are against the finest setting of the same knob (the skin's: the default). A DEM
//! pack is chaotic: any change of dt gives another realization, so the seed-to-seed spread at
//! the base size is reported beside the errors as the floor below which an error is noise.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use shearcell_analysis::plot::{write_tradeoff_plot, TradeoffSeries};
use shearcell_daq::run::protocol::{self, Criterion, ProtocolSpec};
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::record::{create_run_log, ProtocolSource};
use shearcell_sim::scene::spec::{EffectSpec, SceneSpec};
use shearcell_sim::{Scene, World};

use crate::error::{Result, StudyError};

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
    /// Runs at once (1: each run's wall time is its own).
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
    grains: usize,
    seed: u64,
}

impl Setting {
    /// A name that says every value, so that runs shared by knobs are run once.
    fn id(&self) -> String {
        format!(
            "dt{:.4}-ke{:.0e}-skin{}-g{}-s{}",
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
    /// Wall time of the protocol run, s.
    pub wall_s: f64,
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
    /// A setting that could not run (or did not finish) after `wall_s`, and why.
    fn refused(id: &str, wall_s: f64, why: String) -> Measured {
        Measured {
            id: id.to_string(),
            wall_s,
            phi_max: None,
            mean_dilation_m: None,
            dilatancy: None,
            refused: Some(why),
        }
    }
}

/// One row of the study: a setting, what it measured, its errors against its knob's reference.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The knob turned.
    pub knob: Knob,
    /// The setting, as the table says it.
    pub setting: String,
    /// The seed.
    pub seed: u64,
    /// What the protocol run measured.
    pub measured: Measured,
    /// The head-on collision's restitution at this dt (the dt rows).
    pub restitution: Option<f64>,
    /// |e − e_ref|.
    pub restitution_error: Option<f64>,
    /// |Φ − Φ_ref|.
    pub phi_error: Option<f64>,
    /// |⟨δ⟩ − ⟨δ⟩_ref| / |⟨δ⟩_ref|.
    pub dilation_error: Option<f64>,
    /// |D − D_ref| / |D_ref|.
    pub dilatancy_error: Option<f64>,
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
    /// Their total wall time, s.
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
    /// dt, tolerance and skin rows.
    pub rows: Vec<Row>,
    /// One row per system size.
    pub sizes: Vec<SizeRow>,
    /// The seed-to-seed spread at the base size: Φ (absolute), ⟨δ⟩ and D (relative).
    pub floor: Option<[f64; 3]>,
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
    /// Verlet skin, d.
    skin: &'static [f64],
    /// Disks per size.
    grains: &'static [usize],
    /// Seeds of each size.
    seeds: &'static [u64],
}

const FULL: Grid = Grid {
    dt: &[10.0, 20.0, 50.0, 100.0, 200.0],
    tolerance: &[1e-6, 1e-7, 1e-8, 1e-9, 1e-10],
    skin: &[0.1, 0.3, 1.0],
    grains: &[50, 100, 200],
    seeds: &[1, 2, 3],
};

const QUICK: Grid = Grid {
    dt: &[20.0, 50.0],
    tolerance: &[1e-7, 1e-9],
    skin: &[0.1, 0.3],
    grains: &[10, 20],
    seeds: &[1, 2],
};

/// The settings of a study.
fn settings(quick: bool) -> Vec<Setting> {
    let base = Setting {
        knob: Knob::Dt,
        label: String::new(),
        dt_fraction: 1.0 / 50.0,
        tolerance_mgd: 1e-9,
        skin: 0.3,
        grains: if quick { 20 } else { 100 },
        seed: 1,
    };
    let grid = if quick { &QUICK } else { &FULL };
    let (dts, tols, skins, sizes, seeds) =
        (grid.dt, grid.tolerance, grid.skin, grid.grains, grid.seeds);
    let mut out = Vec::new();
    for &d in dts {
        out.push(Setting {
            knob: Knob::Dt,
            label: format!("1/{d}"),
            dt_fraction: 1.0 / d,
            ..base.clone()
        });
    }
    for &t in tols {
        out.push(Setting {
            knob: Knob::Tolerance,
            label: format!("{t:.0e}"),
            tolerance_mgd: t,
            ..base.clone()
        });
    }
    for &s in skins {
        out.push(Setting {
            knob: Knob::Skin,
            label: format!("{s}"),
            skin: s,
            ..base.clone()
        });
    }
    for &g in sizes {
        for &seed in seeds {
            out.push(Setting {
                knob: Knob::Grains,
                label: format!("{g}"),
                grains: g,
                seed,
                ..base.clone()
            });
        }
    }
    out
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
    let started = Instant::now();
    let run = shearcell_daq::run::executor::execute(&protocol, &mut rig, &mut log);
    let wall_s = started.elapsed().as_secs_f64();
    log.finish()
        .map_err(|e| daq_error(id)(shearcell_daq::DaqError::from(e)))?;
    if let Err(e) = run {
        // An unstable run is a result of the study, not its failure.
        return Ok(Measured::refused(id, wall_s, e.to_string()));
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
        wall_s,
        phi_max: r.phi_at_max.iter().find(|(n, _)| *n == 1).map(|(_, p)| *p),
        mean_dilation_m: shear.map(|s| s.mean_dilation_m),
        dilatancy: shear.map(|s| s.phi_before / s.phi_sheared - 1.0),
        refused: None,
    })
}

/// The restitution of a head-on collision of two unit disks at unit speed, the demo's contact
/// law, dt = `dt_fraction` × the collision time; and the wall time it took.
fn restitution(dt_fraction: f64) -> Result<(f64, f64)> {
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
    let started = Instant::now();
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
    Ok((p.vx[1] - p.vx[0], started.elapsed().as_secs_f64()))
}

fn spread(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    if values.len() < 2 {
        return f64::NAN;
    }
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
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
    let results = shearcell_daq::campaign::pool::run_each(&distinct, options.jobs, |s| {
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
    let mut rows = Vec::new();
    for s in settings.iter().filter(|s| s.knob != Knob::Grains) {
        let (e, _) = if s.knob == Knob::Dt {
            let (e, t) = restitution(s.dt_fraction)?;
            (Some(e), t)
        } else {
            (None, 0.0)
        };
        rows.push(Row {
            knob: s.knob,
            setting: s.label.clone(),
            seed: s.seed,
            measured: lookup(&s.id())?,
            restitution: e,
            restitution_error: None,
            phi_error: None,
            dilation_error: None,
            dilatancy_error: None,
        });
    }
    fill_errors(&mut rows);
    let sizes = size_rows(&settings, &lookup)?;
    let base_grains = if options.quick { 20 } else { 100 };
    let floor = sizes
        .iter()
        .find(|s| s.grains == base_grains)
        .map(|s| s.spread);
    let mut study = Study {
        rows,
        sizes,
        floor,
        files: Vec::new(),
    };
    write(&mut study, out)?;
    Ok(study)
}

/// Each row's errors against its knob's reference: the finest dt and tolerance, the default
/// skin.
fn fill_errors(rows: &mut [Row]) {
    for knob in [Knob::Dt, Knob::Tolerance, Knob::Skin] {
        let reference = match knob {
            Knob::Skin => rows.iter().find(|r| r.knob == knob && r.setting == "0.3"),
            // The settings are listed coarse to fine.
            _ => rows.iter().rev().find(|r| r.knob == knob),
        }
        .cloned();
        let Some(reference) = reference else { continue };
        let m0 = &reference.measured;
        for r in rows.iter_mut().filter(|r| r.knob == knob) {
            let m = &r.measured;
            let abs = |a: Option<f64>, b: Option<f64>| Some((a? - b?).abs());
            let rel = |a: Option<f64>, b: Option<f64>| Some((a? - b?).abs() / b?.abs());
            r.restitution_error = abs(r.restitution, reference.restitution);
            r.phi_error = abs(m.phi_max, m0.phi_max);
            r.dilation_error = rel(m.mean_dilation_m, m0.mean_dilation_m);
            r.dilatancy_error = rel(m.dilatancy, m0.dilatancy);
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
        let cpu_s: f64 = ms.iter().map(|m| m.wall_s).sum();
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

/// accuracy.md, accuracy.csv, accuracy.json and the plots.
fn write(study: &mut Study, out: &Path) -> Result<()> {
    let mut md = String::from(
        "# What accuracy costs\n\n`shearcell study accuracy`: study/base-scene.toml (200 disks) and the demo campaign's protocol \
         (one training cycle to P_max = 100 m g/d, then the shear at P_w = 5), one knob turned at a \
         time; errors against the knob's finest setting (the skin's: the default 0.3). \
         Restitution: the head-on collision of two disks at unit speed.\n\n\
         | knob | setting | wall [s] | e | \\|Δe\\| | Φ_1(P_max) | \\|ΔΦ\\| | ⟨δ⟩ [m] | \\|Δ⟨δ⟩\\|/⟨δ⟩ | D | \\|ΔD\\|/D |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "knob,setting,seed,id,wall_s,restitution,restitution_error,phi_max,phi_error,mean_dilation_m,dilation_error,dilatancy,dilatancy_error,refused\n",
    );
    for r in &study.rows {
        let m = &r.measured;
        if let Some(why) = &m.refused {
            md.push_str(&format!(
                "| {} | {} | - | {} | - | refused: {} | | | | | |\n",
                r.knob.name(),
                r.setting,
                fmt(r.restitution, 4),
                why.replace('|', "/")
            ));
        } else {
            md.push_str(&format!(
                "| {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.knob.name(),
                r.setting,
                m.wall_s,
                fmt(r.restitution, 4),
                fmt(r.restitution_error, 1),
                fmt(m.phi_max, 5),
                fmt(r.phi_error, 1),
                fmt(m.mean_dilation_m, 3),
                fmt(r.dilation_error, 1),
                fmt(m.dilatancy, 3),
                fmt(r.dilatancy_error, 1),
            ));
        }
        let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        csv.push_str(&format!(
            "{:?},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"\n",
            r.knob,
            r.setting,
            r.seed,
            m.id,
            m.wall_s,
            o(r.restitution),
            o(r.restitution_error),
            o(m.phi_max),
            o(r.phi_error),
            o(m.mean_dilation_m),
            o(r.dilation_error),
            o(m.dilatancy),
            o(r.dilatancy_error),
            m.refused.clone().unwrap_or_default().replace('"', "'")
        ));
    }
    if let Some([phi, delta, d]) = study.floor {
        md.push_str(&format!(
            "\nSeed-to-seed spread at the base size (the floor below which an error is a different \
             realization, not a discretisation error): Φ_1(P_max) {phi:.1e}, ⟨δ⟩ {delta:.1e} \
             (relative), D {d:.1e} (relative).\n"
        ));
    }
    md.push_str(
        "\n| disks per size | runs (seeds) | refused | wall [s] | D (mean) | se(D) | se(D) for 1 CPU-hour |\n\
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
    md.push_str(
        "\nPrecision: the engine computes in f64 only (no single-precision build to compare).\n",
    );
    let json_path = out.join("accuracy.json");
    let json = serde_json::to_string_pretty(&*study).map_err(json_error(&json_path))?;
    let files = [
        (out.join("accuracy.md"), md),
        (out.join("accuracy.csv"), csv),
        (json_path, json),
    ];
    for (path, text) in &files {
        std::fs::write(path, text).map_err(write_error(path))?;
        study.files.push(path.clone());
    }
    for (name, y, pick, floor) in [
        (
            "accuracy",
            "|ΔD| / D",
            (|r: &Row| r.dilatancy_error) as fn(&Row) -> Option<f64>,
            study.floor.map(|f| f[2]),
        ),
        (
            "accuracy_phi",
            "|ΔΦ_1(P_max)|",
            |r: &Row| r.phi_error,
            study.floor.map(|f| f[0]),
        ),
        (
            "accuracy_restitution",
            "|Δe| (head-on collision)",
            |r: &Row| r.restitution_error,
            None,
        ),
    ] {
        let series: Vec<TradeoffSeries> = [Knob::Dt, Knob::Tolerance, Knob::Skin]
            .iter()
            .map(|&k| TradeoffSeries {
                label: k.name().to_string(),
                points: study
                    .rows
                    .iter()
                    .filter(|r| r.knob == k && r.measured.refused.is_none())
                    .filter_map(|r| Some((r.measured.wall_s, pick(r)?, r.setting.clone())))
                    .collect(),
            })
            .filter(|s: &TradeoffSeries| !s.points.is_empty())
            .collect();
        let plots = write_tradeoff_plot(&series, floor, y, out, name)
            .map_err(|message| StudyError::Plot { name, message })?;
        study.files.extend(plots);
    }
    Ok(())
}
