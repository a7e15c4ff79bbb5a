//! What a scene may ask of this machine. A scene that passes validation builds in bounded memory
//! and runs in a bounded number of steps: every size is checked *before* anything is allocated
//! for it, so a typo (`count = 1000000000`, `height = 1e300`) is a precise refusal, not an
//! out-of-memory abort or a run that never ends.
//!
//! The bounds are generous against the science (the paper's packs have 4 000 disks in a
//! 60 × 160 cell; its longest run is a few million steps) and tight against the machine (a
//! particle costs a few hundred bytes with its neighbour lists, so a million is well under 1 GB).

/// Most particles (grains and wall particles together): 250 × the paper's pack.
pub const MAX_PARTICLES: usize = 1_000_000;

/// Most cells of a bucket grid over the cell, at the largest disk's cut-off: placement and the
/// neighbour search allocate one bucket per cell (the paper's cell spans about 5 000).
pub const MAX_GRID_CELLS: f64 = 4.0e6;

/// Most integration steps of a `shearcell sim` run (the paper's shear is 3.8 M).
pub const MAX_STEPS: f64 = 1.0e10;

/// Most samples of the observables in a `shearcell sim` run.
pub const MAX_SAMPLES: f64 = 1.0e8;

/// Longest `shearcell sim` run in rig time, s: the simulated rig samples its displacement
/// sensor at 10 kHz of rig time, so a longer run would record more than 10⁹ samples.
pub const MAX_RIG_SECONDS: f64 = 1.0e5;

/// The SI scales accepted, [min, max]: d in m, m in kg, g in m/s² (a disk from a nanometre to
/// a kilometre; gravity from a millionth of the Earth's to a hundred thousand times it).
pub const DIAMETER_RANGE_M: [f64; 2] = [1e-9, 1e3];
/// See [`DIAMETER_RANGE_M`].
pub const MASS_RANGE_KG: [f64; 2] = [1e-30, 1e9];
/// See [`DIAMETER_RANGE_M`].
pub const GRAVITY_RANGE_M_PER_S2: [f64; 2] = [1e-5, 1e6];

/// Finest timestep, as a fraction of the collision time: finer only multiplies the cost.
pub const MIN_DT_FRACTION: f64 = 1.0e-5;

/// The number of grid cells of extent `cut_off` over a `width` × `height` rectangle.
pub(crate) fn grid_cells(width: f64, height: f64, cut_off: f64) -> f64 {
    (width / cut_off + 1.0) * (height / cut_off + 1.0)
}

/// An upper bound on the particles of a row of glued particles along `length`: the smallest
/// diameter at the row's spacing, plus both ends (and one more if it closes on itself).
pub(crate) fn row_particles(length: f64, diameter_min: f64, spacing: f64) -> f64 {
    length / (diameter_min * spacing) + 3.0
}

/// `value ≤ limit`, false for NaN: a limit check that a NaN cannot slip through.
pub fn at_most(value: f64, limit: f64) -> bool {
    value <= limit
}
