//! shearcell-study: studies of the digital twin run over the same rig, recorder and analysis as
//! everything else. [`accuracy`]: what each accuracy knob (dt, the equilibrium tolerance, the
//! neighbour skin, the number of disks, the precision) costs in wall time and buys in error on
//! the observables that matter (restitution, Φ_n(P_max), ⟨δ⟩, D_n). [`convergence`]: how the
//! paper's estimates move with system size and training cycles, from the convergence
//! campaign's folders.

pub mod accuracy;
pub mod convergence;
pub mod error;
pub mod paired;

pub use error::{Result, StudyError};
