//! End-to-end tests of the log: `shearcell sim --out` writes an MCAP file that the python `mcap`
//! package decodes to exactly what the Rust reader reads; a killed recording reads back to
//! within the flush interval and `shearcell recover` makes it whole; `export` prints a topic.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use shearcell_format::read_log;

mod common;

use common::{bin, run_protocol, run_protocol_args, scratch, text, workspace};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

/// Whether python3 with the `mcap` package is here. CI installs it and sets CI=true, so there a
/// missing package is a failure, not a skip.
fn python_mcap() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok && std::env::var("CI").is_ok() {
        panic!("python3 with the mcap package is required in CI (.ci/run installs it)");
    }
    if !ok {
        eprintln!("skipping: python3 -c 'import mcap' fails (pip install mcap)");
    }
    ok
}

#[test]
fn python_mcap_decodes_every_topic_schema_and_metadata_record_as_written() {
    let dir = scratch("python");
    let run = dir.join("two-disks.mcap");
    let out = bin()
        .args([
            "sim",
            scene("two-disk-collision.toml").to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = read_log(&run).unwrap();
    assert!(log.truncated.is_none());
    if !python_mcap() {
        return;
    }
    let seen = python_reads_what_rust_reads(&run, &log);
    assert!(seen["metadata"]["scene"]["text"]
        .as_str()
        .unwrap()
        .contains("two unit disks"));
    // A protocol run on the DEM rig: phases, shear drive, particles, the protocol metadata.
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let run = dir.join("dem.mcap");
    let out = run_protocol(
        &data.join("dem-rig-small.toml"),
        &data.join("short-protocol.toml"),
        &run,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = read_log(&run).unwrap();
    for topic in [
        "/protocol/phase",
        "/shear/drive",
        "/sim/particles",
        "/sensor/displacement",
    ] {
        assert!(log.channels.contains_key(topic), "{topic}");
    }
    let seen = python_reads_what_rust_reads(&run, &log);
    assert!(seen["metadata"]["protocol"]["text"]
        .as_str()
        .unwrap()
        .contains("particles_interval_s"));
    let _ = std::fs::remove_dir_all(dir);
}

/// Every message of `log` validates against the JSON Schema its channel records (the schemas
/// generated from the message types; Foxglove's own for `/sim/particles/scene`): a struct whose
/// fields drift from its schema fails here.
fn every_message_validates_against_its_channels_schema(log: &shearcell_format::Log) {
    assert!(log.channels.contains_key("/sim/particles/scene"));
    for (topic, channel) in &log.channels {
        let schema: serde_json::Value = serde_json::from_slice(&channel.schema).unwrap();
        let validator = jsonschema::validator_for(&schema).unwrap();
        for m in log.topic(topic) {
            let message: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let errors: Vec<String> = validator
                .iter_errors(&message)
                .map(|e| e.to_string())
                .collect();
            assert!(errors.is_empty(), "{topic}: {errors:?}");
        }
    }
}

/// Decode `run` with python `mcap` and check it holds exactly what the Rust reader read: same
/// topics and channels, the same messages in the same order at the same log times, the same
/// metadata. Returns what python saw.
fn python_reads_what_rust_reads(run: &Path, log: &shearcell_format::Log) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_log.py");
    let py = Command::new("python3")
        .arg(&script)
        .arg(run)
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let seen: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    // Same topics, same channels, same messages in the same order, same log times.
    assert_eq!(
        seen["topics"].as_object().unwrap().len(),
        log.channels.len()
    );
    for (topic, channel) in &log.channels {
        let t = &seen["topics"][topic];
        assert_eq!(t["schema_name"], channel.schema_name.as_str());
        assert_eq!(t["schema_encoding"], "jsonschema");
        assert_eq!(t["message_encoding"], "json");
        let ours: Vec<serde_json::Value> = log
            .topic(topic)
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        assert_eq!(t["messages"].as_array().unwrap(), &ours, "topic {topic}");
        let times: Vec<u64> = log.topic(topic).map(|m| m.log_time_nanos).collect();
        assert_eq!(
            t["log_time_ns"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap())
                .collect::<Vec<_>>(),
            times
        );
    }
    for (name, entries) in &log.metadata {
        let m = seen["metadata"][name].as_object().unwrap();
        assert_eq!(m.len(), entries.len(), "metadata {name}");
        for (k, v) in entries {
            assert_eq!(m[k], v.as_str(), "metadata {name}.{k}");
        }
    }
    seen
}

/// `shearcell ARGS` killed with SIGKILL after `ms` milliseconds (the writer closes a chunk at
/// least every second, so after a few seconds some are on disk).
fn killed_after(args: &[&str], ms: u64) {
    let mut child = bin()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(ms));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
}

/// A killed log as read, and as `recover` rewrites it into `fixed`: the same messages and the
/// same metadata records (issue 35 saw a recovery that kept every message and dropped the run,
/// scene and protocol records; not reproduced here, and held by this).
fn read_and_recover(run: &Path, fixed: &Path) -> shearcell_format::Log {
    let log = read_log(run).unwrap();
    assert!(log.truncated.is_some(), "a killed recording has no footer");
    assert!(!log.messages.is_empty(), "flushed chunks must be readable");
    assert!(log.metadata("run").is_some() && log.metadata("scene").is_some());
    let out = bin()
        .args(["recover", run.to_str().unwrap(), fixed.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("recovered"));
    let whole = read_log(fixed).unwrap();
    assert!(whole.truncated.is_none());
    assert_eq!(whole.messages, log.messages);
    assert_eq!(whole.metadata, log.metadata);
    log
}

#[test]
fn a_killed_recording_reads_back_and_recover_makes_it_whole() {
    let dir = scratch("killed");
    let run = dir.join("killed.mcap");
    let preparation = scene("paper-preparation.toml");
    let args = [
        "sim",
        preparation.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--quiet",
    ];
    killed_after(&args, 3500);
    let fixed = dir.join("fixed.mcap");
    let log = read_and_recover(&run, &fixed);
    let csv = bin()
        .args([
            "export",
            fixed.to_str().unwrap(),
            "--topic",
            "/sim/diagnostics",
        ])
        .output()
        .unwrap();
    assert!(csv.status.success());
    let text = String::from_utf8(csv.stdout).unwrap();
    assert!(text.starts_with("t_s,"), "{text}");
    assert_eq!(
        text.lines().count(),
        1 + log.topic("/sim/diagnostics").count()
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// A protocol run killed mid-training keeps its protocol record through `recover` as well.
#[test]
fn a_killed_protocol_run_recovers_with_its_protocol_record() {
    let dir = scratch("killed-protocol");
    let run = dir.join("killed.mcap");
    let (scene, protocol) = (
        workspace("campaigns/reproduction/scene.toml"),
        workspace("campaigns/reproduction/protocol.toml"),
    );
    killed_after(&run_protocol_args(&scene, &protocol, &run), 2500);
    let log = read_and_recover(&run, &dir.join("fixed.mcap"));
    assert!(log.metadata("protocol").is_some());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn recover_saves_the_chunks_around_a_corrupt_record_and_exits_1_when_nothing_is_left() {
    use shearcell_format::messages::Pressure;
    use shearcell_format::{LogOptions, LogWriter};
    let dir = scratch("recover-corrupt");
    let run = dir.join("run.mcap");
    let options = LogOptions {
        flush_interval: std::time::Duration::from_secs(3600),
        chunk_size: 4 << 10,
        ..LogOptions::default()
    };
    let mut w = LogWriter::create(&run, options).unwrap();
    let entries = [("id".to_string(), "corrupt".to_string())].into();
    w.write_metadata("run", &entries).unwrap();
    for k in 0..1000 {
        w.log(&Pressure {
            t_s: f64::from(k) / 100.0,
            pressure_n_per_m: f64::from(k),
        })
        .unwrap();
    }
    w.finish().unwrap();
    // The metadata record's map length made huge (the record right after the header), and a
    // byte in the middle of the data: each costs only what it hits.
    let mut bytes = std::fs::read(&run).unwrap();
    let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
    let metadata = 8 + 9 + header_len;
    assert_eq!(
        bytes[metadata], 0x0c,
        "a metadata record follows the header"
    );
    let name_len = u32::from_le_bytes(bytes[metadata + 9..metadata + 13].try_into().unwrap());
    bytes[metadata + 13 + name_len as usize + 3] ^= 0x80;
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    let broken = dir.join("broken.mcap");
    std::fs::write(&broken, &bytes).unwrap();
    let fixed = dir.join("fixed.mcap");
    let out = bin()
        .args(["recover", broken.to_str().unwrap(), fixed.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let saved = read_log(&fixed).unwrap();
    assert!(saved.truncated.is_none());
    assert!(saved.messages.len() >= 800, "{stdout}");
    assert!(
        stdout.contains(&format!(
            "{} of 1000 messages recovered into {}",
            saved.messages.len(),
            fixed.display()
        )),
        "{stdout}"
    );
    assert!(stdout.contains("skipped"), "{stdout}");
    // Nothing but garbage after the magic: nothing to recover, exit 1.
    let mut garbage = bytes[..8].to_vec();
    garbage.extend((0..4096u32).map(|k| (k.wrapping_mul(2654435761) >> 13) as u8));
    std::fs::write(&broken, &garbage).unwrap();
    let out = bin()
        .args([
            "recover",
            broken.to_str().unwrap(),
            fixed.to_str().unwrap(),
            "--force",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("0 of an unknown total messages recovered"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_logs_exit_2_naming_the_file() {
    let dir = scratch("bad");
    let notes = dir.join("notes.mcap");
    std::fs::write(&notes, "not a log").unwrap();
    for args in [
        vec!["export", notes.to_str().unwrap(), "--topic", "/x"],
        vec!["recover", notes.to_str().unwrap(), "/tmp/never.mcap"],
    ] {
        let out = bin().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("notes.mcap") && err.contains("not an MCAP log"),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn run_on_the_kinematic_rig_records_the_protocol_and_its_phases() {
    let dir = scratch("run");
    let out = dir.join("kinematic.mcap");
    let protocol = Path::new(env!("CARGO_MANIFEST_DIR")).join("protocols/paper-sim.toml");
    let result = run_protocol(&scene("kinematic-rig.toml"), &protocol, &out);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(String::from_utf8_lossy(&result.stdout)
        .contains("21 phases, 362 pressure steps (0 unsettled)"));
    let log = read_log(&out).unwrap();
    assert!(log.truncated.is_none());
    assert!(log.metadata("protocol").unwrap()["text"].contains("training cycles"));
    let starts = log
        .topic("/protocol/phase")
        .filter(|m| String::from_utf8_lossy(&m.data).contains("\"event\":\"start\""))
        .count();
    assert_eq!(starts, 21);
    // Without a scene: a clear refusal.
    let no_scene = bin()
        .args([
            "run",
            "--rig",
            "sim",
            "--protocol",
            protocol.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(no_scene.status.code(), Some(2));
    // The analytic rig runs the same protocol, its pack compacting as it trains.
    let analytic = run_protocol(&scene("analytic-rig.toml"), &protocol, &dir.join("a.mcap"));
    assert!(
        analytic.status.success(),
        "{}",
        String::from_utf8_lossy(&analytic.stderr)
    );
    assert!(String::from_utf8_lossy(&analytic.stdout)
        .contains("21 phases, 362 pressure steps (0 unsettled)"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn run_on_the_dem_rig_holds_each_pressure_step_at_equilibrium() {
    let dir = scratch("dem");
    let out = dir.join("dem.mcap");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let result = run_protocol(
        &data.join("dem-rig-small.toml"),
        &data.join("short-protocol.toml"),
        &out,
    );
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        String::from_utf8_lossy(&result.stdout)
            .contains("5 phases, 6 pressure steps (0 unsettled)"),
        "{}",
        String::from_utf8_lossy(&result.stdout)
    );
    let log = read_log(&out).unwrap();
    every_message_validates_against_its_channels_schema(&log);
    let value = |m: &shearcell_format::LogMessage| {
        serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()
    };
    let pressures: Vec<(f64, f64)> = log
        .topic("/sensor/pressure")
        .map(&value)
        .map(|v| {
            (
                v["t_s"].as_f64().unwrap(),
                v["pressure_n_per_m"].as_f64().unwrap(),
            )
        })
        .collect();
    // The gauge reads the load on the top wall: the applied pressure plus the piston's weight
    // per length, M g / L_x = 5 m g / 10 d = 0.4905 N/m. At a settled step (kinetic energy below
    // 1e-12 J per grain) the residual dynamic forces are far below 2% of that.
    let mut checked = 0;
    for m in log.topic("/protocol/phase") {
        let e = value(m);
        if e["event"] != "step" {
            continue;
        }
        assert_eq!(e["settled"], true);
        let (t, target) = (
            e["t_s"].as_f64().unwrap(),
            e["target_pressure_n_per_m"].as_f64().unwrap(),
        );
        let (_, gauge) = *pressures
            .iter()
            .rev()
            .find(|(tp, _)| *tp <= t + 1e-9)
            .unwrap();
        let expect = target + 0.4905;
        assert!(
            (gauge - expect).abs() / expect < 0.02,
            "step {target} N/m: gauge {gauge}, expected {expect}"
        );
        checked += 1;
    }
    assert_eq!(checked, 6);
    // Every particle every 0.1 s of rig time (the protocol asks for it): grains and walls.
    let pictures: Vec<serde_json::Value> = log.topic("/sim/particles").map(&value).collect();
    let end = pressures.last().unwrap().0;
    assert_eq!(pictures.len(), (end / 0.1).floor() as usize + 1);
    let kinds = pictures[0]["kind"].as_array().unwrap();
    assert_eq!(kinds.iter().filter(|k| k.as_u64() == Some(0)).count(), 60);
    assert!(kinds.iter().any(|k| k.as_u64() == Some(1)));
    assert_eq!(pictures[0]["x_m"].as_array().unwrap().len(), kinds.len());
    // The displacement sensor runs at 10 kHz of simulated time throughout.
    let samples: usize = log
        .topic("/sensor/displacement")
        .map(|m| value(m)["displacement_m"].as_array().unwrap().len())
        .sum();
    let end = pressures.last().unwrap().0;
    assert!(
        (samples as f64 - end * 10_000.0).abs() < 200.0,
        "{samples} samples in {end} s"
    );
    let _ = std::fs::remove_dir_all(dir);
}
