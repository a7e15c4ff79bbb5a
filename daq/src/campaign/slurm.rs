//! A campaign as Slurm job arrays: one array task per training trajectory, then (once all have
//! finished) one array task per measurement, then one job that writes the manifest. Tasks share
//! nothing but the output folder; each runs `shearcell campaign … --task train:K | measure:K`,
//! which skips a finished output and writes only its own files.
//!
//! Arrays are submitted in blocks of at most [`MAX_ARRAY`] tasks (Slurm's default MaxArraySize is
//! 1001), each block shifting the array index by its offset.

use std::path::Path;

use super::layout::Layout;
use super::Campaign;
use crate::error::{DaqError, Result};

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
}

/// Write the scripts that run campaign `c` into `out` on Slurm, calling `binary`.
/// `sbatch_options` are extra `#SBATCH` lines' contents (e.g. `--partition=short`).
pub fn write_scripts(
    c: &Campaign,
    out: &Layout,
    binary: &Path,
    sbatch_options: &[String],
) -> Result<SlurmScripts> {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let dir = abs(&out.dir);
    let slurm = dir.join("slurm");
    let logs = slurm.join("logs");
    std::fs::create_dir_all(&logs).map_err(|source| DaqError::Io {
        path: logs.display().to_string(),
        source,
    })?;
    out.create()?;
    let command = |task: &str| {
        format!(
            "exec {} campaign {} --out {} --task {task}\n",
            quote(&abs(binary).display().to_string()),
            quote(&abs(&c.file).display().to_string()),
            quote(&dir.display().to_string()),
        )
    };
    let header = |name: &str, array: bool| {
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
        for o in sbatch_options {
            h += &format!("#SBATCH {o}\n");
        }
        h += "set -euo pipefail\n";
        h
    };
    let array_script = |name: &str, kind: &str| {
        header(name, true)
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
    write("train.sbatch", array_script("shearcell-train", "train"))?;
    write(
        "measure.sbatch",
        array_script("shearcell-measure", "measure"),
    )?;
    write(
        "collect.sbatch",
        header("shearcell-collect", false)
            + "# Every task is done by now: this skips them all and writes the manifest.\n"
            + &format!(
                "exec {} campaign {} --out {} --jobs 1 --quiet\n",
                quote(&abs(binary).display().to_string()),
                quote(&abs(&c.file).display().to_string()),
                quote(&dir.display().to_string()),
            ),
    )?;
    let blocks = |n: usize, script: &str, after: &str| {
        let mut s = String::new();
        for offset in (0..n).step_by(MAX_ARRAY) {
            let last = (n - offset).min(MAX_ARRAY) - 1;
            s += &format!(
                "ids+=:$(OFFSET={offset} sbatch --parsable --export=ALL,OFFSET={offset} {after}--array=0-{last} \"$here/{script}\")\n"
            );
        }
        s
    };
    let submit = format!(
        "#!/bin/bash\n# Submit the campaign {} to Slurm: training array, then measurement array, then the manifest.\n\
         set -euo pipefail\nhere=$(cd \"$(dirname \"$0\")\" && pwd)\n\
         ids=\"\"\n{}train=${{ids#:}}\nids=\"\"\n{}measure=${{ids#:}}\n\
         collect=$(sbatch --parsable --dependency=afterany:$measure \"$here/collect.sbatch\")\n\
         echo \"training: $train; measurements: $measure; manifest: $collect\"\n",
        c.file.display(),
        blocks(c.trajectories.len(), "train.sbatch", ""),
        blocks(
            c.measurements.len(),
            "measure.sbatch",
            "--dependency=afterok:$train "
        ),
    );
    write("submit.sh", submit)?;
    Ok(SlurmScripts {
        submit: slurm.join("submit.sh"),
        train_tasks: c.trajectories.len(),
        measure_tasks: c.measurements.len(),
    })
}
