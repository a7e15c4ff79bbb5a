//! shearcell-sim: the 2D DEM engine of the shear cell.
//!
//! Frictional disks with Hertz normal and Mindlin tangential contacts (the paper's Section III.A,
//! [`contact::law`]), walls of glued particles, a free piston under pressure, a stage, periodic x.
//! Scenes are data ([`scene`]): a scene lists the effects it needs and the engine computes exactly
//! those. Everything is dimensionless in units of the small-disk diameter d, the disk mass m and
//! √(d/g); [`units::Scales`] converts to SI.
//!
//! Reach for [`Scene::load`] to read a scene file, [`World::new`] to build it, [`World::step`] or
//! [`World::run_for`] to advance it, [`World::observe`] for observables and [`World::snapshot`] /
//! [`World::restore`] to branch runs.

#[cfg(any(test, feature = "peer-bench"))]
pub mod bench_scene;
pub mod cell;
pub(crate) mod check;
pub mod config;
pub mod contact;
pub mod effects;
pub mod error;
pub mod integrate;
mod load_dt;
pub mod observe;
pub mod ops;
mod parallel;
pub mod scene;
pub mod snapshot;
pub mod state;
pub mod stored;
pub mod timestep;
pub mod toml_input;
pub mod units;
pub mod walls;
pub mod world;

pub use config::EngineConfig;
pub use error::{Result, SimError};
pub use observe::Observables;
pub use parallel::Workers;
pub use scene::{Scene, SceneSpec};
pub use snapshot::Snapshot;
pub use state::WallRole;
pub use world::World;
