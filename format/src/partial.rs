//! Where an output is written until it is complete: `NAME.partial`, renamed to `NAME` when
//! finished, so that a killed writer never leaves a file that looks finished. One naming for the
//! whole station (recovered logs here; campaign and study outputs in shearcell-daq's `output`).

use std::path::{Path, PathBuf};

/// `path` with `.partial` appended.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}
