//! Contacts: the force law, the neighbour list with tangential history, and the force loop.

#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod kernel;
pub mod law;
pub mod neighbor;

pub use kernel::{ContactKernel, ContactStats};
pub use law::ContactLaw;
pub use neighbor::NeighborList;
