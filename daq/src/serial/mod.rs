//! The serial rig: the framed protocol between the station and the cell's controllers
//! (docs/rig-protocol.md). [`frame`] and [`payload`] are the wire format; [`config`] is rig.toml;
//! [`link`] the tokio tasks that read and write the ports; [`station`] the [`crate::rig::Rig`]
//! the executor drives, with the [`interlock`]s; [`simrig`] the simulated rig behind a
//! pseudo-terminal, which speaks the same protocol.

pub mod config;
pub mod frame;
pub mod interlock;
pub mod link;
pub mod payload;
pub mod simrig;
pub mod station;
