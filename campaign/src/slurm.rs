//! A campaign as Slurm job arrays: one array task per training trajectory; for each trajectory,
//! an array of its measurements that starts once that trajectory's own training task has
//! finished (so one failed training holds back only its own measurements, which Slurm then
//! cancels); then one job that writes the manifest once every measurement array has ended. Tasks
//! share nothing but the output folder; each runs `shearcell campaign … --task train:K |
//! measure:K`, which skips a finished output and writes only its own files.
//!
//! Arrays are submitted in blocks of at most [`MAX_ARRAY`] tasks (Slurm's default MaxArraySize is
//! 1001), each block shifting the array index by its offset.

use std::path::Path;

use super::cost::{slurm_time, TaskLimits, SLURM_MARGIN};
use super::layout::Layout;
use super::Campaign;
use shearcell_daq::error::{DaqError, Result};

/// Largest array block submitted at once.
pub const MAX_ARRAY: usize = 1000;

/// Single-quote a string for the shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The files of a Slurm submission, written under DIR/slurm/.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmScripts {
    /// The script that submits everything: `bash DIR/slurm/submit.sh`.
    pub submit: std::path::PathBuf,
    /// Training array tasks.
    pub train_tasks: usize,
    /// Measurement array tasks.
    pub measure_tasks: usize,
    /// The `--time` and `--mem` written, from a cost file (none without one).
    pub limits: Option<TaskLimits>,
    /// What the caller should tell the user (no cost file: no limits written).
    pub warnings: Vec<String>,
}

/// Write the scripts that run campaign `c` into `out` on Slurm, calling `binary`.
/// `sbatch_options` are extra `#SBATCH` lines' contents (e.g. `--partition=short`), after the
/// campaign file's `[slurm] sbatch_options`; each is checked by [`check_sbatch_option`].
/// `cost` (else the campaign file's `[slurm] cost`) is a cost file of `shearcell bench
/// campaign`: the training and measurement scripts' `--time` and `--mem` come from it
/// ([`TaskLimits`]), unless the options already set them.
pub fn write_scripts(
    c: &Campaign,
    out: &Layout,
    binary: &Path,
    sbatch_options: &[String],
    cost: Option<&Path>,
) -> Result<SlurmScripts> {
    // The campaign file's are checked when it is loaded.
    for o in sbatch_options {
        check_sbatch_option(o)
            .map_err(|message| DaqError::invalid("<command line>", "--sbatch-option", message))?;
    }
    let options: Vec<&String> = c
        .spec
        .slurm
        .sbatch_options
        .iter()
        .chain(sbatch_options)
        .collect();
    let cost_file = cost.map(Path::to_path_buf).or_else(|| {
        let base = c.file.parent().unwrap_or(Path::new("."));
        c.spec.slurm.cost.as_ref().map(|f| base.join(f))
    });
    let limits = cost_file
        .as_deref()
        .map(|f| TaskLimits::from_cost(c, f))
        .transpose()?;
    let limits = Limits {
        cost: limits,
        user_time: options.iter().any(|o| sets_time(o)),
        user_mem: options.iter().any(|o| sets_mem(o)),
    };
    let warnings: Vec<String> = limits.warning(c).into_iter().collect();
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let dir = abs(&out.dir);
    let slurm = dir.join("slurm");
    let logs = slurm.join("logs");
    std::fs::create_dir_all(&logs).map_err(|source| DaqError::Io {
        path: logs.display().to_string(),
        source,
    })?;
    out.create()?;
    out.check_inputs(c)?;
    let command = |task: &str| {
        format!(
            "exec {} campaign {} --out {} --task {task}\n",
            quote(&abs(binary).display().to_string()),
            quote(&abs(&c.file).display().to_string()),
            quote(&dir.display().to_string()),
        )
    };
    let header = |name: &str, array: bool, limits: &str| {
        let mut h = format!(
            "#!/bin/bash\n# Written by `shearcell campaign --slurm` for {}.\n#SBATCH --job-name={name}\n#SBATCH --cpus-per-task=1\n#SBATCH --ntasks=1\n",
            c.file.display()
        );
        h += &format!(
            "#SBATCH --output={}\n",
            logs.join(if array {
                format!("{name}-%A-%a.out")
            } else {
                format!("{name}-%j.out")
            })
            .display()
        );
        for o in &options {
            h += &format!("#SBATCH {o}\n");
        }
        h += limits;
        h += "set -euo pipefail\n";
        h
    };
    let array_script = |name: &str, kind: &str, limits: &str| {
        header(name, true, limits)
            + "# OFFSET (exported by submit.sh) shifts the array index: arrays go in blocks.\n"
            + "K=$(( ${OFFSET:-0} + SLURM_ARRAY_TASK_ID ))\n"
            + &command(&format!("{kind}:$K"))
    };
    let write = |name: &str, text: String| {
        let path = slurm.join(name);
        std::fs::write(&path, text).map_err(|source| DaqError::Io {
            path: path.display().to_string(),
            source,
        })
    };
    write(
        "train.sbatch",
        array_script(
            "shearcell-train",
            "train",
            &limits.lines(|l| l.training_minutes),
        ),
    )?;
    write(
        "measure.sbatch",
        array_script(
            "shearcell-measure",
            "measure",
            &limits.lines(|l| l.measurement_minutes),
        ),
    )?;
    write(
        "collect.sbatch",
        header("shearcell-collect", false, "")
            + "# After every array task has ended: writes the manifest of what is done and runs\n"
            + "# nothing; fails naming any task not done (resubmit: bash submit.sh skips the rest).\n"
            + &format!(
                "exec {} campaign {} --out {} --manifest-only --quiet\n",
                quote(&abs(binary).display().to_string()),
                quote(&abs(&c.file).display().to_string()),
                quote(&dir.display().to_string()),
            ),
    )?;
    let submit = format!(
        "#!/bin/bash\n# Submit the campaign {} to Slurm: the training array; each trajectory's measurements\n\
         # after its own training task; then the manifest.\n\
         set -euo pipefail\nhere=$(cd \"$(dirname \"$0\")\" && pwd)\n{}measure=\"\"\n{}\
         collect=$(sbatch --parsable --dependency=afterany:${{measure#:}} \"$here/collect.sbatch\")\n\
         echo \"training: {}; measurements: ${{measure#:}}; manifest: $collect\"\n",
        c.file.display(),
        submit_trainings(c.trajectories.len()),
        submit_measurements(c),
        (0..c.trajectories.len().div_ceil(MAX_ARRAY))
            .map(|b| format!("$train_{b}"))
            .collect::<Vec<_>>()
            .join(" "),
    );
    write("submit.sh", submit)?;
    Ok(SlurmScripts {
        submit: slurm.join("submit.sh"),
        train_tasks: c.trajectories.len(),
        measure_tasks: c.measurements.len(),
        limits: limits.cost,
        warnings,
    })
}

/// The scripts' limits: from a cost file, unless the user's sbatch options set them.
struct Limits {
    cost: Option<TaskLimits>,
    user_time: bool,
    user_mem: bool,
}

impl Limits {
    /// What to tell the user where neither a cost file nor their options set both.
    fn warning(&self, c: &Campaign) -> Option<String> {
        if self.cost.is_some() || (self.user_time && self.user_mem) {
            return None;
        }
        Some(format!(
            "no cost file: the training and measurement scripts carry no {}, so the partition's \
             default limits apply (a paper-size training runs for hours); measure one with \
             `shearcell bench campaign {} --out COST.toml` and pass --cost COST.toml",
            match (self.user_time, self.user_mem) {
                (false, false) => "--time or --mem",
                (true, _) => "--mem",
                (_, true) => "--time",
            },
            c.file.display()
        ))
    }

    /// A task script's lines: `#SBATCH --time` (`minutes` of the cost's) and `--mem`, or a
    /// comment saying why not.
    fn lines(&self, minutes: fn(&TaskLimits) -> u64) -> String {
        let Some(l) = &self.cost else {
            return if self.user_time && self.user_mem {
                String::new()
            } else {
                "# No cost file was given (shearcell bench campaign … --out COST.toml, then --cost\n\
                 # COST.toml): no --time or --mem from a measured cost; the partition's defaults apply.\n"
                    .to_string()
            };
        };
        let mut lines = format!(
            "# --time and --mem: {SLURM_MARGIN}× the cost measured in {} (--time rounded up to minutes).\n",
            l.source.display()
        );
        if self.user_time {
            lines += "# (--time: the sbatch option given wins.)\n";
        } else {
            lines += &format!("#SBATCH --time={}\n", slurm_time(minutes(l)));
        }
        if self.user_mem {
            lines += "# (--mem: the sbatch option given wins.)\n";
        } else {
            lines += &format!("#SBATCH --mem={}M\n", l.mem_mib);
        }
        lines
    }
}

/// Whether an sbatch option sets the time limit (`--time=…`, `-t …`).
fn sets_time(option: &str) -> bool {
    let o = option.trim_start();
    (o.starts_with("--time") && !o.starts_with("--time-min"))
        || (o.starts_with("-t") && !o.starts_with("--"))
}

/// Whether an sbatch option sets the memory (`--mem`, `--mem-per-cpu`, `--mem-per-gpu`; not
/// `--mem-bind`).
fn sets_mem(option: &str) -> bool {
    let o = option.trim_start();
    o.starts_with("--mem") && !o.starts_with("--mem-bind")
}

/// submit.sh's lines for the training array, in blocks: block b's job id in `$train_b`.
fn submit_trainings(trajectories: usize) -> String {
    (0..trajectories)
        .step_by(MAX_ARRAY)
        .enumerate()
        .map(|(b, offset)| {
            let last = (trajectories - offset).min(MAX_ARRAY) - 1;
            format!(
                "train_{b}=$(sbatch --parsable --export=ALL,OFFSET={offset} --array=0-{last} \"$here/train.sbatch\")\n"
            )
        })
        .collect()
}

/// submit.sh's lines for the measurements: for each trajectory, its measurements (contiguous in
/// the campaign's order) as arrays of at most [`MAX_ARRAY`], each after that trajectory's
/// training task (`afterok:JOB_TASK`; a failed training's are cancelled, not left pending). The
/// arrays' job ids gather in `$measure`.
fn submit_measurements(c: &Campaign) -> String {
    let mut lines = String::new();
    let mut first = 0;
    while first < c.measurements.len() {
        let k = c.measurements[first].trajectory;
        let end = (first..c.measurements.len())
            .find(|&j| c.measurements[j].trajectory != k || j - first == MAX_ARRAY)
            .unwrap_or(c.measurements.len());
        lines += &format!(
            "measure=\"$measure:$(sbatch --parsable --export=ALL,OFFSET={first} --dependency=afterok:${{train_{}}}_{} --kill-on-invalid-dep=yes --array=0-{} \"$here/measure.sbatch\")\"\n",
            k / MAX_ARRAY,
            k % MAX_ARRAY,
            end - first - 1
        );
        first = end;
    }
    lines
}

/// An `#SBATCH` option as a script can carry it: one line, an option (`-p short`,
/// `--time=02:00:00`). A line break would put the rest into the script as a command.
pub fn check_sbatch_option(option: &str) -> std::result::Result<(), String> {
    if option.contains(['\n', '\r']) {
        return Err(format!(
            "{option:?}: one option per line; a line break is refused"
        ));
    }
    if !option.trim_start().starts_with('-') {
        return Err(format!(
            "{option:?}: expected an sbatch option, such as --partition=short or --time=02:00:00"
        ));
    }
    Ok(())
}
