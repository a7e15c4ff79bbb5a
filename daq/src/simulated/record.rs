//! Recording a simulation into the log: the run, sample, scene and protocol metadata of a
//! simulated run, the engine's diagnostics in SI, and the CSV export of its observables.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::cell::{Fidelity, SimulatedCell};
use shearcell_sim::{Observables, Scene, WallRole};

use crate::error::{DaqError, Result};
use shearcell_format::metadata::{RunMeta, SampleMeta, SourceText, PROTOCOL, SCENE};

use shearcell_format::messages::SimDiagnostics;
use shearcell_format::LogWriter;

/// The engine's observables as `/sim/diagnostics`, in SI, with the timestep `dt` in use (a
/// `dt_from_load` scene's changes; the scene's own is the one it started with).
pub fn diagnostics(scene: &Scene, obs: &Observables, dt: f64) -> SimDiagnostics {
    let u = &scene.spec.units;
    SimDiagnostics {
        t_s: u.t_s(obs.t),
        kinetic_energy_j: u.energy_j(obs.kinetic_energy),
        contacts: obs.contacts as u64,
        coordination: obs.coordination,
        max_overlap_m: u.length_m(obs.max_overlap),
        packing_fraction: obs.packing_fraction,
        dt_s: u.t_s(dt),
    }
}

/// What Φ needs, in SI: the `sample` metadata's fields, also handed to the live dashboard (the
/// format crate's, where the one formula is).
pub use shearcell_format::PhiGeometry;

/// The Φ geometry of a scene, as its engine counts Φ.
pub fn phi_geometry(scene: &Scene) -> PhiGeometry {
    let u = &scene.spec.units;
    let p = &scene.state.particles;
    PhiGeometry {
        grain_area_m2: u.length_m(1.0).powi(2)
            * p.radius[..p.n_grains]
                .iter()
                .map(|r| std::f64::consts::PI * r * r)
                .sum::<f64>(),
        free_width_m: u.length_m(free_width(scene)),
        gap_offset_m: u.length_m(gap_offset(scene)),
    }
}

/// The width between the side walls' inner faces (the cell's width when periodic), d: as the
/// engine's Φ counts it.
fn free_width(scene: &Scene) -> f64 {
    let body = |role| scene.state.body(role);
    match (body(WallRole::Left), body(WallRole::Right)) {
        (Some(l), Some(r)) => (r.x - r.mean_radius) - (l.x + l.mean_radius),
        _ => scene.config.width,
    }
}

/// The gap L_y (between the walls' centre lines) less the free height of the grains, d: the
/// mean radii of the top and bottom rows, as the engine's Φ counts it.
fn gap_offset(scene: &Scene) -> f64 {
    [WallRole::Top, WallRole::Bottom]
        .iter()
        .filter_map(|&role| scene.state.body(role))
        .map(|b| b.mean_radius)
        .sum()
}

/// Now, in ns since the Unix epoch (0 if the clock is before it).
pub fn unix_nanos_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// A protocol as recorded in the `protocol` metadata record: where it came from and its text.
pub struct ProtocolSource<'a> {
    /// File it was read from.
    pub source: &'a str,
    /// Its text (for a campaign's run, the protocol as that run executes it).
    pub text: &'a str,
}

/// Create the log of a run on the simulated rig at `path`, with its `run`, `sample`, `scene` and
/// (for a protocol run) `protocol` metadata, flushed: a run killed in its first second still
/// leaves a log naming itself. The run's id is the file's stem (`x.mcap.partial` is the run `x`).
pub fn create_run_log(
    path: &Path,
    scene: &Scene,
    scene_text: &str,
    protocol: Option<&ProtocolSource<'_>>,
) -> Result<LogWriter> {
    create_log_with(path, protocol, |log, run_id, start_unix_nanos| {
        write_run_metadata(
            log,
            Fidelity::Dem,
            scene,
            scene_text,
            run_id,
            start_unix_nanos,
        )
    })
}

/// Create the log of a protocol run on the simulated rig of `cell`, read from the file `source`
/// whose text is `text`: the DEM and analytic rigs record their scene (run, sample and scene
/// records); the kinematic rig, which simulates no pack, records the run and its file only.
pub fn create_cell_log(
    path: &Path,
    cell: &SimulatedCell,
    source: &str,
    text: &str,
    protocol: Option<&ProtocolSource<'_>>,
) -> Result<LogWriter> {
    create_log_with(path, protocol, |log, run_id, start_unix_nanos| match cell {
        SimulatedCell::Scene {
            fidelity,
            scene,
            text,
        } => write_run_metadata(log, *fidelity, scene, text, run_id, start_unix_nanos),
        SimulatedCell::Kinematic => {
            log.write_record(&run_meta(Fidelity::Kinematic, run_id, start_unix_nanos, ""))?;
            let record = SourceText {
                source: source.to_string(),
                text: text.to_string(),
            };
            Ok(log.write_metadata(SCENE, &record.to_entries())?)
        }
    })
}

/// The `run` record of a simulated run.
fn run_meta(fidelity: Fidelity, run_id: &str, start_unix_nanos: u64, notes: &str) -> RunMeta {
    RunMeta {
        id: run_id.to_string(),
        start_unix_nanos,
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        rig_backend: fidelity.backend().to_string(),
        operator: std::env::var("USER").unwrap_or_default(),
        notes: notes.to_string(),
    }
}

/// Create a run's log at `path`: `metadata` writes the records that say what ran (given the
/// run's id and start), then the protocol's record follows, and the file is flushed.
pub fn create_log_with(
    path: &Path,
    protocol: Option<&ProtocolSource<'_>>,
    metadata: impl FnOnce(&mut LogWriter, &str, u64) -> Result<()>,
) -> Result<LogWriter> {
    let start_unix_nanos = unix_nanos_now();
    let mut log = LogWriter::create(
        path,
        shearcell_format::LogOptions {
            start_unix_nanos,
            ..shearcell_format::LogOptions::default()
        },
    )?;
    let name = path
        .file_name()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let run_id = Path::new(name.trim_end_matches(".partial"))
        .file_stem()
        .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
    metadata(&mut log, &run_id, start_unix_nanos)?;
    if let Some(protocol) = protocol {
        let record = SourceText {
            source: protocol.source.to_string(),
            text: protocol.text.to_string(),
        };
        log.write_metadata(PROTOCOL, &record.to_entries())?;
    }
    log.flush()?;
    Ok(log)
}

/// Write the `run`, `sample` and `scene` metadata records of a simulated run.
pub fn write_run_metadata(
    w: &mut LogWriter,
    fidelity: Fidelity,
    scene: &Scene,
    scene_text: &str,
    run_id: &str,
    start_unix_nanos: u64,
) -> Result<()> {
    w.write_record(&run_meta(
        fidelity,
        run_id,
        start_unix_nanos,
        &scene.spec.name,
    ))?;
    let p = &scene.state.particles;
    let mut diameters: Vec<f64> = p.radius[..p.n_grains].iter().map(|r| 2.0 * r).collect();
    diameters.sort_by(f64::total_cmp);
    diameters.dedup();
    let u = &scene.spec.units;
    w.write_record(&SampleMeta {
        grains: Some(p.n_grains as u64),
        diameters_m: Some(diameters.iter().map(|d| u.length_m(*d)).collect()),
        friction_coefficient: Some(scene.config.law.mu),
        cell_width_m: Some(u.length_m(scene.config.width)),
        cell_height_m: Some(u.length_m(scene.config.height)),
        unit_length_m: Some(u.diameter_m),
        unit_mass_kg: Some(u.mass_kg),
        unit_time_s: Some(u.time_s()),
        ..SampleMeta::of_geometry(phi_geometry(scene), None)
    })?;
    let record = SourceText {
        source: scene.source.clone(),
        text: scene_text.to_string(),
    };
    Ok(w.write_metadata(SCENE, &record.to_entries())?)
}

/// DIR/observables.csv (the engine's observables in its own units, one row per sample),
/// line-buffered: every sample is on disk as soon as it is taken, so a run that is killed keeps
/// all samples up to then.
pub struct CsvSink {
    file: PathBuf,
    writer: std::io::LineWriter<std::fs::File>,
}

impl CsvSink {
    /// The file's name inside DIR.
    pub const FILE_NAME: &'static str = "observables.csv";

    /// Create DIR (if needed) and DIR/observables.csv with its header.
    pub fn create(dir: &Path) -> Result<CsvSink> {
        let io = |path: &Path| {
            let path = path.display().to_string();
            move |source| DaqError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let file = dir.join(Self::FILE_NAME);
        let f = std::fs::File::create(&file).map_err(io(&file))?;
        let mut sink = CsvSink {
            writer: std::io::LineWriter::new(f),
            file,
        };
        writeln!(sink.writer, "{}", Observables::CSV_HEADER).map_err(io(&sink.file))?;
        Ok(sink)
    }

    /// Append one sample.
    pub fn write(&mut self, obs: &Observables) -> Result<()> {
        let path = self.file.display().to_string();
        writeln!(self.writer, "{}", obs.csv_row()).map_err(|source| DaqError::Io { path, source })
    }

    /// Flush and close; returns the file written.
    pub fn finish(mut self) -> Result<PathBuf> {
        let path = self.file.display().to_string();
        self.writer
            .flush()
            .map_err(|source| DaqError::Io { path, source })?;
        Ok(self.file)
    }
}
