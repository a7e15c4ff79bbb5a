//! The serial rig: the framed protocol between the station and the cell's controllers
//! (docs/rig-protocol.md). Built so far: the frames ([`frame`]); the tokio backend, the
//! interlocks and the simulated rig behind a pseudo-terminal come with the rest of the serial-rig
//! issue.

pub mod frame;
