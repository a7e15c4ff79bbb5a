//! A protocol run on any rig: the [`rig`] trait (the cell's devices as the executor sees them),
//! the [`protocol`] (the experiment as data), the [`executor`] that drives a rig through it, the
//! station's [`interlock`]s, and `shearcell run`'s [`session`] (one protocol, one rig, one log).

pub mod executor;
pub mod interlock;
pub mod protocol;
pub mod rig;
#[cfg(feature = "serial")]
pub mod session;
pub mod timing;
