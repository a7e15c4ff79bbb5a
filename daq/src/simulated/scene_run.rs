//! `shearcell sim`: one scene run free (no protocol) on the simulated DEM rig for its
//! `[run] duration`, sampled every `sample_interval` into a CSV of observables and, through the
//! rig's devices at their rates, an MCAP log.

use std::path::Path;

use shearcell_sim::{Observables, Scene};

use super::SimulatedCell;

use crate::error::{DaqError, Result};
use crate::output::check_output;
use crate::run::executor;
use crate::run::protocol::Sampling;
use crate::run::rig::{Rig, Sample};
use crate::simulated::dem::DemRig;
use crate::simulated::record::{self, CsvSink};
use shearcell_format::LogWriter;

/// Where a scene run writes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outputs<'a> {
    /// The MCAP log, if any.
    pub log: Option<&'a Path>,
    /// The folder of the CSV of observables, if any.
    pub csv_dir: Option<&'a Path>,
    /// Replace existing outputs (never an input).
    pub force: bool,
}

/// What a scene run wrote, whether or not it ran to its end.
#[derive(Debug, Default)]
pub struct Written {
    /// Each file written, with what it holds (e.g. "run.mcap (1234 messages)").
    pub files: Vec<String>,
}

/// A scene run that ran to its end.
#[derive(Debug)]
pub struct SceneRun {
    /// The files written.
    pub written: Written,
    /// The last observables, as one line with the pressures also in SI.
    pub summary: String,
}

/// A scene run that failed: what it wrote anyway (every sample taken so far stays readable) and
/// its errors, the run's own first.
#[derive(Debug)]
pub struct SceneRunFailure {
    /// The files written.
    pub written: Written,
    /// The run's failure first, then the sinks' (none of them lost).
    pub errors: Vec<DaqError>,
    /// Whether the run had started (false: its inputs or outputs were refused).
    pub started: bool,
}

impl From<DaqError> for SceneRunFailure {
    fn from(e: DaqError) -> Self {
        SceneRunFailure {
            written: Written::default(),
            errors: vec![e],
            started: false,
        }
    }
}

/// The sample times k × `interval` (nothing drifts) up to and including `duration`, counted ahead
/// so that a run too short for one step still ends.
fn sample_count(duration: f64, interval: f64) -> u64 {
    if duration <= 0.0 {
        0
    } else if interval >= duration {
        1
    } else {
        // A quotient a rounding above a whole number (3 × 0.1 / 0.1) is that number.
        (duration / interval - 1e-9).ceil() as u64
    }
}

/// Run the scene file `path` for its duration; `progress` is told the time reached and the
/// duration, in the engine's units.
pub fn run_scene(
    path: &Path,
    outputs: Outputs<'_>,
    progress: &mut dyn FnMut(f64, f64),
) -> std::result::Result<SceneRun, SceneRunFailure> {
    if let Some(out) = outputs.log {
        check_output(out, &[path], outputs.force)?;
    }
    if let Some(dir) = outputs.csv_dir {
        check_output(&dir.join(CsvSink::FILE_NAME), &[path], outputs.force)?;
    }
    // A simulated rig's file runs its scene on the engine, whatever fidelity its [rig] names.
    let (scene, text) = match super::cell::load(path)? {
        SimulatedCell::Scene { scene, text, .. } => (*scene, text),
        SimulatedCell::Kinematic => {
            return Err(DaqError::invalid(
                &path.display().to_string(),
                "rig.fidelity",
                "the kinematic rig simulates no pack: there is no scene to run (try `shearcell run --rig sim`)",
            )
            .into())
        }
    };
    // The run goes through the simulated rig: the log gets the cell's devices at their rates.
    let mut rig = DemRig::free(scene.clone(), Sampling::default())?;
    let mut csv = outputs.csv_dir.map(CsvSink::create).transpose()?;
    let mut log = match outputs.log {
        Some(file) => Some((file, record::create_run_log(file, &scene, &text, None)?)),
        None => None,
    };
    let mut sink_errors: Vec<DaqError> = Vec::new();
    let mut last = rig.observe();
    let result = advance_all(
        &scene,
        &mut rig,
        &mut last,
        &mut |obs| {
            if let Some(c) = csv.as_mut() {
                if let Err(e) = c.write(obs) {
                    // One CSV error is enough: the rest would say the same.
                    if sink_errors.is_empty() {
                        sink_errors.push(e);
                    }
                }
            }
        },
        log.as_mut().map(|(_, w)| w),
        progress,
    );
    // Whatever happened, close both sinks: every sample taken so far stays readable.
    let mut errors: Vec<DaqError> = result.err().into_iter().collect();
    errors.append(&mut sink_errors);
    let mut written = Written::default();
    if let Some(c) = csv {
        match c.finish() {
            Ok(file) => written.files.push(file.display().to_string()),
            Err(e) => errors.push(e),
        }
    }
    if let Some((file, w)) = log {
        match w.finish() {
            Ok(summary) => written.files.push(format!(
                "{} ({} messages)",
                file.display(),
                summary.messages
            )),
            Err(e) => errors.push(e.into()),
        }
    }
    if errors.is_empty() {
        Ok(SceneRun {
            written,
            summary: last.summary(&scene.spec.units),
        })
    } else {
        Err(SceneRunFailure {
            written,
            errors,
            started: true,
        })
    }
}

/// Step the rig through every sample time, handing each sample's observables to `sample` and
/// the devices' samples to `log`.
fn advance_all(
    scene: &Scene,
    rig: &mut DemRig,
    last: &mut Observables,
    sample: &mut dyn FnMut(&Observables),
    mut log: Option<&mut LogWriter>,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<()> {
    let units = scene.spec.units;
    let duration = scene.spec.run.duration;
    let interval = scene.spec.run.sample_interval;
    let mut record = |s: &Sample| match log.as_deref_mut() {
        Some(w) => executor::record(w, s),
        None => Ok(()),
    };
    sample(last);
    for k in 1..=sample_count(duration, interval) {
        let next = (k as f64 * interval).min(duration);
        rig.advance(units.t_s(next - last.t), &mut record)?;
        *last = rig.observe();
        sample(last);
        progress(last.t, duration);
    }
    // The last partial batch of the displacement sensor.
    rig.flush(&mut record)
}

#[cfg(test)]
mod tests {
    use super::sample_count;

    #[test]
    fn samples_are_counted_ahead_and_end_at_the_duration() {
        assert_eq!(sample_count(0.0, 0.1), 0);
        assert_eq!(sample_count(5e-324, 0.1), 1);
        assert_eq!(sample_count(1.0, 0.1), 10);
        assert_eq!(sample_count(1.05, 0.1), 11);
        assert_eq!(sample_count(0.05, 0.1), 1);
        assert_eq!(sample_count(0.7, 0.1), 7);
        assert_eq!(sample_count(0.3, 0.1), 3);
    }
}
