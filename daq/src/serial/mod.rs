//! The serial rig: the framed protocol between the station and the cell's controllers
//! (docs/rig-protocol.md). [`frame`] and [`payload`] are the wire format; [`config`] is rig.toml;
//! [`link`] the tokio tasks that read and write the ports; [`station`] the [`crate::run::rig::Rig`]
//! the executor drives, with the station's interlocks ([`crate::run::interlock`]); [`simrig`] the simulated rig behind a
//! pseudo-terminal, which speaks the same protocol. The last three are the `serial` feature
//! (tokio and the serial ports), which the binary enables and the replay crate does not.

pub mod config;
pub mod frame;
#[cfg(feature = "serial")]
pub mod link;
pub mod payload;
#[cfg(feature = "serial")]
pub mod simrig;
#[cfg(feature = "serial")]
pub mod station;
