//! End-to-end tests of the `shearcell` binary: the shipped scenes validate, bad scenes give
//! precise errors and exit status 2, `sim --csv` writes every sample, `bench step` and `bench
//! campaign` end with their machine-readable lines.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

mod common;

use common::{bin, scratch, shearcell, text};

#[test]
fn every_shipped_scene_validates() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&scenes).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = shearcell(&["check", path.to_str().unwrap()]);
            assert!(
                out.status.success(),
                "{}: {}",
                path.display(),
                text(&out.stderr)
            );
            assert!(text(&out.stdout).contains("ok"), "{}", text(&out.stdout));
            // The paper's scene follows the load (its fixed dt is set by the preparation's fall),
            // and the summary says so; the others keep the fixed dt.
            let follows_load = path.ends_with("paper-preparation.toml");
            assert_eq!(
                text(&out.stdout).contains("re-derived from 2 × the load at each protocol step"),
                follows_load,
                "{}",
                text(&out.stdout)
            );
            n += 1;
        }
    }
    assert!(n >= 3, "only {n} scenes found");
}

#[test]
fn every_shipped_protocol_validates_and_a_bad_one_exits_2() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("protocols");
    for name in ["paper-sim.toml", "lab.toml"] {
        let out = shearcell(&["check", dir.join(name).to_str().unwrap()]);
        assert!(out.status.success(), "{name}: {}", text(&out.stderr));
        assert!(
            text(&out.stdout).contains("ok — protocol: 9 training cycles"),
            "{}",
            text(&out.stdout)
        );
    }
    let scratch = scratch("bad-protocol");
    let bad = scratch.join("bad.toml");
    let good = std::fs::read_to_string(dir.join("paper-sim.toml")).unwrap();
    std::fs::write(&bad, good.replace("duration_s = 22.4", "duration_s = 0.0")).unwrap();
    let out = shearcell(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("bad.toml: shear.duration_s: expected a finite number > 0"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(scratch);
}

#[test]
fn bad_scenes_name_the_file_and_the_field_and_exit_2() {
    let dir = scratch("bad");
    let cases = [
        // Unknown field.
        ("cell = { width = 10.0, height = 10.0, depth = 1.0 }\n[grains]\nkind = \"list\"\ndisks = [ { x = 1.0, y = 1.0 } ]\n", "depth"),
        // Wrong type, with the line.
        ("cell = { width = \"wide\", height = 10.0 }\n[grains]\nkind = \"list\"\ndisks = [ { x = 1.0, y = 1.0 } ]\n", "cell.width"),
        // Unknown effect kind.
        ("cell = { width = 10.0, height = 10.0 }\n[grains]\nkind = \"list\"\ndisks = [ { x = 1.0, y = 1.0 } ]\n[[effect]]\nkind = \"magnetism\"\n", "magnetism"),
        // Invalid value.
        ("cell = { width = -1.0, height = 10.0 }\n[grains]\nkind = \"list\"\ndisks = [ { x = 1.0, y = 1.0 } ]\n", "cell.width: expected a finite number > 0, got -1"),
        // Missing section.
        ("cell = { width = 10.0, height = 10.0 }\n", "grains"),
    ];
    for (k, (body, expect)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{k}.toml"));
        std::fs::write(&path, body).unwrap();
        let out = shearcell(&["check", path.to_str().unwrap()]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {k}: {err}");
        assert!(
            err.contains(&format!("bad{k}.toml")),
            "case {k} does not name the file: {err}"
        );
        assert!(
            err.contains(expect),
            "case {k} does not say {expect:?}: {err}"
        );
    }
    let out = shearcell(&["check", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("missing.toml: cannot read"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn sim_writes_every_sample_as_csv() {
    let dir = scratch("sim");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/two-disk-collision.toml");
    let out = shearcell(&[
        "sim",
        scene.to_str().unwrap(),
        "--csv",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("observables.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("t,wall_gap,top_pressure"));
    // t = 0 and every 0.002 up to 0.2: 101 samples.
    assert_eq!(lines.len(), 1 + 101, "{} lines", lines.len());
    // The disks collide and separate: contacts appear in some row and the last row has none.
    let contacts: Vec<usize> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(6).unwrap().parse().unwrap())
        .collect();
    assert!(contacts.contains(&1) && *contacts.last().unwrap() == 0);
    assert!(
        text(&out.stdout).contains("t = 0.2"),
        "{}",
        text(&out.stdout)
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_failing_run_keeps_its_samples_and_exits_1() {
    let dir = scratch("escape");
    let scene = dir.join("escape.toml");
    std::fs::write(
        &scene,
        "cell = { width = 10.0, height = 5.0 }\n[grains]\nkind = \"list\"\ndisks = [ { x = 5.0, y = 2.0, vy = 10.0 } ]\n\
         [[effect]]\nkind = \"periodic_x\"\n[[effect]]\nkind = \"bottom_wall\"\n[run]\nduration = 5.0\nsample_interval = 0.1\n",
    )
    .unwrap();
    let out = shearcell(&[
        "sim",
        scene.to_str().unwrap(),
        "--csv",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("escaped the cell"),
        "{}",
        text(&out.stderr)
    );
    // The disk leaves y = 3 H = 15 at t ≈ 1.4: the samples before are on disk.
    let csv = std::fs::read_to_string(dir.join("observables.csv")).unwrap();
    assert!(csv.lines().count() > 10, "{csv}");
    let _ = std::fs::remove_dir_all(dir);
}

/// The number on a bench's last line, `NAME=<float>` (`prefix` is `NAME=`).
fn last_figure(stdout: &str, prefix: &str) -> f64 {
    let last = stdout.lines().last().unwrap();
    last.strip_prefix(prefix).expect(last).parse().unwrap()
}

#[test]
fn bench_step_ends_with_its_figure() {
    let dir = scratch("bench");
    let cache = dir.join("settled.snap");
    let out = shearcell(&[
        "bench",
        "step",
        "--grains-per-species",
        "40",
        "--steps",
        "20",
        "--segments",
        "2",
        "--cache",
        cache.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let value = last_figure(&text(&out.stdout), "ns_per_particle_step=");
    assert!(value > 0.0 && value.is_finite());
    assert!(cache.exists(), "the settled pack is cached");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bench_step_speedup_gives_every_stage_on_one_and_two_threads() {
    let dir = scratch("bench-speedup");
    let cache = dir.join("settled.snap");
    let args = |threads: &'static str| {
        vec![
            "bench".to_string(),
            "step".to_string(),
            "--threads".to_string(),
            threads.to_string(),
            "--grains-per-species".to_string(),
            "40".to_string(),
            "--steps".to_string(),
            "20".to_string(),
            "--segments".to_string(),
            "3".to_string(),
            "--speedup".to_string(),
            "--cache".to_string(),
            cache.to_str().unwrap().to_string(),
        ]
    };
    let two: Vec<String> = args("2");
    let out = shearcell(&two.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for stage in ["step", "grains", "walls", "neighbours", "contacts"] {
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{stage} ")))
            .unwrap_or_else(|| panic!("no {stage} line in {stdout}"));
        // `NAME  1.23x [q1, q3]  (s on 1, s on 2)`: a positive ratio and both times measured.
        let ratio: f64 = line
            .split_whitespace()
            .nth(1)
            .unwrap()
            .trim_end_matches('x')
            .parse()
            .unwrap();
        assert!(ratio.is_finite() && ratio > 0.0, "{line}");
    }
    assert!(last_figure(&stdout, "ns_per_particle_step=") > 0.0);
    // One thread has nothing to compare with: a usage error.
    let one: Vec<String> = args("1");
    let out = shearcell(&one.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("--speedup"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_reader_that_stopped_reading_is_not_an_error() {
    // `shearcell bench step | head -1`: the reader is gone before the bench prints. The pipe's
    // read end is closed before the command starts, so every write fails (no race). The
    // command must finish its work (the cache it writes is there), exit 0 and not panic.
    let dir = scratch("closed-pipe");
    let cache = dir.join("settled.snap");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = bin()
        .args([
            "bench",
            "step",
            "--grains-per-species",
            "20",
            "--steps",
            "10",
            "--segments",
            "1",
            "--cache",
            cache.to_str().unwrap(),
        ])
        .stdout(writer)
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(cache.exists(), "the bench did its work");
    let _ = std::fs::remove_dir_all(dir);
}

/// A full disk on standard output loses results: `analyze > /dev/full` exits 1 without a panic
/// (it had exited 0 with --json and panicked without), its files still written; an earlier
/// analysis is replaced only with --force (issue 35).
#[test]
fn a_full_standard_output_exits_1_and_still_writes_the_files() {
    let full = std::path::Path::new("/dev/full");
    if !full.exists() {
        eprintln!("skipping: no /dev/full");
        return;
    }
    let dir = scratch("full-stdout");
    let log = dir.join("run.mcap");
    let run = common::run_protocol(
        &common::workspace("scenes/analytic-rig.toml"),
        &common::workspace("tests/data/short-protocol.toml"),
        &log,
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    for json in [false, true] {
        let out_dir = dir.join(format!("analysis-{json}"));
        let mut args = vec![
            "analyze",
            log.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        if json {
            args.push("--json");
        }
        let out = bin()
            .args(&args)
            .stdout(std::fs::OpenOptions::new().write(true).open(full).unwrap())
            .output()
            .unwrap();
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "--json {json}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(stderr.contains("No space left"), "{stderr}");
        assert!(out_dir.join("results.json").is_file());
    }
    // An earlier analysis is replaced only with --force (issue 35).
    let earlier = dir.join("analysis-false");
    let again = shearcell(&[
        "analyze",
        log.to_str().unwrap(),
        "--out",
        earlier.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again.stderr));
    assert!(
        text(&again.stderr).contains("give --force"),
        "{}",
        text(&again.stderr)
    );
    let forced = shearcell(&[
        "analyze",
        log.to_str().unwrap(),
        "--out",
        earlier.to_str().unwrap(),
        "--force",
    ]);
    assert!(forced.status.success(), "{}", text(&forced.stderr));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bench_campaign_ends_with_its_figure_and_writes_the_cost_file() {
    let dir = scratch("bench-campaign");
    let campaign =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/campaign-small/campaign.toml");
    let cost = dir.join("cost.toml");
    let out = shearcell(&[
        "bench",
        "campaign",
        campaign.to_str().unwrap(),
        "--shear-fraction",
        "0.1",
        "--out",
        cost.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("assumption: CPU time is linear in simulated time"),
        "{stdout}"
    );
    let value = last_figure(&stdout, "cpu_hours=");
    assert!(value > 0.0 && value.is_finite());
    let file = std::fs::read_to_string(&cost).unwrap();
    assert!(
        file.contains("[units]") && file.contains("[projection]"),
        "{file}"
    );
    // A fraction outside (0, 1] is the user's mistake: exit 2.
    let out = shearcell(&[
        "bench",
        "campaign",
        campaign.to_str().unwrap(),
        "--shear-fraction",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_killed_run_keeps_every_sample_written_so_far() {
    let dir = scratch("killed");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/demo.toml");
    let mut child = bin()
        .args([
            "sim",
            scene.to_str().unwrap(),
            "--csv",
            dir.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let csv = dir.join("observables.csv");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let lines = |p: &Path| {
        std::fs::read_to_string(p)
            .map(|s| s.lines().count())
            .unwrap_or(0)
    };
    while lines(&csv) < 4 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().count() >= 4, "samples lost: {text}");
    // Every line on disk is a whole sample.
    for line in text.lines().skip(1) {
        assert_eq!(line.split(',').count(), 9, "partial line {line:?}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// An output never replaces an input, and an existing output needs --force (issue:
/// reliability — `sim victim.toml --out victim.toml` destroyed the scene).
#[test]
fn outputs_never_replace_inputs_or_existing_files_unless_forced() {
    let dir = scratch("no-overwrite");
    let scene = dir.join("victim.toml");
    let original =
        std::fs::read_to_string(common::workspace("scenes/two-disk-collision.toml")).unwrap();
    std::fs::write(&scene, &original).unwrap();
    let s = scene.to_str().unwrap();
    let out = shearcell(&["sim", s, "--out", s, "--quiet"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("is the input"),
        "{}",
        text(&out.stderr)
    );
    let out = shearcell(&["sim", s, "--out", s, "--quiet", "--force"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "--force never writes over an input"
    );
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), original);

    let log = dir.join("run.mcap");
    let l = log.to_str().unwrap();
    assert!(shearcell(&["sim", s, "--out", l, "--quiet"])
        .status
        .success());
    let first = std::fs::read(&log).unwrap();
    let again = shearcell(&["sim", s, "--out", l, "--quiet"]);
    assert_eq!(again.status.code(), Some(2));
    assert!(
        text(&again.stderr).contains("exists; give --force"),
        "{}",
        text(&again.stderr)
    );
    assert_eq!(
        std::fs::read(&log).unwrap(),
        first,
        "the earlier log is untouched"
    );
    assert!(shearcell(&["sim", s, "--out", l, "--quiet", "--force"])
        .status
        .success());

    let protocol = common::workspace("tests/data/short-protocol.toml");
    let kinematic = common::workspace("scenes/kinematic-rig.toml");
    let run = common::run_protocol(&kinematic, &protocol, &log);
    assert_eq!(run.status.code(), Some(2), "run --out over an existing log");
    let recovered = shearcell(&["recover", l, l]);
    assert_eq!(
        recovered.status.code(),
        Some(2),
        "recover over its own input"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// A run its rig refuses (the scene's top wall is a piston, the protocol drives a stage) exits 2
/// and leaves `--out` as it was: a log `--force` was told to replace stays whole, and no stub
/// is left where there was nothing, so the corrected run is not refused as "exists"; the same
/// for a shear too fast for the scene's dt (issue 35).
#[test]
fn a_refused_run_leaves_its_output_as_it_was() {
    let dir = scratch("refused-run");
    let piston = common::workspace("tests/data/dem-rig-small.toml");
    let stage_protocol = common::workspace("tests/data/stage-protocol.toml");
    let kinematic = common::workspace("scenes/kinematic-rig.toml");
    let short = common::workspace("tests/data/short-protocol.toml");
    let keep = dir.join("keep.mcap");
    assert!(common::run_protocol(&kinematic, &short, &keep)
        .status
        .success());
    let good = std::fs::read(&keep).unwrap();
    let refused = shearcell(&[
        "run",
        "--rig",
        "sim",
        "--scene",
        piston.to_str().unwrap(),
        "--protocol",
        stage_protocol.to_str().unwrap(),
        "--out",
        keep.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused.stderr));
    assert!(
        std::fs::read(&keep).unwrap() == good,
        "the good log was replaced"
    );

    let fresh = dir.join("fresh.mcap");
    let refused = common::run_protocol(&piston, &stage_protocol, &fresh);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused.stderr));
    assert!(!fresh.exists(), "a refused run left a file");

    // A shear rate the scene's dt cannot resolve (the wall would jump 10⁸ d a step) is refused
    // before anything runs, at its field (it used to run and fail mid-shear, "escaped the cell").
    let fast = dir.join("fast.toml");
    let short_text = std::fs::read_to_string(&short).unwrap();
    std::fs::write(
        &fast,
        short_text.replace("rate_per_s = 0.2", "rate_per_s = 1e12"),
    )
    .unwrap();
    let refused = common::run_protocol(&piston, &fast, &fresh);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused.stderr));
    assert!(
        text(&refused.stderr).contains("fast.toml: shear.rate_per_s: "),
        "{}",
        text(&refused.stderr)
    );
    assert!(!fresh.exists(), "a refused run left a file");
    let _ = std::fs::remove_dir_all(dir);
}

/// `recover` writes nothing where nothing can be recovered (so the retry is not refused by an
/// empty file), and refuses a device node named as its output, even with --force, instead of
/// replacing the node with a file (issue 35).
#[test]
fn recover_writes_nothing_it_cannot_fill_and_never_replaces_a_device() {
    let dir = scratch("recover-outputs");
    let log = dir.join("run.mcap");
    let run = common::run_protocol(
        &common::workspace("scenes/kinematic-rig.toml"),
        &common::workspace("tests/data/short-protocol.toml"),
        &log,
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let bytes = std::fs::read(&log).unwrap();
    // The header and the first records only: no chunk, no message.
    let stub = dir.join("stub.mcap");
    std::fs::write(&stub, &bytes[..60]).unwrap();
    let fixed = dir.join("fixed.mcap");
    let failed = shearcell(&["recover", stub.to_str().unwrap(), fixed.to_str().unwrap()]);
    assert_eq!(failed.status.code(), Some(1), "{}", text(&failed.stderr));
    assert!(
        text(&failed.stderr).contains("no message could be recovered"),
        "{}",
        text(&failed.stderr)
    );
    assert!(!fixed.exists(), "a failed recover left a file");
    assert!(!dir.join("fixed.mcap.partial").exists());

    // A copy of /dev/null (root only: skipped where mknod is refused).
    let node = dir.join("null");
    let made = std::process::Command::new("mknod")
        .arg(&node)
        .args(["c", "1", "3"])
        .output();
    if !made.is_ok_and(|o| o.status.success()) {
        eprintln!("skipping the device case: mknod refused here");
        let _ = std::fs::remove_dir_all(dir);
        return;
    }
    let into = shearcell(&[
        "recover",
        log.to_str().unwrap(),
        node.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(into.status.code(), Some(2), "{}", text(&into.stderr));
    assert!(
        text(&into.stderr).contains("not a file"),
        "{}",
        text(&into.stderr)
    );
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::symlink_metadata(&node)
            .unwrap()
            .file_type()
            .is_char_device(),
        "the device node was replaced"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// An input that is not a regular file is refused at once (exit 2), naming it: a FIFO without a
/// writer had blocked `check` forever, and /dev/zero was read to 2 GB (issue 35).
#[test]
fn fifos_and_devices_as_inputs_are_refused_at_once() {
    let dir = scratch("fifo-input");
    let fifo = dir.join("scene.toml");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    let mut inputs = vec![std::path::PathBuf::from("/dev/zero")];
    if made.is_ok_and(|s| s.success()) {
        inputs.push(fifo);
    }
    for input in &inputs {
        let started = std::time::Instant::now();
        let out = shearcell(&["check", input.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
        let err = text(&out.stderr);
        assert!(
            err.contains(input.to_str().unwrap()) && err.contains("not a file"),
            "{err}"
        );
        assert!(started.elapsed() < std::time::Duration::from_secs(10));
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// Folders, binary or UTF-16 files and files of no known kind are bad input (exit 2), named.
#[test]
fn inputs_that_are_not_text_files_of_a_known_kind_exit_2() {
    let dir = scratch("bad-kinds");
    let folder = dir.join("folder.toml");
    std::fs::create_dir_all(&folder).unwrap();
    let utf16 = dir.join("utf16.toml");
    let mut bytes = vec![0xff, 0xfe];
    for c in "[training]\ncycles = 1\n".encode_utf16() {
        bytes.extend(c.to_le_bytes());
    }
    std::fs::write(&utf16, bytes).unwrap();
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let protocol = common::workspace("protocols/paper-sim.toml");
    let p = protocol.to_str().unwrap();
    let f = folder.to_str().unwrap();
    let out_log = dir.join("x.mcap");
    let o = out_log.to_str().unwrap();
    for (args, says) in [
        (vec!["check", f], "Is a directory"),
        (
            vec!["check", utf16.to_str().unwrap()],
            "not contain valid UTF-8",
        ),
        (
            vec![
                "run",
                "--rig",
                "sim",
                "--scene",
                f,
                "--protocol",
                p,
                "--out",
                o,
            ],
            "Is a directory",
        ),
        (vec!["export", f, "--topic", "/x"], "Is a directory"),
        (vec!["campaign", f, "--out", o], "Is a directory"),
        (
            vec!["check", empty.to_str().unwrap()],
            "expected a scene (with a [cell] table), a protocol",
        ),
    ] {
        let out = shearcell(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            text(&out.stderr)
        );
        let stderr = text(&out.stderr);
        assert!(
            stderr.to_lowercase().contains(&says.to_lowercase()),
            "{args:?}: {stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "one message, once: {stderr}");
    }
    assert!(!out_log.exists());
    let _ = std::fs::remove_dir_all(dir);
}

/// Without a terminal the dashboard says so and nothing starts (it was a ratatui panic).
#[test]
fn the_dashboard_without_a_terminal_exits_2_before_anything_runs() {
    let dir = scratch("no-terminal");
    let log = dir.join("run.mcap");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--rig",
            "sim",
            "--scene",
            "scenes/kinematic-rig.toml",
            "--protocol",
            "tests/data/short-protocol.toml",
            "--out",
            log.to_str().unwrap(),
        ];
        args.extend(extra);
        bin()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(&args)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap()
    };
    let out = run(&["--dashboard"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("needs a terminal"),
        "{}",
        text(&out.stderr)
    );
    assert!(!log.exists(), "nothing was recorded");
    assert!(run(&[]).status.success());
    let out = bin()
        .args(["replay", log.to_str().unwrap()])
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("needs a terminal"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// A scene whose run is shorter than one step still ends (it looped forever on 5e-324).
#[test]
fn a_run_shorter_than_a_step_ends() {
    let dir = scratch("tiny-run");
    let scene = dir.join("tiny.toml");
    let text_in = std::fs::read_to_string(common::workspace("scenes/two-disk-collision.toml"))
        .unwrap()
        .replace("duration = 0.2", "duration = 5e-324");
    std::fs::write(&scene, text_in).unwrap();
    let out = shearcell(&["sim", scene.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(dir);
}

/// A study's output folder that cannot be made is the user's input (exit 2), named; the study
/// reads nothing else of the user's.
#[test]
fn a_study_into_a_file_exits_2_and_names_it() {
    let dir = scratch("study-out");
    let file = dir.join("not-a-folder");
    std::fs::write(&file, "").unwrap();
    let out = shearcell(&[
        "study",
        "accuracy",
        "--quick",
        "--out",
        file.to_str().unwrap(),
    ]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("study accuracy"), "{err}");
    assert!(
        err.contains("not-a-folder: cannot make the output folder"),
        "{err}"
    );
}

/// The values issue 35 found `check` accepting and the run then refusing: a damping rate of
/// 1e300 or 1e12, a piston of 5e-324, a shear rate of 1e300 or 1e12. Each is refused before
/// anything runs, at its field, exit 2, and its message writes its numbers compactly (one of them
/// used to print a 200-digit number): no run of more than 17 digits.
#[test]
fn values_the_run_cannot_hold_are_refused_at_their_field_in_compact_numbers() {
    let dir = scratch("extreme-values");
    let demo = std::fs::read_to_string(common::workspace("scenes/demo.toml")).unwrap();
    let short =
        std::fs::read_to_string(common::workspace("tests/data/short-protocol.toml")).unwrap();
    let small = common::workspace("tests/data/dem-rig-small.toml");
    let longest_digit_run = |s: &str| {
        s.split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0)
    };
    let mut cases = Vec::new();
    for (name, from, to, field) in [
        ("damping-1e300", "rate = 0.5", "rate = 1e300", "rate"),
        ("damping-1e12", "rate = 0.5", "rate = 1e12", "rate"),
        ("piston-5e-324", "mass = 33.0 ", "mass = 5e-324 ", "mass"),
    ] {
        assert!(demo.contains(from), "scenes/demo.toml changed: {from}");
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, demo.replacen(from, to, 1)).unwrap();
        cases.push((shearcell(&["check", path.to_str().unwrap()]), field));
    }
    for rate in ["1e300", "1e12"] {
        let path = dir.join(format!("rate-{rate}.toml"));
        std::fs::write(
            &path,
            short.replace("rate_per_s = 0.2", &format!("rate_per_s = {rate}")),
        )
        .unwrap();
        let out = dir.join(format!("rate-{rate}.mcap"));
        cases.push((
            common::run_protocol(&small, &path, &out),
            "shear.rate_per_s",
        ));
    }
    for (out, field) in cases {
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(&format!("{field}: ")), "{stderr}");
        assert!(longest_digit_run(&stderr) <= 17, "{stderr}");
    }
    let _ = std::fs::remove_dir_all(dir);
}
