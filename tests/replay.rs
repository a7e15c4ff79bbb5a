//! `shearcell replay` driven in tmux as a user would: the dashboard appears, a key jumps to the
//! next phase, space pauses, q quits and the terminal is given back. CI installs tmux; elsewhere
//! the test skips without it. A bad log is refused before the terminal is taken over.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{run_protocol, scratch, shearcell, text, workspace};

fn tmux(args: &[&str]) -> String {
    let out = Command::new("tmux").args(args).output().unwrap();
    text(&out.stdout)
}

/// Wait until the pane shows `what` (10 s at most); returns the pane.
fn wait_for(session: &str, what: &str) -> String {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let pane = tmux(&["capture-pane", "-p", "-t", session]);
        if pane.contains(what) || Instant::now() > deadline {
            return pane;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn replay_in_tmux_shows_the_dashboard_and_answers_its_keys() {
    let dir = scratch("replay");
    let log = dir.join("dem.mcap");
    let run = run_protocol(
        &workspace("tests/data/dem-rig-small.toml"),
        &workspace("tests/data/short-protocol.toml"),
        &log,
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let session = format!("shearcell-replay-{}", std::process::id());
    let command = format!(
        "{} replay {} --speed 0.25",
        env!("CARGO_BIN_EXE_shearcell"),
        log.display()
    );
    if !start(&session, &command) {
        return;
    }
    let pane = wait_for(&session, "protocol and rig");
    assert!(pane.contains("shearcell"), "{pane}");
    assert!(pane.contains("q quit"), "{pane}");
    // n: to the next phase's start.
    tmux(&["send-keys", "-t", &session, "n"]);
    let pane = wait_for(&session, "compress (cycle 1)");
    assert!(pane.contains("compress (cycle 1)"), "{pane}");
    tmux(&["send-keys", "-t", &session, " "]);
    let pane = wait_for(&session, "paused");
    assert!(pane.contains("paused"), "{pane}");
    tmux(&["send-keys", "-t", &session, "q"]);
    // The program ends, so does the session.
    wait_gone(&session);
    let _ = std::fs::remove_dir_all(dir);
}

/// Run `command` in a new tmux session; true if tmux is here.
fn start(session: &str, command: &str) -> bool {
    let have_tmux = Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have_tmux {
        assert!(
            std::env::var("CI").is_err(),
            "tmux is required in CI (.ci/run installs it)"
        );
        eprintln!("skipping: no tmux");
        return false;
    }
    let started = Command::new("tmux")
        .args([
            "new-session",
            "-d",
            "-s",
            session,
            "-x",
            "120",
            "-y",
            "40",
            command,
        ])
        .status()
        .unwrap();
    assert!(started.success());
    true
}

/// Wait for the session to end (its program quit).
fn wait_gone(session: &str) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Command::new("tmux")
        .args(["has-session", "-t", session])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        assert!(Instant::now() < deadline, "the program did not quit");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn the_live_dashboard_follows_a_run_and_its_e_stop_stops_it_with_the_log_whole() {
    let dir = scratch("live");
    let log = dir.join("live.mcap");
    let status = dir.join("status");
    // The paper's protocol on the small DEM pack: long enough to be stopped midway. The pack's
    // dt is chosen for the paper's P_max (the rig refuses a protocol pressing harder than its
    // scene's max_pressure).
    let scene = dir.join("dem-rig-small-paper.toml");
    let small = std::fs::read_to_string(workspace("tests/data/dem-rig-small.toml")).unwrap();
    std::fs::write(
        &scene,
        small.replace("max_pressure = 10.0", "max_pressure = 100.0"),
    )
    .unwrap();
    let session = format!("shearcell-live-{}", std::process::id());
    let command = format!(
        "{} run --rig sim --scene {} --protocol {} --out {} --dashboard; echo $? > {}",
        env!("CARGO_BIN_EXE_shearcell"),
        scene.display(),
        workspace("protocols/paper-sim.toml").display(),
        log.display(),
        status.display()
    );
    if !start(&session, &command) {
        return;
    }
    let pane = wait_for(&session, "E-STOP");
    assert!(pane.contains("live"), "{pane}");
    tmux(&["send-keys", "-t", &session, "e"]);
    let pane = wait_for(&session, "run finished");
    assert!(pane.contains("run finished"), "{pane}");
    tmux(&["send-keys", "-t", &session, "q"]);
    wait_gone(&session);
    // Stopped (exit 1), and the log is whole and readable.
    assert_eq!(std::fs::read_to_string(&status).unwrap().trim(), "1");
    let export = shearcell(&[
        "export",
        log.to_str().unwrap(),
        "--topic",
        "/protocol/phase",
    ]);
    assert!(export.status.success(), "{}", text(&export.stderr));
    assert!(text(&export.stderr).is_empty(), "{}", text(&export.stderr));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_bad_log_is_refused_before_the_terminal_is_taken() {
    let dir = scratch("replay-bad");
    let notes = dir.join("notes.mcap");
    std::fs::write(&notes, "not a log").unwrap();
    let out = shearcell(&["replay", notes.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("not an MCAP log"),
        "{}",
        text(&out.stderr)
    );
    let out = shearcell(&["replay", notes.to_str().unwrap(), "--speed", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(dir);
}
