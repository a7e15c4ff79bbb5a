//! shearcell-daq: device model, rig protocol, rig backends, protocol executor, safety interlocks,
//! recorder and log format. Built so far: the log format ([`schema`] for the topics and their
//! messages, [`log`] to write, read, recover and export MCAP files). The rest comes with the
//! recorded-runs and serial-rig issues.

pub mod campaign;
pub mod error;
pub mod executor;
pub mod log;
pub mod protocol;
pub mod rig;
pub mod schema;
pub mod serial;
pub mod sim_record;

pub use error::{DaqError, Result};
