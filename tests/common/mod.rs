//! Helpers shared by the end-to-end tests of the binary.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `shearcell` binary, ready for arguments.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shearcell"))
}

/// Run `shearcell` with `args` and collect its output.
pub fn shearcell(args: &[&str]) -> Output {
    bin().args(args).output().expect("run shearcell")
}

/// The arguments of `shearcell run --rig sim --scene SCENE --protocol PROTOCOL --out OUT`.
pub fn run_protocol_args<'a>(scene: &'a Path, protocol: &'a Path, out: &'a Path) -> [&'a str; 9] {
    [
        "run",
        "--rig",
        "sim",
        "--scene",
        scene.to_str().unwrap(),
        "--protocol",
        protocol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
}

/// `shearcell run --rig sim --scene SCENE --protocol PROTOCOL --out OUT`.
pub fn run_protocol(scene: &Path, protocol: &Path, out: &Path) -> Output {
    shearcell(&run_protocol_args(scene, protocol, out))
}

/// A fresh scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shearcell-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A path inside the workspace.
pub fn workspace(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// Process output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `shearcell analyze RUN --out OUT --json`, asserted to succeed; its results.json.
pub fn analyze_json(run: &Path, out: &Path) -> serde_json::Value {
    let a = shearcell(&[
        "analyze",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(a.status.success(), "{}", text(&a.stderr));
    serde_json::from_slice(&a.stdout).unwrap()
}
