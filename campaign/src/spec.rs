//! The campaign file (TOML): a scene, a protocol, and the axes of the paper's numerics —
//! realizations × n × γ̇ × μ × P_w.

use serde::{Deserialize, Serialize};

/// A campaign file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Free-text name.
    #[serde(default)]
    pub name: String,
    /// The scene of the simulated rig, relative to the campaign file. Its `seed` is the first
    /// realization's; realization r uses `seed + r`.
    pub scene: String,
    /// The protocol, relative to the campaign file. Its `training.cycles` is replaced by the
    /// largest n − 1, and the axes below replace its shear rate and working pressure.
    pub protocol: String,
    /// Independent realizations (random initial packings).
    pub realizations: u32,
    /// What varies.
    pub axes: Axes,
    /// How the campaign is submitted to Slurm (`--slurm`).
    #[serde(default)]
    pub slurm: SlurmSpec,
    /// Remove a snapshot once every measurement that branches from it is done, so that a
    /// finished campaign folder holds logs and summaries only: a campaign whose state travels
    /// in the repository (campaigns/paper-mu0.1). A trajectory whose pruned snapshot a new
    /// measurement needs is trained again. Default: every snapshot is kept.
    #[serde(default)]
    pub prune_snapshots: bool,
}

/// The cluster's side of a campaign: what its scripts ask Slurm for.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSpec {
    /// Extra `#SBATCH` options of every script (partition, account, QOS, `--time`, `--mem`),
    /// e.g. `["--partition=short", "--account=granular"]`; `--sbatch-option` on the command
    /// line adds to them.
    #[serde(default)]
    pub sbatch_options: Vec<String>,
    /// A cost file of `shearcell bench campaign --out`, relative to the campaign file: the
    /// scripts' `--time` and `--mem` come from it (`--cost` on the command line overrides it).
    #[serde(default)]
    pub cost: Option<String>,
}

/// The axes of a campaign. One training trajectory per (realization, μ); one shear measurement
/// per (trajectory, n, γ̇, P_w), branching from the snapshot after n − 1 cycles.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axes {
    /// The measurements' n: the shear after n − 1 training cycles (n ≥ 1).
    pub n: Vec<u32>,
    /// Shear rates γ̇, 1/s. Default: the protocol's.
    #[serde(default)]
    pub shear_rate_per_s: Vec<f64>,
    /// Friction coefficients μ, replacing the scene's. Default: the scene's.
    #[serde(default)]
    pub friction: Vec<f64>,
    /// Working pressures P_w, N/m. Default: the protocol's.
    #[serde(default)]
    pub working_pressure_n_per_m: Vec<f64>,
}
