//! shearcell-daq: the device model and everything between a protocol and a log: the log format
//! ([`schema`], [`log`]: re-exported from the format crate, `shearcell_format`), protocol files
//! and their executor ([`protocol`], [`executor`]), the rigs ([`rig`]: the simulated rig's kinematic,
//! analytic and DEM fidelities), simulation campaigns ([`campaign`]), recording simulated runs
//! ([`sim_record`]), and the serial rig's frames ([`serial`]; its backend and interlocks come with
//! the serial-rig issue).

pub mod campaign;
pub mod error;
pub mod executor;
pub mod inspect;
pub mod log;
pub mod output;
pub mod protocol;
pub mod rig;
pub mod scene_run;
pub mod schema;
pub mod serial;
#[cfg(feature = "serial")]
pub mod session;
pub mod sim_record;

pub use error::{DaqError, Result};
