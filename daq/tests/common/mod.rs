//! Helpers shared by the DAQ crate's integration tests.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use shearcell_daq::log::Log;

/// A file of the workspace's tests/data.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data")
        .join(name)
}

/// Every message of `topic` in `log`, decoded.
pub fn decode<T: serde::de::DeserializeOwned>(log: &Log, topic: &str) -> Vec<T> {
    log.topic(topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}
