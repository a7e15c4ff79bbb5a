//! Helpers shared by the campaign crate's integration tests.

use std::path::{Path, PathBuf};

/// A file of the workspace's tests/data.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data")
        .join(name)
}
