//! How the station writes a file it produces, so that nothing is lost or replaced by mistake: an
//! output never replaces an input or an earlier result without `--force`, and an output is
//! written as `NAME.partial` and renamed to `NAME` when complete, so a killed process never
//! leaves a file that looks finished.

use std::path::Path;

use crate::error::{DaqError, Result};

/// `path` with `.partial` appended: where an output is written until it is complete.
pub use shearcell_format::partial_path as partial;

/// Rename a completed `NAME.partial` to `NAME`.
pub fn commit(path: &Path) -> Result<()> {
    std::fs::rename(partial(path), path).map_err(|source| DaqError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Write `bytes` to `path` through its `.partial`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(partial(path), bytes).map_err(|source| DaqError::Io {
        path: partial(path).display().to_string(),
        source,
    })?;
    commit(path)
}

/// Refuse to write `out` over one of `inputs` (ever), over a folder, a device, a FIFO or a
/// socket (ever), or over an existing file unless `force`: a previous run's log is never replaced without a word. Inputs are compared
/// by device and inode, so another name for the same file is caught too.
pub fn check_output(out: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let Ok(existing) = std::fs::metadata(out) else {
        return Ok(());
    };
    let refuse = |message: String| {
        Err(DaqError::Refused {
            path: out.display().to_string(),
            message,
        })
    };
    for input in inputs {
        if let Ok(m) = std::fs::metadata(input) {
            if m.dev() == existing.dev() && m.ino() == existing.ino() {
                return refuse(format!(
                    "is the input {}; an output never replaces an input",
                    input.display()
                ));
            }
        }
    }
    if existing.is_dir() {
        return refuse("is a folder; expected the name of a file to write".to_string());
    }
    if !existing.is_file() {
        // A device, a FIFO or a socket: never replaced by a file of its name (as root that
        // would delete /dev/full), and no log can be written into one (MCAP seeks).
        return refuse(
            "is a device, a FIFO or a socket, not a file; expected the name of a file to write"
                .to_string(),
        );
    }
    if !force {
        return refuse("exists; give --force to replace it".to_string());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_never_replaces_its_input_even_with_force() {
        let dir = tempfile::tempdir().expect("temp dir");
        let input = dir.path().join("in.toml");
        std::fs::write(&input, "x").expect("write");
        let err = check_output(&input, &[&input], true).expect_err("refused");
        assert!(err.to_string().contains("is the input"), "{err}");
        assert!(err.is_bad_input());
        let other = dir.path().join("out.mcap");
        assert!(check_output(&other, &[&input], false).is_ok());
        std::fs::write(&other, "y").expect("write");
        assert!(check_output(&other, &[&input], false).is_err());
        assert!(check_output(&other, &[&input], true).is_ok());
        assert!(check_output(dir.path(), &[&input], true).is_err());
    }

    #[test]
    fn a_partial_file_becomes_the_file_only_when_committed() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("a.json");
        write_atomically(&path, b"{}").expect("written");
        assert_eq!(std::fs::read(&path).expect("read"), b"{}");
        assert!(!partial(&path).exists());
    }
}
