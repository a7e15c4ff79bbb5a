//! One campaign task: a trajectory's training (with its snapshots), or one shear measurement
//! branching from a snapshot. Each writes its log and a JSON summary of what the run measured
//! directly (the analysis computes the rest from the logs).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use shearcell_sim::Snapshot;

use super::checkpoint::{continue_log, Checkpoint};
use super::layout::{self, Layout};
use super::{Campaign, Measurement, Trajectory};
use shearcell_daq::error::{DaqError, Result};
use shearcell_daq::run::executor::Execution;
use shearcell_daq::run::protocol::{PhaseKind, Protocol};
use shearcell_daq::run::rig::Rig;
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::recording::{Recording, RigStart};
use shearcell_format::metadata::{CampaignMeta, CampaignTask};
use shearcell_format::LogWriter;

/// One training cycle at its two turning points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleSummary {
    /// The cycle, from 1.
    pub cycle: u32,
    /// L_y holding P_max, m.
    pub gap_at_max_m: f64,
    /// Φ holding P_max.
    pub packing_fraction_at_max: Option<f64>,
    /// L_y after decompression to 0, m.
    pub gap_unloaded_m: f64,
    /// Φ after decompression.
    pub packing_fraction_unloaded: Option<f64>,
}

/// What a training trajectory measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Its cycles in order.
    pub cycles: Vec<CycleSummary>,
    /// Pressure steps held.
    pub steps: usize,
    /// Steps whose equilibrium criterion timed out.
    pub unsettled_steps: usize,
    /// The rig's clock at the end, s.
    pub rig_time_s: f64,
    /// Wall-clock time the task took, s.
    pub wall_time_s: f64,
}

/// What a shear measurement did and cost. What it measured over the averaging window (⟨δ⟩,
/// Φ*_n, D_n) is the analysis's to say, from the log (`shearcell analyze`), by the format's one
/// estimator ([`shearcell_format::window`]); summaries written before this had those three
/// fields too, computed another way, and still read (serde skips them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementSummary {
    /// L_y(0), the gap when shear started, m.
    pub shear_gap_m: f64,
    /// Φ_n(P_w): the packing fraction at P_w before shear.
    pub packing_fraction_before_shear: Option<f64>,
    /// Pressure steps held (the compression to P_w).
    pub steps: usize,
    /// Steps whose equilibrium criterion timed out.
    pub unsettled_steps: usize,
    /// Wall-clock time the task took, s.
    pub wall_time_s: f64,
}

fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DaqError + '_ {
    move |source| DaqError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write a summary as pretty JSON through its `.partial`.
fn write_summary<T: Serialize>(path: &std::path::Path, summary: &T) -> Result<()> {
    let text = serde_json::to_vec_pretty(summary).map_err(|e| DaqError::Message {
        path: path.display().to_string(),
        topic: "summary".to_string(),
        message: e.to_string(),
    })?;
    layout::write_atomically(path, &text)
}

/// Read a task's summary back.
pub(crate) fn read_summary<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    serde_json::from_slice(&bytes).map_err(|e| DaqError::Message {
        path: path.display().to_string(),
        topic: "summary".to_string(),
        message: e.to_string(),
    })
}

/// The campaign metadata record of a task's log.
fn campaign_metadata(c: &Campaign, t: &Trajectory, m: Option<&Measurement>) -> CampaignMeta {
    CampaignMeta {
        name: c.spec.name.clone(),
        file: c.file.display().to_string(),
        trajectory: t.id.clone(),
        realization: t.realization,
        seed: t.seed,
        friction_coefficient: t.friction,
        task: match m {
            Some(m) => CampaignTask::Measurement {
                id: m.id.clone(),
                n: m.n,
                shear_rate_per_s: m.shear_rate_per_s,
                working_pressure_n_per_m: m.working_pressure_n_per_m,
            },
            None => CampaignTask::Training { cycles: t.cycles },
        },
    }
}

/// Start a task's recording (its log at the `.partial`, with the scene and protocol as this task
/// runs them and the campaign's record) on the rig from `start`.
pub(crate) fn open_recording(
    c: &Campaign,
    t: &Trajectory,
    protocol: Protocol,
    path: &std::path::Path,
    m: Option<&Measurement>,
    start: RigStart,
) -> Result<Recording> {
    Recording::create(
        path,
        c.scene(t)?,
        protocol,
        &c.protocol_file.display().to_string(),
        start,
        |log| Ok(log.write_record(&campaign_metadata(c, t, m))?),
    )
}

/// How a training task began.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// From the beginning: no checkpoint.
    Fresh,
    /// From its checkpoint after this many cycles.
    Resumed {
        /// Cycles done before.
        after_cycles: u32,
    },
    /// From the beginning, its checkpoint unusable (why).
    Restarted {
        /// What was wrong with the checkpoint or the log it continues.
        why: String,
    },
}

/// Where a training stops early: after the checkpoint of this cycle, its log left unfinished as
/// a killed task leaves it (what the resume's test interrupts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StopAfter(pub u32);

/// Run a trajectory's training: its log, a snapshot after each cycle a measurement branches
/// from, a checkpoint after the preparation and after every cycle, and its summary. A training
/// that finds its checkpoint (and the log it left) goes on from there
/// ([`super::checkpoint`]): its log, snapshots and summary are the uninterrupted training's
/// (the summary's wall time counts the attempts' work up to their checkpoints).
pub fn train(c: &Campaign, t: &Trajectory, out: &Layout) -> Result<(TrainingSummary, Start)> {
    match train_until(c, t, out, None)? {
        (Some(summary), start) => Ok((summary, start)),
        (None, _) => Err(DaqError::Rig {
            message: format!("the training of {} stopped early", t.id),
        }),
    }
}

/// [`train`], stopping after the checkpoint of cycle `stop` (no summary then) if given.
pub fn train_until(
    c: &Campaign,
    t: &Trajectory,
    out: &Layout,
    stop: Option<StopAfter>,
) -> Result<(Option<TrainingSummary>, Start)> {
    let started = Instant::now();
    let protocol = c.training_protocol(t)?;
    let path = out.training_log(t);
    let checkpoint_file = out.checkpoint(t);
    let (mut rec, mut run, done, wall_before, start) = match resume(c, t, &path, &checkpoint_file)?
    {
        Ok((log, k)) => {
            let after_cycles = k.cycles;
            let rec = Recording::continued(log, c.scene(t)?, protocol, k.rig)?;
            (
                rec,
                k.run,
                Some(k.cycles),
                k.wall_time_s,
                Start::Resumed { after_cycles },
            )
        }
        Err(why) => {
            let rec = open_recording(c, t, protocol, &path, None, RigStart::Fresh)?;
            let start = why.map_or(Start::Fresh, |why| Start::Restarted { why });
            (rec, Execution::default(), None, 0.0, start)
        }
    };
    let snapshot = |rig: &DemRig, cycles: u32| -> Result<()> {
        if !t.snapshot_cycles.contains(&cycles) {
            return Ok(());
        }
        let file = out.snapshot(t, cycles);
        rig.snapshot()
            .save(&layout::partial(&file))
            .map_err(DaqError::engine(&t.id))?;
        layout::commit(&file)
    };
    let end = Campaign::branch_phase(t.cycles);
    let first = done.map_or(0, Campaign::branch_phase);
    let result = (|| -> Result<bool> {
        for k in first..end {
            rec.execute(k..k + 1, &mut run)?;
            let phase = &rec.protocol.plan[k];
            let cycles = match phase.kind {
                PhaseKind::Prepare => 0,
                PhaseKind::Decompress => phase.cycle,
                _ => continue,
            };
            snapshot(&rec.rig, cycles)?;
            // What the checkpoint counts must be in the file before the checkpoint exists.
            rec.log.flush()?;
            Checkpoint {
                cycles,
                log_written: rec.log.written(),
                log_start_unix_nanos: rec.log.start_unix_nanos(),
                wall_time_s: wall_before + started.elapsed().as_secs_f64(),
                run: run.clone(),
                rig: rec.rig.checkpoint()?,
            }
            .save(&checkpoint_file)?;
            if stop == Some(StopAfter(cycles)) {
                return Ok(false);
            }
        }
        Ok(true)
    })();
    match result {
        Ok(false) => {
            rec.abandon();
            return Ok((None, start));
        }
        Ok(true) => {}
        Err(e) => {
            // What was recorded stays readable (as .partial).
            let _ = rec.finish();
            return Err(e);
        }
    }
    let rig_time_s = rec.rig.time_s();
    rec.finish()?;
    let summary = TrainingSummary {
        cycles: cycle_summaries(&run),
        steps: run.steps,
        unsettled_steps: run.unsettled_steps,
        rig_time_s,
        wall_time_s: wall_before + started.elapsed().as_secs_f64(),
    };
    write_summary(&Layout::summary(&path), &summary)?;
    layout::commit(&path)?;
    // Done: the checkpoint has served (a stale one is never used: the training is skipped).
    let _ = std::fs::remove_file(&checkpoint_file);
    Ok((Some(summary), start))
}

/// The log and checkpoint a killed training left, if they make a start: `Err(None)` where there
/// is no checkpoint, `Err(Some(why))` where it cannot be used.
#[allow(clippy::type_complexity)]
fn resume(
    c: &Campaign,
    t: &Trajectory,
    path: &std::path::Path,
    checkpoint_file: &std::path::Path,
) -> Result<std::result::Result<(LogWriter, Checkpoint), Option<String>>> {
    if !checkpoint_file.is_file() {
        return Ok(Err(None));
    }
    let k = match Checkpoint::load(checkpoint_file) {
        Ok(k) if k.cycles <= t.cycles => k,
        Ok(k) => {
            return Ok(Err(Some(format!(
                "{}: after {} cycles, but {} trains {}",
                checkpoint_file.display(),
                k.cycles,
                c.file.display(),
                t.cycles
            ))))
        }
        Err(why) => return Ok(Err(Some(why))),
    };
    Ok(match continue_log(&layout::partial(path), &k)? {
        Ok(log) => Ok((log, k)),
        Err(why) => Err(Some(why)),
    })
}

/// Each cycle's last compression step (holding P_max) and last decompression step.
fn cycle_summaries(run: &Execution) -> Vec<CycleSummary> {
    let last = |kind: PhaseKind, cycle: u32| {
        run.step_records
            .iter()
            .rfind(|r| r.kind == kind && r.cycle == cycle)
    };
    let cycles = run.step_records.iter().map(|r| r.cycle).max().unwrap_or(0);
    (1..=cycles)
        .filter_map(|cycle| {
            let at_max = last(PhaseKind::Compress, cycle)?;
            let unloaded = last(PhaseKind::Decompress, cycle)?;
            Some(CycleSummary {
                cycle,
                gap_at_max_m: at_max.gap_m,
                packing_fraction_at_max: at_max.packing_fraction,
                gap_unloaded_m: unloaded.gap_m,
                packing_fraction_unloaded: unloaded.packing_fraction,
            })
        })
        .collect()
}

/// Run one shear measurement from its trajectory's snapshot: its log and its summary.
pub fn measure(c: &Campaign, m: &Measurement, out: &Layout) -> Result<MeasurementSummary> {
    let started = Instant::now();
    let t = &c.trajectories[m.trajectory];
    let protocol = c.measurement_protocol(m)?;
    let snapshot_file = out.snapshot(t, m.n - 1);
    if !snapshot_file.is_file() {
        return Err(DaqError::invalid(
            &snapshot_file.display().to_string(),
            "snapshot",
            format!(
                "missing: the training of {} has not run (or not finished) yet",
                t.id
            ),
        ));
    }
    let snapshot = Snapshot::load(&snapshot_file).map_err(DaqError::engine(&m.id))?;
    let path = out.run_log(m);
    let phases = Campaign::branch_phase(m.n - 1)..protocol.plan.len();
    let mut rec = open_recording(c, t, protocol, &path, Some(m), RigStart::Snapshot(snapshot))?;
    let mut run = Execution::default();
    let result = rec.execute(phases, &mut run);
    let finished = rec.finish();
    result?;
    finished?;
    let before = run
        .step_records
        .iter()
        .rfind(|r| r.kind == PhaseKind::CompressToWorking)
        .and_then(|r| r.packing_fraction);
    let summary = MeasurementSummary {
        shear_gap_m: run.shear_gap_m,
        packing_fraction_before_shear: before,
        steps: run.steps,
        unsettled_steps: run.unsettled_steps,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    write_summary(&Layout::summary(&path), &summary)?;
    layout::commit(&path)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_measurement_summary_written_with_the_old_window_means_still_reads() {
        // As the binaries before the one window estimator wrote them (campaigns/paper-mu0.1's
        // first measurements): ⟨δ⟩, Φ* and D beside what the summary keeps.
        let old = r#"{
  "shear_gap_m": 0.25,
  "packing_fraction_before_shear": 0.83,
  "mean_dilation_m": 1e-4,
  "mean_packing_fraction_sheared": 0.829,
  "dilatancy": 0.0012,
  "steps": 1,
  "unsettled_steps": 0,
  "wall_time_s": 12.5
}"#;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        std::fs::write(&path, old).unwrap();
        let s: MeasurementSummary = read_summary(&path).unwrap();
        assert_eq!(
            s,
            MeasurementSummary {
                shear_gap_m: 0.25,
                packing_fraction_before_shear: Some(0.83),
                steps: 1,
                unsettled_steps: 0,
                wall_time_s: 12.5,
            }
        );
    }
}
