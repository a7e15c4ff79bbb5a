//! The serial rig through the binary, as an operator uses it: `shearcell simrig` serves the
//! simulated rig on a pseudo-terminal in one process, `shearcell run --rig serial` drives it
//! from another, start to finish, with the kinematic model and with a small DEM pack; ctrl-c
//! stops the run and the cell and leaves a whole log; bad command lines exit 2.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{bin, scratch, shearcell, text, workspace};

/// `shearcell simrig` serving `scene` at `link`, stopped (SIGTERM) when dropped.
struct Simrig {
    child: Child,
}

impl Simrig {
    fn start(scene: &Path, link: &Path, extra: &[&str]) -> Simrig {
        let child = bin()
            .args(["simrig", "--scene", scene.to_str().unwrap(), "--link"])
            .arg(link)
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while !link.exists() {
            assert!(
                Instant::now() < deadline,
                "simrig did not create {}",
                link.display()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Simrig { child }
    }

    /// Stop it; what it printed.
    fn stop(mut self) -> String {
        signal(&self.child, nix::sys::signal::Signal::SIGTERM);
        let status = self.child.wait().unwrap();
        let mut said = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            std::io::Read::read_to_string(&mut e, &mut said).unwrap();
        }
        assert!(status.success(), "simrig exited {status}: {said}");
        said
    }
}

fn signal(child: &Child, signal: nix::sys::signal::Signal) {
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap());
    nix::sys::signal::kill(pid, signal).unwrap();
}

fn rig_toml(dir: &Path, link: &Path) -> PathBuf {
    let path = dir.join("rig.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"simulated cell\"\n[link]\nport = \"{}\"\n[safety]\nwatchdog_ms = 500\n[sample]\ngrain_area_m2 = 0.5\nfree_width_m = 1.0\nfriction_coefficient = 0.4\n",
            link.display()
        ),
    )
    .unwrap();
    path
}

fn run_serial(config: &Path, protocol: &Path, out: &Path) -> std::process::Output {
    shearcell(&[
        "run",
        "--rig",
        "serial",
        "--config",
        config.to_str().unwrap(),
        "--protocol",
        protocol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn the_station_runs_the_kinematic_rig_served_by_simrig_start_to_finish() {
    let dir = scratch("serial-kinematic");
    let link = dir.join("rig.link");
    let simrig = Simrig::start(
        &workspace("scenes/kinematic-rig.toml"),
        &link,
        &["--pace", "5"],
    );
    let out = dir.join("run.mcap");
    let run = run_serial(
        &rig_toml(&dir, &link),
        &workspace("tests/data/serial-protocol.toml"),
        &out,
    );
    let said = simrig.stop();
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(
        text(&run.stdout).contains("5 pressure steps (0 unsettled)"),
        "{}",
        text(&run.stdout)
    );
    let link_line = text(&run.stderr);
    assert!(
        link_line.contains("0 CRC errors, 0 frames missing"),
        "{link_line}"
    );
    assert!(said.contains("1 handshakes"), "{said}");
    // The recording is a run like any other: the analysis reads it (Φ from rig.toml's sample).
    let results = common::analyze_json(&out, &dir.join("analysis"));
    assert_eq!(
        results["runs"].as_array().map(Vec::len),
        Some(1),
        "{results}"
    );
    // Φ = 0.5 m² / (1 m × L_y) with L_y = 1 m less 10 µm per N/m at P_w = 2.5 N/m.
    let phi = results["shear"][0]["phi_before"]["mean"].as_f64().unwrap();
    assert!((phi - 0.5 / 0.999975).abs() < 1e-6, "Φ = {phi}");
    assert_eq!(
        results["shear"][0]["friction"].as_f64(),
        Some(0.4),
        "{results}"
    );
    let dilation = results["shear"][0]["mean_dilation_m"]["mean"]
        .as_f64()
        .unwrap();
    assert!(dilation > 1e-6, "⟨δ⟩ = {dilation} m");
}

#[test]
fn the_station_runs_a_dem_stage_served_by_simrig_start_to_finish() {
    let dir = scratch("serial-dem");
    let link = dir.join("rig.link");
    let simrig = Simrig::start(&workspace("tests/data/dem-stage-small.toml"), &link, &[]);
    let out = dir.join("run.mcap");
    let run = shearcell(&[
        "run",
        "--rig",
        "serial",
        "--port",
        link.to_str().unwrap(),
        "--protocol",
        workspace("tests/data/stage-protocol.toml")
            .to_str()
            .unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    simrig.stop();
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(
        text(&run.stdout).contains("(0 unsettled)"),
        "{}",
        text(&run.stdout)
    );
}

#[test]
fn ctrl_c_stops_the_run_and_the_cell_and_finishes_the_log() {
    let dir = scratch("serial-ctrl-c");
    let link = dir.join("rig.link");
    let simrig = Simrig::start(
        &workspace("scenes/kinematic-rig.toml"),
        &link,
        &["--pace", "1"],
    );
    // A long shear: the run is still going when ctrl-c comes.
    let protocol = dir.join("long.toml");
    std::fs::write(
        &protocol,
        std::fs::read_to_string(workspace("tests/data/serial-protocol.toml"))
            .unwrap()
            .replace("duration_s = 0.5", "duration_s = 60.0")
            .replace(
                "averaging_window_s = [0.1, 0.5]",
                "averaging_window_s = [0.1, 60.0]",
            ),
    )
    .unwrap();
    let out = dir.join("run.mcap");
    let mut run = bin()
        .args(["run", "--rig", "serial", "--config"])
        .arg(rig_toml(&dir, &link))
        .arg("--protocol")
        .arg(&protocol)
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    signal(&run, nix::sys::signal::Signal::SIGINT);
    let status = run.wait().unwrap();
    let said = simrig.stop();
    assert_eq!(status.code(), Some(1));
    // The controller got the e-stop (once), and the log is whole with the cause on /rig/state.
    assert!(said.contains("(1 e-stop or stop commands)"), "{said}");
    let csv = shearcell(&["export", out.to_str().unwrap(), "--topic", "/rig/state"]);
    assert!(csv.status.success(), "{}", text(&csv.stderr));
    let last = text(&csv.stdout).lines().last().unwrap().to_string();
    assert!(last.contains("stopped: ctrl-c"), "{last}");
    let recovered = shearcell(&[
        "export",
        out.to_str().unwrap(),
        "--topic",
        "/sensor/displacement",
    ]);
    assert!(
        text(&recovered.stderr).is_empty(),
        "no truncation: {}",
        text(&recovered.stderr)
    );
}

/// The digital twin end to end, as a lab rehearsal runs it: `simrig --per-device` serving the
/// analytic pack, `run` with rigs/twin.toml (its ports rewritten to where simrig serves them)
/// and the lab's protocol in short, then `analyze`: no sample out of range, no disagreement
/// over the sample, and a physical Φ and X_n. Paced at 5× real time: unpaced, the slow devices'
/// ports would buffer seconds ahead of the sensor's, and the force feedback would act late.
#[test]
fn the_twin_rehearses_the_lab_run_with_rigs_twin_toml() {
    let dir = scratch("serial-twin");
    let link = dir.join("twin");
    let simrig = Simrig::start(
        &workspace("scenes/analytic-rig.toml"),
        &link,
        &["--per-device", "--pace", "5"],
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while !["stage", "gauge", "sensor", "clamps", "drive"]
        .iter()
        .all(|d| link.join(d).exists())
    {
        assert!(Instant::now() < deadline, "simrig did not serve every port");
        std::thread::sleep(Duration::from_millis(10));
    }
    let config = dir.join("twin.toml");
    let shipped = std::fs::read_to_string(workspace("rigs/twin.toml")).unwrap();
    assert!(shipped.contains("\"/tmp/shearcell-twin/drive\""));
    std::fs::write(
        &config,
        shipped.replace("/tmp/shearcell-twin", link.to_str().unwrap()),
    )
    .unwrap();
    let out = dir.join("run.mcap");
    let run = run_serial(&config, &workspace("tests/data/twin-protocol.toml"), &out);
    let said = simrig.stop();
    let stderr = text(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(said.contains("5 handshakes"), "{said}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(stderr.contains(" 0 out of range;"), "{stderr}");
    assert!(
        text(&run.stdout).contains("14 pressure steps (0 unsettled)"),
        "{}",
        text(&run.stdout)
    );
    let results = common::analyze_json(&out, &dir.join("analysis"));
    let training = &results["training"][0];
    assert_eq!(training["friction"].as_f64(), Some(0.5), "{results}");
    let phi_at_max: Vec<f64> = training["phi_at_max"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["value"]["mean"].as_f64().unwrap())
        .collect();
    assert_eq!(phi_at_max.len(), 2, "{results}");
    let phi = results["shear"][0]["phi_before"]["mean"].as_f64().unwrap();
    for phi in phi_at_max.iter().chain([&phi]) {
        assert!((0.75..0.90).contains(phi), "Φ = {phi}: {results}");
    }
    // The pack compacts with training: X_1 = Φ_2 − Φ_1 > 0, finite.
    let x1 = training["x"][0]["value"]["mean"].as_f64().unwrap();
    assert!(
        x1.is_finite() && x1 > 0.0 && x1 < 0.05,
        "X_1 = {x1}: {results}"
    );
}

/// rig.toml's sensor range against what arrives: a run whose displacement samples are mostly
/// out of range ends with a warning naming the counts and the range, exit status 1, and a
/// whole log.
#[test]
fn a_run_whose_sensor_is_mostly_out_of_range_exits_1_with_the_counts() {
    let dir = scratch("serial-out-of-range");
    let link = dir.join("rig.link");
    let simrig = Simrig::start(
        &workspace("scenes/kinematic-rig.toml"),
        &link,
        &["--pace", "5"],
    );
    let config = rig_toml(&dir, &link);
    let text_of = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text_of.replace(
            "watchdog_ms = 500\n",
            "watchdog_ms = 500\ndisplacement_range_m = [1.0, 2.0]\n",
        ),
    )
    .unwrap();
    let out = dir.join("run.mcap");
    let run = run_serial(&config, &workspace("tests/data/serial-protocol.toml"), &out);
    simrig.stop();
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("displacement samples (100.00 %) were outside the sensor's range [1, 2] m (rig.toml safety.displacement_range_m): more than 1 % out of range"),
        "{stderr}"
    );
    let recovered = shearcell(&[
        "export",
        out.to_str().unwrap(),
        "--topic",
        "/sensor/displacement",
    ]);
    assert!(recovered.status.success() && text(&recovered.stderr).is_empty());
}

#[test]
fn bad_serial_command_lines_exit_2_and_an_absent_port_exits_1() {
    let protocol = workspace("tests/data/serial-protocol.toml");
    let out = scratch("serial-bad").join("run.mcap");
    let no_config = shearcell(&[
        "run",
        "--rig",
        "serial",
        "--protocol",
        protocol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(no_config.status.code(), Some(2));
    assert!(text(&no_config.stderr).contains("--config rig.toml or --port PATH"));
    let faults = shearcell(&[
        "simrig",
        "--scene",
        workspace("scenes/kinematic-rig.toml").to_str().unwrap(),
        "--link",
        "/tmp/never",
        "--faults",
        "flood@1",
    ]);
    assert_eq!(faults.status.code(), Some(2));
    assert!(text(&faults.stderr).contains("unknown fault 'flood'"));
    let absent = shearcell(&[
        "run",
        "--rig",
        "serial",
        "--port",
        "/nonexistent/ttyUSB9",
        "--protocol",
        protocol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(absent.status.code(), Some(1));
    assert!(text(&absent.stderr).contains("/nonexistent/ttyUSB9: cannot open"));
    assert!(
        !out.exists(),
        "nothing is recorded when the cell cannot be reached"
    );
}

#[test]
fn the_shipped_rig_configs_validate() {
    for rig in ["rigs/lab.toml", "rigs/twin.toml"] {
        let out = shearcell(&["check", workspace(rig).to_str().unwrap()]);
        assert!(out.status.success(), "{rig}: {}", text(&out.stderr));
        assert!(
            text(&out.stdout).contains("rig: 5 ports"),
            "{rig}: {}",
            text(&out.stdout)
        );
    }
}

/// `simrig --link` at an existing file exits 2 and leaves the file (issue 35): only a link, as a
/// killed simrig leaves, is replaced.
#[test]
fn simrig_never_replaces_a_file_at_its_link() {
    let dir = scratch("simrig-precious");
    let precious = dir.join("precious.txt");
    std::fs::write(&precious, "keep me").unwrap();
    let out = shearcell(&[
        "simrig",
        "--scene",
        workspace("scenes/kinematic-rig.toml").to_str().unwrap(),
        "--link",
        precious.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("not a symbolic link"),
        "{}",
        text(&out.stderr)
    );
    let m = std::fs::symlink_metadata(&precious).unwrap();
    assert!(m.file_type().is_file());
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");
    let _ = std::fs::remove_dir_all(dir);
}
