//! Helpers shared by the DAQ crate's integration tests.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use shearcell_daq::run::executor::{execute, Execution};
use shearcell_daq::run::protocol::Protocol;
use shearcell_daq::simulated::dem::DemRig;
use shearcell_format::{read_log, Log, LogOptions, LogWriter};
use shearcell_sim::Scene;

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

/// Run `protocol` on the DEM rig of `scene`, logging to `path`: how it went, and the log read back.
pub fn run_dem(scene: Scene, protocol: &Protocol, path: &Path) -> (Execution, Log) {
    let mut log = LogWriter::create(path, LogOptions::default()).unwrap();
    let mut rig = DemRig::for_protocol(scene, protocol).unwrap();
    let run = execute(protocol, &mut rig, &mut log).unwrap();
    log.finish().unwrap();
    (run, read_log(path).unwrap())
}
