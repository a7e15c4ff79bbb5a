//! Contacts: the force law, the neighbour list with tangential history, and the force loop.

#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod dispatch;
pub mod kernel;
pub mod law;
pub mod neighbor;

pub use dispatch::ContactKernel;
pub use kernel::ContactStats;
pub use law::ContactLaw;
pub use neighbor::NeighborList;
