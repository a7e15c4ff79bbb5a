//! Where a campaign's outputs live under its folder, and how they are written so that a killed
//! campaign never leaves a file that looks finished: each output is written as `NAME.partial`
//! and renamed to `NAME` when complete.
//!
//! ```text
//! DIR/manifest.json                      the tasks, their parameters, outputs and summaries
//! DIR/training/<trajectory>.mcap         the training log (+ .json: its summary)
//! DIR/training/<trajectory>.checkpoint   while it trains: where to resume (see checkpoint.rs)
//! DIR/snapshots/<trajectory>-c<k>.snap   the state after k cycles (k = 0: after the preparation)
//! DIR/runs/<measurement>.mcap            one log per shear measurement (+ .json: its summary)
//! DIR/slurm/                             job-array scripts (--slurm)
//! DIR/inputs/scene.toml, protocol.toml   the texts its tasks were begun with (see check_inputs)
//! DIR/.lock                              held while a process works here (who: inside)
//! ```

use std::path::{Path, PathBuf};

use super::{Campaign, Measurement, Trajectory};
use shearcell_daq::error::{DaqError, Result};

/// The output folder of a campaign.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The folder.
    pub dir: PathBuf,
}

pub use shearcell_daq::output::{commit, partial, write_atomically};

/// A lock on a campaign folder, released when dropped (or when its process dies: the kernel
/// releases it, so a killed campaign never leaves the folder locked).
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
}

impl Layout {
    /// Lock the folder: `exclusive` for a whole campaign (it removes stray `.partial` files and
    /// rewrites the manifest), shared for one task (Slurm's array tasks run side by side). A
    /// folder another process holds is refused, naming who holds it.
    pub fn lock(&self, exclusive: bool) -> Result<FolderLock> {
        use std::io::{Read, Seek, Write};
        std::fs::create_dir_all(&self.dir).map_err(|source| DaqError::Io {
            path: self.dir.display().to_string(),
            source,
        })?;
        let path = self.dir.join(".lock");
        let io = |source| DaqError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        let taken = if exclusive {
            file.try_lock()
        } else {
            file.try_lock_shared()
        };
        match taken {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(DaqError::Busy {
                    path: self.dir.display().to_string(),
                    holder: if holder.is_empty() {
                        "Slurm tasks of this campaign".to_string()
                    } else {
                        holder.to_string()
                    },
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        if exclusive {
            let host = gethostname::gethostname().to_string_lossy().into_owned();
            let since = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            write!(
                file,
                "process {} on {} (since {since} s after 1970)",
                std::process::id(),
                if host.trim().is_empty() {
                    "this machine"
                } else {
                    host.trim()
                }
            )
            .map_err(io)?;
        }
        Ok(FolderLock { _file: file })
    }

    /// The layout under `dir`.
    pub fn new(dir: &Path) -> Layout {
        Layout {
            dir: dir.to_path_buf(),
        }
    }

    /// Create the folders.
    pub fn create(&self) -> Result<()> {
        for sub in ["training", "snapshots", "runs"] {
            let d = self.dir.join(sub);
            std::fs::create_dir_all(&d).map_err(|source| DaqError::Io {
                path: d.display().to_string(),
                source,
            })?;
        }
        Ok(())
    }

    /// Refuse to run `c` into a folder begun with another scene or protocol: its logs would be
    /// labelled with the new texts while their runs followed the old (issue 35). The texts a
    /// folder's tasks were begun with are kept in `DIR/inputs/`, written by the first run (and
    /// by the first run of this check in a folder begun before it). Realizations and axis
    /// values may be added: they make new tasks, named by their parameters.
    pub fn check_inputs(&self, c: &Campaign) -> Result<()> {
        let dir = self.dir.join("inputs");
        std::fs::create_dir_all(&dir).map_err(|source| DaqError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        for (name, file, text) in [
            ("scene.toml", &c.scene_file, &c.scene_text),
            ("protocol.toml", &c.protocol_file, &c.protocol_text),
        ] {
            let kept = dir.join(name);
            match std::fs::read_to_string(&kept) {
                Ok(then) if then == *text => {}
                Ok(then) => {
                    let (line, now_line, then_line) = first_difference(text, &then);
                    return Err(DaqError::Refused {
                        path: file.display().to_string(),
                        message: format!(
                            "differs from {} that this campaign folder's runs were made with \
                             (line {line}: {now_line:?} now, {then_line:?} then); its logs would \
                             be mislabelled: run the changed campaign into a new --out folder, \
                             or restore the file",
                            kept.display()
                        ),
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    write_atomically(&kept, text.as_bytes())?;
                }
                Err(source) => {
                    return Err(DaqError::Io {
                        path: kept.display().to_string(),
                        source,
                    })
                }
            }
        }
        Ok(())
    }

    /// The manifest.
    pub fn manifest(&self) -> PathBuf {
        self.dir.join("manifest.json")
    }

    /// A trajectory's training log.
    pub fn training_log(&self, t: &Trajectory) -> PathBuf {
        self.dir.join("training").join(format!("{}.mcap", t.id))
    }

    /// A trajectory's training checkpoint (while it trains; removed when it is done).
    pub fn checkpoint(&self, t: &Trajectory) -> PathBuf {
        self.dir
            .join("training")
            .join(format!("{}.checkpoint", t.id))
    }

    /// A trajectory's snapshot after `cycles` cycles.
    pub fn snapshot(&self, t: &Trajectory, cycles: u32) -> PathBuf {
        self.dir
            .join("snapshots")
            .join(format!("{}-c{cycles:02}.snap", t.id))
    }

    /// A measurement's log.
    pub fn run_log(&self, m: &Measurement) -> PathBuf {
        self.dir.join("runs").join(format!("{}.mcap", m.id))
    }

    /// The summary beside a log.
    pub fn summary(log: &Path) -> PathBuf {
        log.with_extension("json")
    }

    /// Whether a trajectory's outputs are all complete: its log, its summary, and each snapshot,
    /// unless every measurement that branches from it is done (a pruned snapshot,
    /// [`Layout::prune_snapshots`]).
    pub(crate) fn trajectory_done(&self, c: &Campaign, t: &Trajectory) -> bool {
        let log = self.training_log(t);
        log.is_file()
            && Layout::summary(&log).is_file()
            && t.snapshot_cycles
                .iter()
                .all(|&k| self.snapshot(t, k).is_file() || self.branches_measured(c, t, k))
    }

    /// Whether every measurement branching from `t`'s snapshot after `cycles` cycles is done.
    fn branches_measured(&self, c: &Campaign, t: &Trajectory, cycles: u32) -> bool {
        c.measurements
            .iter()
            .filter(|m| c.trajectories.get(m.trajectory) == Some(t) && m.n - 1 == cycles)
            .all(|m| self.measurement_done(m))
    }

    /// With the campaign's `prune_snapshots`: remove each of `t`'s snapshots whose measurements
    /// are all done. Two tasks finishing together may both remove one.
    pub(crate) fn prune_snapshots(&self, c: &Campaign, t: &Trajectory) -> Result<()> {
        if !c.spec.prune_snapshots {
            return Ok(());
        }
        for &cycles in &t.snapshot_cycles {
            if !self.branches_measured(c, t, cycles) {
                continue;
            }
            let path = self.snapshot(t, cycles);
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(DaqError::Io {
                        path: path.display().to_string(),
                        source: e,
                    })
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether a measurement's outputs are complete.
    pub(crate) fn measurement_done(&self, m: &Measurement) -> bool {
        let log = self.run_log(m);
        log.is_file() && Layout::summary(&log).is_file()
    }
}

/// The first line where `now` and `then` differ: its number (from 1) and both lines.
fn first_difference(now: &str, then: &str) -> (usize, String, String) {
    let show = |l: Option<&str>| l.unwrap_or("(end of file)").to_string();
    let (mut a, mut b) = (now.lines(), then.lines());
    let mut line = 1;
    loop {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) if x == y => line += 1,
            (x, y) => return (line, show(x), show(y)),
        }
    }
}
