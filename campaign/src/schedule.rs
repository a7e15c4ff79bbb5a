//! Running a campaign's tasks: locally on `jobs` worker threads (a measurement starts as soon as
//! its trajectory's training is done), or one task at a time by index (a Slurm array task).
//! Finished outputs are skipped, unfinished ones redone, and the manifest rewritten after every
//! task, so that a campaign killed at any point and started again completes with every run once.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};

use serde::{Deserialize, Serialize};

use super::layout::Layout;
use super::task::{self, MeasurementSummary, Start, TrainingSummary};
use super::Campaign;
use shearcell_daq::error::{DaqError, Result};

/// A task of a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// The training of trajectory k.
    Train(usize),
    /// Measurement k.
    Measure(usize),
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Task::Train(k) => write!(f, "train:{k}"),
            Task::Measure(k) => write!(f, "measure:{k}"),
        }
    }
}

impl std::str::FromStr for Task {
    type Err = String;

    /// `train:K` or `measure:K`.
    fn from_str(s: &str) -> std::result::Result<Task, String> {
        let bad = || format!("expected train:K or measure:K (K a task index), got {s:?}");
        let (kind, k) = s.split_once(':').ok_or_else(bad)?;
        let k: usize = k.parse().map_err(|_| bad())?;
        match kind {
            "train" => Ok(Task::Train(k)),
            "measure" => Ok(Task::Measure(k)),
            _ => Err(bad()),
        }
    }
}

/// How far a campaign is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Tasks finished (now or in an earlier run).
    pub done: usize,
    /// Tasks in all.
    pub total: usize,
    /// Tasks found finished when this run started.
    pub skipped: usize,
}

/// The manifest: every task, its parameters, its outputs and (when done) its summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The campaign's name.
    pub name: String,
    /// The campaign file.
    pub campaign_file: String,
    /// shearcell's version.
    pub software_version: String,
    /// Training trajectories.
    pub trajectories: Vec<TrajectoryEntry>,
    /// Shear measurements.
    pub measurements: Vec<MeasurementEntry>,
}

/// A trajectory in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryEntry {
    /// Its id.
    pub id: String,
    /// Realization index.
    pub realization: u32,
    /// Scene seed.
    pub seed: u64,
    /// μ, where the campaign sets it.
    pub friction: Option<f64>,
    /// Training cycles.
    pub cycles: u32,
    /// The training log, relative to the campaign folder.
    pub log: String,
    /// Snapshots, relative to the campaign folder.
    pub snapshots: Vec<String>,
    /// Its summary, once done.
    pub summary: Option<TrainingSummary>,
}

/// A measurement in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementEntry {
    /// Its id.
    pub id: String,
    /// Its trajectory's id.
    pub trajectory: String,
    /// Realization index.
    pub realization: u32,
    /// n.
    pub n: u32,
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// μ, where the campaign sets it.
    pub friction: Option<f64>,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
    /// Its log, relative to the campaign folder.
    pub log: String,
    /// Its summary, once done.
    pub summary: Option<MeasurementSummary>,
}

fn relative(out: &Layout, path: &std::path::Path) -> String {
    path.strip_prefix(&out.dir)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// The manifest as the outputs on disk stand.
pub fn manifest(c: &Campaign, out: &Layout) -> Manifest {
    let trajectories = c
        .trajectories
        .iter()
        .map(|t| TrajectoryEntry {
            id: t.id.clone(),
            realization: t.realization,
            seed: t.seed,
            friction: t.friction,
            cycles: t.cycles,
            log: relative(out, &out.training_log(t)),
            snapshots: t
                .snapshot_cycles
                .iter()
                .map(|&k| relative(out, &out.snapshot(t, k)))
                .collect(),
            summary: out
                .trajectory_done(c, t)
                .then(|| task::read_summary(&Layout::summary(&out.training_log(t))).ok())
                .flatten(),
        })
        .collect();
    let measurements = c
        .measurements
        .iter()
        .map(|m| {
            let t = &c.trajectories[m.trajectory];
            MeasurementEntry {
                id: m.id.clone(),
                trajectory: t.id.clone(),
                realization: t.realization,
                n: m.n,
                shear_rate_per_s: m.shear_rate_per_s,
                friction: t.friction,
                working_pressure_n_per_m: m.working_pressure_n_per_m,
                log: relative(out, &out.run_log(m)),
                summary: out
                    .measurement_done(m)
                    .then(|| task::read_summary(&Layout::summary(&out.run_log(m))).ok())
                    .flatten(),
            }
        })
        .collect();
    Manifest {
        name: c.spec.name.clone(),
        campaign_file: c.file.display().to_string(),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        trajectories,
        measurements,
    }
}

/// Write the manifest (through its `.partial`).
fn write_manifest(c: &Campaign, out: &Layout) -> Result<Manifest> {
    let m = manifest(c, out);
    let path = out.manifest();
    let text = serde_json::to_vec_pretty(&m).map_err(|e| DaqError::Message {
        path: path.display().to_string(),
        topic: "manifest".to_string(),
        message: e.to_string(),
    })?;
    super::layout::write_atomically(&path, &text)?;
    Ok(m)
}

/// Remove the `.partial` files a killed run left under the campaign folder, but for the training
/// logs a checkpoint continues (the training resumes them).
fn remove_partials(c: &Campaign, out: &Layout) -> Result<()> {
    let continued: Vec<std::path::PathBuf> = c
        .trajectories
        .iter()
        .filter(|t| out.checkpoint(t).is_file())
        .map(|t| super::layout::partial(&out.training_log(t)))
        .collect();
    for sub in ["training", "snapshots", "runs"] {
        let dir = out.dir.join(sub);
        let entries = std::fs::read_dir(&dir).map_err(|source| DaqError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        for entry in entries.flatten() {
            let path = entry.path();
            if path.extension().is_some_and(|e| e == "partial") && !continued.contains(&path) {
                std::fs::remove_file(&path).map_err(|source| DaqError::Io {
                    path: path.display().to_string(),
                    source,
                })?;
            }
        }
    }
    Ok(())
}

/// Run one task (whatever its state on disk: the caller decided it is to run); how it began.
fn run_task(c: &Campaign, out: &Layout, task: Task) -> Result<Start> {
    match task {
        Task::Train(k) => {
            let t = c.trajectories.get(k).ok_or_else(|| {
                DaqError::invalid(
                    &c.file.display().to_string(),
                    "task",
                    format!(
                        "no training task {k}: the campaign has {} (train:0 to train:{})",
                        c.trajectories.len(),
                        c.trajectories.len().saturating_sub(1)
                    ),
                )
            })?;
            let (_, start) = task::train(c, t, out)?;
            out.prune_snapshots(c, t)?;
            Ok(start)
        }
        Task::Measure(k) => {
            let m = c.measurements.get(k).ok_or_else(|| {
                DaqError::invalid(
                    &c.file.display().to_string(),
                    "task",
                    format!(
                        "no measurement task {k}: the campaign has {} (measure:0 to measure:{})",
                        c.measurements.len(),
                        c.measurements.len().saturating_sub(1)
                    ),
                )
            })?;
            task::measure(c, m, out)?;
            if let Some(t) = c.trajectories.get(m.trajectory) {
                out.prune_snapshots(c, t)?;
            }
            Ok(Start::Fresh)
        }
    }
}

/// Run one task by index unless it is done (a Slurm array task: it touches only its own
/// outputs and leaves the manifest to the final collecting step). How it began, or `None` if it
/// was done already.
pub fn run_one(c: &Campaign, out: &Layout, task: Task) -> Result<Option<Start>> {
    let _lock = out.lock(false)?;
    out.create()?;
    out.check_inputs(c)?;
    let done = match task {
        Task::Train(k) => c
            .trajectories
            .get(k)
            .is_some_and(|t| out.trajectory_done(c, t)),
        Task::Measure(k) => c
            .measurements
            .get(k)
            .is_some_and(|m| out.measurement_done(m)),
    };
    if done {
        return Ok(None);
    }
    run_task(c, out, task).map(Some)
}

/// Write the manifest of what is done and run nothing: the Slurm collect job, which runs after
/// every array task has ended. A task that failed or was killed at its time limit is not taken
/// up here (this job has no `--time` of its own for it): it is returned, to be resubmitted as
/// its own array task, which resumes a training from its checkpoint.
pub fn collect(c: &Campaign, out: &Layout) -> Result<(Manifest, Vec<Task>)> {
    let _lock = out.lock(true)?;
    out.create()?;
    out.check_inputs(c)?;
    let manifest = write_manifest(c, out)?;
    let trainings = c
        .trajectories
        .iter()
        .enumerate()
        .filter(|(_, t)| !out.trajectory_done(c, t))
        .map(|(k, _)| Task::Train(k));
    let measurements = c
        .measurements
        .iter()
        .enumerate()
        .filter(|(_, m)| !out.measurement_done(m))
        .map(|(k, _)| Task::Measure(k));
    Ok((manifest, trainings.chain(measurements).collect()))
}

struct Queue {
    ready: VecDeque<Task>,
    running: usize,
    done: usize,
    failed: Option<DaqError>,
}

/// Run every unfinished task on `jobs` threads; `progress` is called as tasks finish. Returns the
/// manifest. On a failure the running tasks finish, no new one starts, and the first error is
/// returned (the manifest then lists what is done).
pub fn run_all(
    c: &Campaign,
    out: &Layout,
    jobs: usize,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<Manifest> {
    let _lock = out.lock(true)?;
    out.create()?;
    out.check_inputs(c)?;
    remove_partials(c, out)?;
    let total = c.trajectories.len() + c.measurements.len();
    let mut ready = VecDeque::new();
    let mut skipped = c
        .measurements
        .iter()
        .filter(|m| out.measurement_done(m))
        .count();
    for (k, t) in c.trajectories.iter().enumerate() {
        if out.trajectory_done(c, t) {
            skipped += 1;
            // Its unfinished measurements can start now.
            ready.extend(
                c.measurements
                    .iter()
                    .enumerate()
                    .filter(|(_, m)| m.trajectory == k && !out.measurement_done(m))
                    .map(|(j, _)| Task::Measure(j)),
            );
        } else {
            ready.push_back(Task::Train(k));
        }
    }
    write_manifest(c, out)?;
    progress(Progress {
        done: skipped,
        total,
        skipped,
    });
    let queue = Mutex::new(Queue {
        ready,
        running: 0,
        done: skipped,
        failed: None,
    });
    let wake = Condvar::new();
    let manifest_lock = Mutex::new(());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                worker(
                    c,
                    out,
                    &queue,
                    &wake,
                    &manifest_lock,
                    total,
                    skipped,
                    progress,
                )
            });
        }
    });
    let queue = queue.into_inner().unwrap_or_else(|e| e.into_inner());
    let manifest = write_manifest(c, out)?;
    match queue.failed {
        Some(e) => Err(e),
        None => Ok(manifest),
    }
}

#[allow(clippy::too_many_arguments)]
fn worker(
    c: &Campaign,
    out: &Layout,
    queue: &Mutex<Queue>,
    wake: &Condvar,
    manifest_lock: &Mutex<()>,
    total: usize,
    skipped: usize,
    progress: &(dyn Fn(Progress) + Sync),
) {
    let lock = || queue.lock().unwrap_or_else(|e| e.into_inner());
    loop {
        let task = {
            let mut q = lock();
            loop {
                if q.failed.is_some() {
                    return;
                }
                if let Some(task) = q.ready.pop_front() {
                    q.running += 1;
                    break task;
                }
                if q.running == 0 {
                    return;
                }
                q = wake.wait(q).unwrap_or_else(|e| e.into_inner());
            }
        };
        let result = run_task(c, out, task).map(|_| ());
        let done = {
            let mut q = lock();
            q.running -= 1;
            match result {
                Ok(()) => {
                    q.done += 1;
                    if let Task::Train(k) = task {
                        // Its measurements go first: finished results sooner, snapshots freed.
                        for (j, m) in c.measurements.iter().enumerate().rev() {
                            if m.trajectory == k && !out.measurement_done(m) {
                                q.ready.push_front(Task::Measure(j));
                            }
                        }
                    }
                }
                Err(e) => {
                    q.failed.get_or_insert(e);
                }
            }
            wake.notify_all();
            q.done
        };
        {
            let _guard = manifest_lock.lock().unwrap_or_else(|e| e.into_inner());
            // A manifest that fails to write now is written again after the next task.
            let _ = write_manifest(c, out);
        }
        progress(Progress {
            done,
            total,
            skipped,
        });
    }
}
