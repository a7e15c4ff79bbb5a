//! Snapshots: the whole state, tangential history and neighbour list included, so that a
//! restored world continues bit-identically to the uninterrupted one (campaigns branch from them).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::EngineConfig;
use crate::contact::NeighborList;
use crate::error::{Result, SimError};
use crate::state::State;
use crate::stored::FileKind;
use crate::world::World;

/// A snapshot file: its tag and its format versions. The version is bumped whenever a stored
/// type changes (a file of another version is then refused, never misread); 4 was the last
/// written in bincode, 5 is the same types in postcard.
const FILE: FileKind = FileKind {
    tag: b"SCSNAP\0",
    name: "snapshot",
    version: 5,
    bincode_version: 4,
};

/// Everything needed to continue a run exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Snapshot {
    /// The engine configuration.
    pub config: EngineConfig,
    /// Particles, walls, time.
    pub state: State,
    /// Neighbour list with the tangential springs.
    pub list: NeighborList,
    /// The largest overlap since dt was last re-derived (`dt_from_load`; 0 without it).
    pub load_peak_overlap: f64,
}

impl World {
    /// Capture the whole state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            config: self.config.clone(),
            state: self.state.clone(),
            list: self.list.clone(),
            load_peak_overlap: self.load_peak_overlap,
        }
    }

    /// A world continuing from `snapshot`, exactly where it was taken.
    pub fn restore(snapshot: Snapshot) -> Result<World> {
        let mut world = World::from_parts(snapshot.config, snapshot.state, snapshot.list, false)?;
        world.load_peak_overlap = snapshot.load_peak_overlap;
        // The contact stats are derived; recompute them without touching forces or history.
        world.stats = world.snapshot_stats();
        Ok(world)
    }

    fn snapshot_stats(&self) -> crate::contact::ContactStats {
        // Forces are restored as saved; the stats of the saved step are recomputed geometrically.
        let p = &self.state.particles;
        let mut stats = crate::contact::ContactStats::default();
        let period = self.config.period_x();
        for i in p.grains() {
            for k in self.list.start[i] as usize..self.list.start[i + 1] as usize {
                let j = self.list.neighbors[k] as usize;
                let mut dx = p.x[i] - p.x[j];
                if let Some(l) = period {
                    dx -= l * (dx / l).round();
                }
                let dy = p.y[i] - p.y[j];
                let overlap = p.radius[i] + p.radius[j] - (dx * dx + dy * dy).sqrt();
                if overlap > 0.0 {
                    if j < p.n_grains {
                        stats.grain_grain += 1;
                    } else {
                        stats.grain_wall += 1;
                    }
                    stats.max_overlap = stats.max_overlap.max(overlap);
                }
            }
        }
        stats
    }
}

impl Snapshot {
    /// Write to `path`.
    pub fn save(&self, path: &Path) -> Result<()> {
        let err = |message: String| SimError::Snapshot {
            path: path.display().to_string(),
            message,
        };
        let bytes = FILE.encode(self).map_err(err)?;
        std::fs::write(path, bytes).map_err(|e| err(e.to_string()))
    }

    /// Read from `path`.
    pub fn load(path: &Path) -> Result<Snapshot> {
        let err = |message: String| SimError::Snapshot {
            path: path.display().to_string(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        FILE.decode(&bytes).map_err(err)
    }
}
