//! shearcell-daq: the station, by layer. [`run`]: a protocol run on any rig (the rig trait, the
//! protocol, the executor, the interlocks, `shearcell run`'s session). [`simulated`]: the cell in
//! process (kinematic, analytic and DEM fidelities; recording a simulation; `shearcell sim`).
//! [`serial`]: the physical cell over its ports (frames, rig.toml, the tokio link, the station's
//! rig) and its twin behind a pseudo-terminal (`shearcell simrig`). [`output`] is how every
//! output file is written. The log format is its own crate, `shearcell_format`, which the station
//! writes and every reader reads; campaigns of simulated runs are `shearcell_campaign`'s.

pub mod clock;
pub mod error;
pub mod output;
pub mod run;
pub mod serial;
pub mod simulated;

pub use error::{DaqError, Result};
