//! The protocol executor on the kinematic rig: the log holds exactly the phases and cycles the
//! protocol file says, every pressure step, and every stream at its sampling rate.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use shearcell_daq::run::executor::{execute, execute_safely, COMPLETED};
use shearcell_daq::run::protocol::parse;
use shearcell_daq::run::rig::DISPLACEMENT_BATCH;
use shearcell_daq::simulated::kinematic::KinematicRig;
use shearcell_daq::DaqError;
use shearcell_format::messages::{
    DisplacementBatch, ProtocolPhase, RigState, DISPLACEMENT, PRESSURE, PROTOCOL_PHASE, RIG_STATE,
};
use shearcell_format::{read_log, LogOptions, LogWriter};

#[test]
fn a_protocol_on_the_kinematic_rig_logs_exactly_its_phases_and_cycles() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../protocols/paper-sim.toml"),
    )
    .unwrap();
    // A shorter shear keeps the test quick; the training is the file's.
    let text = text
        .replace("duration_s = 22.4", "duration_s = 2.0")
        .replace("[6.4, 22.4]", "[0.5, 2.0]");
    let protocol = parse(&text, "paper-sim.toml").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kinematic.mcap");
    let mut log = LogWriter::create(&path, LogOptions::default()).unwrap();
    let mut rig = KinematicRig::new(protocol.spec.sampling);
    let run = execute(&protocol, &mut rig, &mut log).unwrap();
    log.finish().unwrap();
    assert_eq!(run.unsettled_steps, 0);
    assert_eq!(run.steps, 362);

    let log = read_log(&path).unwrap();
    let events: Vec<ProtocolPhase> = log
        .topic(PROTOCOL_PHASE)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    let starts: Vec<(String, u32)> = events
        .iter()
        .filter(|e| e.event == "start")
        .map(|e| (e.phase.to_string(), e.cycle))
        .collect();
    let mut expect = vec![("prepare".to_string(), 0)];
    for c in 1..=9 {
        expect.push(("compress".to_string(), c));
        expect.push(("decompress".to_string(), c));
    }
    expect.push(("compress_to_working".to_string(), 0));
    expect.push(("shear".to_string(), 0));
    assert_eq!(starts, expect);
    // Each compression leg ends holding P_max, settled.
    for c in 1..=9 {
        let last = events
            .iter()
            .rfind(|e| e.cycle == c && e.phase == "compress" && e.event == "step")
            .unwrap();
        assert_eq!(last.target_pressure_n_per_m, 98.1);
        assert!(last.settled);
    }
    // The shear drive was logged on and off, at γ̇ L_y(0).
    let drive: Vec<serde_json::Value> = log
        .topic("/shear/drive")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert_eq!(drive.len(), 2);
    let expect = 0.0313 * run.shear_gap_m;
    assert!((drive[0]["speed_m_per_s"].as_f64().unwrap() - expect).abs() < 1e-12);
    assert_eq!(drive[1]["speed_m_per_s"].as_f64().unwrap(), 0.0);
    // Events are in time order.
    assert!(events.windows(2).all(|w| w[0].t_s <= w[1].t_s));
    // Streams at their rates: displacement batches cover the run at 10 kHz without gaps.
    let batches: Vec<DisplacementBatch> = log
        .topic(DISPLACEMENT)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    // Full batches, but for the last of each phase (flushed at the phase's end: nothing waits).
    let short = batches
        .iter()
        .filter(|b| b.displacement_m.len() < DISPLACEMENT_BATCH)
        .count();
    assert!(batches
        .iter()
        .all(|b| b.displacement_m.len() <= DISPLACEMENT_BATCH));
    assert!(
        short <= run.phases,
        "{short} short batches in {} phases",
        run.phases
    );
    for w in batches.windows(2) {
        let expected = w[0].t_s + w[0].displacement_m.len() as f64 / 10_000.0;
        assert!(
            (w[1].t_s - expected).abs() < 1e-9,
            "gap between batches at {}",
            w[0].t_s
        );
    }
    let samples: usize = batches.iter().map(|b| b.displacement_m.len()).sum();
    let covered = samples as f64 / 10_000.0;
    assert!(
        (covered - run.end_t_s).abs() <= 2e-4,
        "displacement covers {covered} s of {} s",
        run.end_t_s
    );
    let pressures = log.topic(PRESSURE).count() as f64;
    assert!(
        (pressures - run.end_t_s * 100.0).abs() <= 2.0,
        "{pressures} pressure samples in {} s",
        run.end_t_s
    );
    // The shear moved the wall: dilation during the shear, none before.
    let shear_start = events.iter().find(|e| e.phase == "shear").unwrap().t_s;
    let during = batches
        .iter()
        .filter(|b| b.t_s > shear_start + 1.0)
        .flat_map(|b| b.displacement_m.iter())
        .fold(0.0_f64, |m, d| m.max(*d));
    let before = batches
        .iter()
        .filter(|b| b.t_s < shear_start - 0.1)
        .flat_map(|b| b.displacement_m.iter())
        .fold(0.0_f64, |m, d| m.max(d.abs()));
    assert!(
        during > 5e-6 && before == 0.0,
        "during {during}, before {before}"
    );
}

/// An e-stop can come with any message the recorder writes (the live view's tap refuses it):
/// whichever it is, the run stops, every phase that started has its end in the log, the end
/// gives the stop as its reason (or "completed" when the stop came with that very end event,
/// the phase being done), no phase starts after it, and the rig's last state names the stop.
#[test]
fn a_stop_at_any_message_ends_the_phase_it_interrupts() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/serial-protocol.toml"),
    )
    .unwrap();
    let protocol = parse(&text, "serial-protocol.toml").unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Stop at message `stop_at` (counted from 1), or never with usize::MAX; how many were written.
    let run_stopping_at = |stop_at: usize| {
        let path = dir.path().join(format!("stop-{stop_at}.mcap"));
        let mut log = LogWriter::create(&path, LogOptions::default()).unwrap();
        let written = Arc::new(AtomicUsize::new(0));
        let counter = written.clone();
        log.set_tap(Box::new(move |_topic: &str, _data: &[u8]| {
            if counter.fetch_add(1, Ordering::Relaxed) + 1 >= stop_at {
                Err("e-stop from the dashboard".to_string())
            } else {
                Ok(())
            }
        }));
        let mut rig = KinematicRig::new(protocol.spec.sampling);
        let result = execute_safely(&protocol, &mut rig, &mut log);
        log.finish().unwrap();
        (
            result,
            read_log(&path).unwrap(),
            written.load(Ordering::Relaxed),
        )
    };
    let (whole, _, messages) = run_stopping_at(usize::MAX);
    whole.unwrap();
    assert!(messages > 20, "{messages} messages");
    let mut ended_completed = 0;
    for stop_at in 1..=messages {
        let (result, log, _) = run_stopping_at(stop_at);
        assert!(
            matches!(&result, Err(DaqError::Stopped { reason }) if reason == "e-stop from the dashboard"),
            "stop at message {stop_at}: {result:?}"
        );
        let events: Vec<ProtocolPhase> = log
            .topic(PROTOCOL_PHASE)
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        let starts = events.iter().filter(|e| e.event == "start").count();
        let ends: Vec<&ProtocolPhase> = events.iter().filter(|e| e.event == "end").collect();
        assert_eq!(starts, ends.len(), "stop at message {stop_at}: {events:?}");
        if let Some(last) = ends.last() {
            assert!(
                ["stopped: e-stop from the dashboard", COMPLETED].contains(&last.reason.as_str()),
                "stop at message {stop_at}: {last:?}"
            );
            ended_completed += usize::from(last.reason == COMPLETED);
            assert_eq!(
                events.last().unwrap().event,
                "end",
                "stop at message {stop_at}"
            );
        }
        let state: RigState = log
            .topic(RIG_STATE)
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .last()
            .unwrap();
        assert_eq!(state.interlock, "stopped: e-stop from the dashboard");
    }
    // The stop came with an end event of a phase at least once (every phase's end was tried).
    assert!(ended_completed >= 1);
}
