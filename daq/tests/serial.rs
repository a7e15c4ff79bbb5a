//! The serial rig end to end: the station (`SerialRig` under the protocol executor, recording)
//! against the simulated rig served on a pseudo-terminal (`simrig::serve` on a thread), with
//! the kinematic model and with a small DEM pack, and with every fault the simulated rig can
//! inject. In each faulty case the fault is detected and recorded, every sample received
//! before it is in the finished file, motion is stopped where it must be, and nothing panics.

#![cfg(feature = "serial")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{data, decode};

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shearcell_daq::run::executor::{execute_safely, Execution};
use shearcell_daq::run::protocol::{self, Protocol, Sampling};
use shearcell_daq::run::rig::Rig;
use shearcell_daq::serial::config::{RigConfig, SampleConfig};
use shearcell_daq::serial::simrig::{self, ServeOptions, ServeSummary};
use shearcell_daq::serial::station::{create_cell_log, LinkReport, SensorTally, SerialRig};
use shearcell_daq::simulated;
use shearcell_daq::simulated::record::ProtocolSource;
use shearcell_daq::{DaqError, Result};
use shearcell_format::messages::{
    DisplacementBatch, ProtocolPhase, RigState, ShearDrive, DISPLACEMENT, PROTOCOL_PHASE,
    RIG_STATE, SHEAR_DRIVE,
};
use shearcell_format::{read_log, Log};

/// The simulated rig of `scene`, served at `link` on a thread.
struct Served {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<ServeSummary>>,
}

impl Served {
    fn start(scene: &str, link: &Path, faults: &str, pace: f64) -> Served {
        Served::announcing(scene, link, faults, pace, false)
    }

    /// With `announce`, the simulated rig answers `describe` with its scene's sample.
    fn announcing(scene: &str, link: &Path, faults: &str, pace: f64, announce: bool) -> Served {
        let cell = simulated::cell::load(&data(scene)).unwrap();
        let sample = announce
            .then(|| cell.scene().map(SampleConfig::of_scene))
            .flatten();
        let rig = simulated::for_cell(cell, Sampling::default(), None).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let options = ServeOptions {
            pace,
            faults: simrig::parse_faults(faults).unwrap(),
            stop: stop.clone(),
            until_s: None,
            sample,
        };
        let at = link.to_path_buf();
        let thread = std::thread::spawn(move || simrig::serve(rig, &at, options));
        let deadline = Instant::now() + Duration::from_secs(10);
        while !link.exists() {
            assert!(
                Instant::now() < deadline,
                "the simulated rig did not appear"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        Served { stop, thread }
    }

    /// Stop serving; what the controller did.
    fn stop(self) -> ServeSummary {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.join().unwrap().unwrap()
    }
}

/// A run's outcome: the executor's result, the link's report, the log read back.
struct Outcome {
    result: Result<Execution>,
    report: LinkReport,
    sensor: Arc<SensorTally>,
    log: Log,
    controller: ServeSummary,
}

fn config(link: &Path) -> RigConfig {
    let mut c = RigConfig::on_port(&link.display().to_string());
    // Tests should fail fast when a handshake is not answered.
    c.link.handshake_timeout_ms = 200;
    c.link.handshake_tries = 2;
    c
}

/// The pace of the kinematic runs: 5× real time keeps the station's view of the rig's clock
/// within a frame or two of the controller's, so commands take effect when the protocol says
/// (unpaced, the controller would run seconds ahead of what the station has read).
const PACE: f64 = 5.0;

fn run_over_serial(
    scene: &str,
    protocol: &Protocol,
    faults: &str,
    pace: f64,
    tweak: impl FnOnce(&mut RigConfig),
) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start(scene, &link, faults, pace);
    let mut config = config(&link);
    tweak(&mut config);
    let mut rig = SerialRig::connect(config.clone(), protocol, "serial-protocol.toml").unwrap();
    let (path, mut log) = cell_log(dir.path(), &config);
    let result = execute_safely(protocol, &mut rig, &mut log);
    log.finish().unwrap();
    let report = rig.report();
    let sensor = rig.sensor_tally();
    drop(rig);
    // A controller that was frozen reads the station's last commands when it wakes.
    std::thread::sleep(Duration::from_millis(300));
    let controller = served.stop();
    Outcome {
        result,
        report,
        sensor,
        log: read_log(&path).unwrap(),
        controller,
    }
}

/// The log of a run on the cell, in `dir`.
fn cell_log(dir: &Path, config: &RigConfig) -> (PathBuf, shearcell_format::LogWriter) {
    let path = dir.join("run.mcap");
    let source = ProtocolSource {
        source: "serial-protocol.toml",
        text: "",
    };
    let log = create_cell_log(&path, config, "", &source).unwrap();
    (path, log)
}

fn serial_protocol() -> Protocol {
    protocol::parse(
        &std::fs::read_to_string(data("serial-protocol.toml")).unwrap(),
        "serial-protocol.toml",
    )
    .unwrap()
}

fn displacement_samples(log: &Log) -> u64 {
    decode::<DisplacementBatch>(log, DISPLACEMENT)
        .iter()
        .map(|b| b.displacement_m.len() as u64)
        .sum()
}

fn last_state(log: &Log) -> RigState {
    decode::<RigState>(log, RIG_STATE).pop().unwrap()
}

/// The whole protocol on the kinematic model over the link equals the same protocol in
/// process: the same phases and steps, every displacement sample of the rig's clock (10 kHz,
/// no gap), nothing counted as a fault.
#[test]
fn the_kinematic_rig_runs_the_protocol_over_a_pty_like_in_process() {
    let protocol = serial_protocol();
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &protocol,
        "",
        PACE,
        |_| {},
    );
    let run = o.result.unwrap();
    assert_eq!(run.unsettled_steps, 0);
    let mut in_process = simulated::kinematic::KinematicRig::new(protocol.spec.sampling);
    let mut log = shearcell_format::LogWriter::create(
        &std::env::temp_dir().join(format!("serial-in-process-{}.mcap", std::process::id())),
        shearcell_format::LogOptions::default(),
    )
    .unwrap();
    let reference =
        shearcell_daq::run::executor::execute(&protocol, &mut in_process, &mut log).unwrap();
    log.finish().unwrap();
    assert_eq!((run.phases, run.steps), (reference.phases, reference.steps));
    let phases: Vec<ProtocolPhase> = decode(&o.log, PROTOCOL_PHASE);
    assert_eq!(phases.len(), 2 * run.phases + run.steps);
    // Every sample the link delivered is in the file, and the link lost none: the file holds
    // the sensor's samples from the handshake to the end at 10 kHz, within the one frame
    // (100 samples) in flight at the end.
    let samples = displacement_samples(&o.log);
    assert_eq!(samples, o.report.displacement_samples);
    let expected = (run.end_t_s * 10_000.0).round() as u64;
    assert!(
        samples.abs_diff(expected) <= 100,
        "{samples} samples for {expected}"
    );
    let c = o.report.counters;
    assert_eq!(
        (c.crc_errors, c.sequence_gaps, c.resyncs, c.reconnects),
        (0, 0, 0, 0)
    );
    assert_completed(&o.log);
    assert_eq!(o.controller.stop_commands, 0);
    // The kinematic rig's dilation (up to 10 µm while shearing) arrives at the wire's 1 nm.
    let batches: Vec<DisplacementBatch> = decode(&o.log, DISPLACEMENT);
    let peak = batches
        .iter()
        .flat_map(|b| b.displacement_m.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 1e-6 && peak < 1.2e-5, "peak displacement {peak} m");
    assert_eq!(o.log.metadata("run").unwrap()["rig_backend"], "serial");
}

/// One port per device (rig.toml's `ports`): the station opens five links, handshakes each,
/// and runs the protocol as over one.
#[test]
fn one_port_per_device_runs_like_one_controller() {
    use shearcell_daq::serial::config::PortPlan;
    use shearcell_daq::serial::payload::device;
    let dir = tempfile::tempdir().unwrap();
    let plans: Vec<PortPlan> = device::ALL
        .iter()
        .map(|&d| PortPlan {
            path: dir.path().join(device::name(d)).display().to_string(),
            devices: vec![d],
        })
        .collect();
    let cell = simulated::cell::load(&data("../../scenes/kinematic-rig.toml")).unwrap();
    let rig = simulated::for_cell(cell, Sampling::default(), None).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let options = ServeOptions {
        pace: PACE,
        faults: Vec::new(),
        stop: stop.clone(),
        until_s: None,
        sample: None,
    };
    let served_plans = plans.clone();
    let thread = std::thread::spawn(move || simrig::serve_links(rig, &served_plans, options));
    while !plans.iter().all(|p| Path::new(&p.path).exists()) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let ports: Vec<String> = plans
        .iter()
        .map(|p| format!("{} = \"{}\"", device::name(p.devices[0]), p.path))
        .collect();
    let config = RigConfig::parse(
        &format!("[link]\nports = {{ {} }}\n", ports.join(", ")),
        "rig.toml",
    )
    .unwrap();
    let protocol = serial_protocol();
    let mut rig = SerialRig::connect(config.clone(), &protocol, "p").unwrap();
    let (path, mut log) = cell_log(dir.path(), &config);
    let run = execute_safely(&protocol, &mut rig, &mut log).unwrap();
    log.finish().unwrap();
    assert_eq!(run.unsettled_steps, 0);
    assert_eq!(rig.report().devices.len(), 5);
    let c = rig.report().counters;
    assert_eq!((c.crc_errors, c.sequence_gaps, c.resyncs), (0, 0, 0));
    // The e-stop goes to every port; the controller carries it out once.
    rig.stop_all("the test is over").unwrap();
    drop(rig);
    stop.store(true, Ordering::SeqCst);
    let controller = thread.join().unwrap().unwrap();
    assert_eq!(controller.stop_commands, 1, "{controller:?}");
    assert_eq!(controller.motion_stops, 1, "{controller:?}");
    let log = read_log(&path).unwrap();
    assert!(displacement_samples(&log) > 9000);
}

/// A small DEM pack under the stage, over the link: the controller runs the force feedback
/// the station commands, and every target is held by the protocol's own criterion.
#[test]
fn a_dem_stage_runs_the_lab_protocol_over_a_pty() {
    let protocol = protocol::parse(
        &std::fs::read_to_string(data("stage-protocol.toml")).unwrap(),
        "stage-protocol.toml",
    )
    .unwrap();
    let o = run_over_serial("dem-stage-small.toml", &protocol, "", 1.0, |_| {});
    let run = o.result.unwrap();
    assert_eq!(run.unsettled_steps, 0, "{:?}", run.step_records);
    assert!(run.steps >= 3);
    let c = o.report.counters;
    assert_eq!((c.crc_errors, c.sequence_gaps, c.resyncs), (0, 0, 0));
    assert_eq!(displacement_samples(&o.log), o.report.displacement_samples);
    // The shear ran clamped: the state says so.
    assert!(decode::<RigState>(&o.log, RIG_STATE)
        .iter()
        .any(|s| s.compression_clamped));
}

/// Garbage, corrupted and dropped frames are counted, the run goes on, and everything that
/// arrived whole is in the file.
#[test]
fn garbled_bytes_and_dropped_frames_are_counted_and_the_run_goes_on() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "garbage@0.2:300,corrupt@0.4:3,drop@0.6:4",
        PACE,
        |_| {},
    );
    o.result.unwrap();
    let c = o.report.counters;
    assert!(c.sequence_gaps >= 4, "{c:?}");
    assert!(c.crc_errors + c.resyncs >= 3, "{c:?}");
    assert_eq!(displacement_samples(&o.log), o.report.displacement_samples);
    // /rig/state carries the counters as of the end of the last phase (the link's readers
    // go on counting until the station closes it).
    let state = last_state(&o.log);
    assert!(
        (4..=c.sequence_gaps).contains(&state.sequence_gaps),
        "{state:?}"
    );
}

/// The port closing mid-run (an unplug) is recorded; the station reopens it within the
/// watchdog time and the run finishes, the frames lost meanwhile counted as missing.
#[test]
fn an_unplugged_port_is_reopened_and_the_run_finishes() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "hangup@0.3:0.15",
        1.0,
        |_| {},
    );
    o.result.unwrap();
    let c = o.report.counters;
    assert_eq!(c.reconnects, 1);
    assert!(c.sequence_gaps > 0, "{c:?}");
    let notes: Vec<String> = decode::<RigState>(&o.log, RIG_STATE)
        .into_iter()
        .map(|s| s.note)
        .collect();
    assert!(notes.iter().any(|n| n.contains("lost")), "{notes:?}");
    assert!(notes.iter().any(|n| n.contains("reconnected")), "{notes:?}");
}

/// Ends the run with an interlock naming `cause`, the log finished with the trip recorded and
/// every sample received in it, and the controller told to stop every motion: the e-stop
/// arrived once (resends of its id carried out once), the drive's stop is on `/shear/drive`,
/// and the phase the trip came in ended with it as its reason.
fn assert_tripped(o: &Outcome, cause: &str) {
    match &o.result {
        Err(DaqError::Interlock { cause: c }) => assert!(c.contains(cause), "{c}"),
        other => panic!("expected the {cause} interlock, got {other:?}"),
    }
    assert!(o.log.truncated.is_none());
    let state = last_state(&o.log);
    assert!(state.interlock.contains(cause), "{state:?}");
    assert!(state.note.contains("every motion stopped"), "{state:?}");
    assert_eq!(displacement_samples(&o.log), o.report.displacement_samples);
    assert!(o.controller.motion_stops >= 1, "{:?}", o.controller);
    assert_eq!(o.controller.stop_commands, 1, "{:?}", o.controller);
    let drive: Vec<ShearDrive> = decode(&o.log, SHEAR_DRIVE);
    assert_eq!(
        drive.last().map(|d| d.speed_m_per_s),
        Some(0.0),
        "{drive:?}"
    );
    let last = decode::<ProtocolPhase>(&o.log, PROTOCOL_PHASE)
        .pop()
        .unwrap();
    assert_eq!(last.event, "end", "{last:?}");
    assert!(
        last.reason.starts_with("interlock: ") && last.reason.contains(cause),
        "{last:?}"
    );
}

/// The serial protocol with a shear of `duration_s`.
fn long_shear_protocol(duration_s: f64) -> Protocol {
    let text = std::fs::read_to_string(data("serial-protocol.toml"))
        .unwrap()
        .replace("duration_s = 0.5", &format!("duration_s = {duration_s:?}"))
        .replace(
            "averaging_window_s = [0.1, 0.5]",
            &format!("averaging_window_s = [0.1, {duration_s:?}]"),
        );
    protocol::parse(&text, "serial-protocol.toml").unwrap()
}

/// A drive that stops answering during the shear (its commands carried out, the answers
/// lost) is a lost device within a check interval and two command timeouts, not at the end of
/// the shear: the station commands the moving drive's speed again every 0.1 s of the rig's
/// clock. The drive's stop is recorded and the shear phase ends with the cause.
#[test]
fn a_drive_that_stops_answering_during_the_shear_is_a_lost_device() {
    let protocol = long_shear_protocol(30.0);
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &protocol,
        "mute@2.0",
        PACE,
        |_| {},
    );
    assert_tripped(&o, "lost device: the drive did not answer set_speed (");
    let phases: Vec<ProtocolPhase> = decode(&o.log, PROTOCOL_PHASE);
    let shear = phases
        .iter()
        .find(|p| p.phase == "shear" && p.event == "start")
        .unwrap_or_else(|| panic!("the mute came before the shear: {phases:?}"));
    assert!(shear.t_s < 2.0, "{phases:?}");
    let end = phases.last().unwrap();
    assert_eq!(end.phase, "shear");
    // Noticed within 0.1 s of the rig's clock (and the 2 × 100 ms of wall time, 1 s of the
    // rig's at 5× real time): long before the shear's 30 s were over.
    assert!(end.t_s < 2.0 + 0.1 + 1.5, "{end:?}");
}

/// A run to its end: every phase ends `completed`, the drive's last speed is 0.
fn assert_completed(log: &Log) {
    let phases: Vec<ProtocolPhase> = decode(log, PROTOCOL_PHASE);
    let ends: Vec<&ProtocolPhase> = phases.iter().filter(|p| p.event == "end").collect();
    assert!(!ends.is_empty());
    assert!(ends.iter().all(|p| p.reason == "completed"), "{ends:?}");
    assert!(phases
        .iter()
        .filter(|p| p.event != "end")
        .all(|p| p.reason.is_empty()));
}

#[test]
fn a_frozen_stream_trips_the_watchdog() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "freeze@0.3:0.45",
        1.0,
        |c| c.safety.watchdog_ms = 300,
    );
    assert_tripped(&o, "watchdog: no displacement frame");
}

/// A controller whose answers stop coming (its replies lost, the samples still streaming): the
/// next command is resent once, then the device is declared lost and the run ends.
#[test]
fn an_unanswered_command_is_a_lost_device() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "mute@0.15",
        PACE,
        |_| {},
    );
    assert_tripped(
        &o,
        "lost device: the stage did not answer hold_force (target",
    );
}

#[test]
fn over_pressure_stops_the_stage() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "overpressure@0.3",
        PACE,
        |_| {},
    );
    assert_tripped(&o, "over-pressure: the gauge read 2000.000 N/m");
}

#[test]
fn leaving_the_soft_travel_limits_stops_the_stage() {
    // The kinematic gap is 1 m less 10 µm per N/m: the 5 N/m of the protocol's P_max takes it
    // to 0.99995 m, outside these limits.
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "",
        PACE,
        |c| c.safety.soft_limits_m = Some([0.99996, 1.1]),
    );
    assert_tripped(&o, "soft travel limit");
}

/// An out-of-range reading is recorded as measured (not clipped), counted and noted, and the
/// run goes on.
#[test]
fn an_out_of_range_reading_is_recorded_and_counted() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "range@0.3",
        PACE,
        |c| c.safety.displacement_range_m = Some([-5e-3, 5e-3]),
    );
    o.result.unwrap();
    assert!(o.report.out_of_range >= 1);
    let batches: Vec<DisplacementBatch> = decode(&o.log, DISPLACEMENT);
    let wild = batches
        .iter()
        .flat_map(|b| b.displacement_m.iter())
        .filter(|v| **v > 2.0)
        .count();
    assert_eq!(
        wild, 1,
        "the one wild sample is recorded as it came (2.147 m)"
    );
    assert!(decode::<RigState>(&o.log, RIG_STATE)
        .iter()
        .any(|s| s.note.contains("outside the sensor's range")));
    // One sample in thousands: a warning naming the counts and the range, not a failure.
    let tally = o.report.displacement_out_of_range;
    assert_eq!(tally, 1);
    let samples = o.report.displacement_samples;
    let verdict = o.sensor.verdict();
    assert!(
        verdict.as_ref().is_ok_and(|w| w.as_deref().is_some_and(|w| w.starts_with(&format!(
            "1 of {samples} displacement samples (0.01 %) were outside the sensor's range [-0.005, 0.005] m"
        )))),
        "{verdict:?}"
    );
}

/// A sensor mostly out of range (rig.toml's range against what arrives): the run ends
/// normally, its log whole, and its verdict is an error naming the counts and the range.
#[test]
fn a_sensor_mostly_out_of_range_fails_the_run() {
    let o = run_over_serial(
        "../../scenes/kinematic-rig.toml",
        &serial_protocol(),
        "",
        PACE,
        |c| c.safety.displacement_range_m = Some([1.0, 2.0]),
    );
    o.result.unwrap();
    assert!(o.log.truncated.is_none());
    let samples = o.report.displacement_samples;
    assert_eq!(o.report.displacement_out_of_range, samples);
    let text = o.sensor.verdict().unwrap_err().to_string();
    assert!(
        text.starts_with(&format!(
            "{samples} of {samples} displacement samples (100.00 %) were outside the sensor's range [1, 2] m (rig.toml safety.displacement_range_m): more than 1 % out of range"
        )),
        "{text}"
    );
}

/// The controller's refusal says which interlock holds, in its words (the reason byte), with
/// the station's values: the e-stop button pressed on the cell, then a target asked for.
#[test]
fn a_controller_refusal_says_which_interlock_holds() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start(
        "../../scenes/kinematic-rig.toml",
        &link,
        "button@0.05",
        PACE,
    );
    let mut rig = SerialRig::connect(config(&link), &serial_protocol(), "p").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let err = rig.set_pressure_target(1.0).unwrap_err().to_string();
    assert_eq!(
        err,
        "interlock: the stage refused hold_force (target 1.000 N/m, band ±0.125 N/m, steps of 1.000 µm at 100.000 µm/s): the e-stop button on the cell holds every motion stopped"
    );
    drop(rig);
    served.stop();
}

/// The controller's own soft limit stopped the stage: its refusal names the limits and the
/// gap the station read last.
#[test]
fn a_refusal_at_the_soft_limits_names_the_gap_and_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start("../../scenes/kinematic-rig.toml", &link, "", PACE);
    let mut c = config(&link);
    c.safety.soft_limits_m = Some([0.99996, 1.1]);
    let mut rig = SerialRig::connect(c, &serial_protocol(), "p").unwrap();
    // 5 N/m takes the kinematic gap to 0.99995 m: the controller stops it at its limit.
    rig.set_pressure_target(5.0).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let err = rig.set_pressure_target(2.5).unwrap_err().to_string();
    assert!(
        err.starts_with("interlock: the stage refused hold_force (target 2.500 N/m")
            && err.ends_with("the stage stopped at its soft travel limits and holds every motion stopped (the last gap read 1.00000 m, the soft travel limits [0.99996, 1.10000] m (rig.toml safety.soft_limits_m))"),
        "{err}"
    );
    drop(rig);
    served.stop();
}

/// A gap already outside the soft limits when the station connects: refused at once, naming
/// the interlock, the gap and the limits in metres, and the controller told to stop.
#[test]
fn a_gap_outside_the_soft_limits_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start("../../scenes/kinematic-rig.toml", &link, "", PACE);
    let mut c = config(&link);
    c.safety.soft_limits_m = Some([0.40, 0.55]);
    let err = SerialRig::connect(c, &serial_protocol(), "p")
        .err()
        .unwrap()
        .to_string();
    assert_eq!(
        err,
        "interlock: soft travel limits: the gap 1.000 m is outside [0.400, 0.550] m (rig.toml safety.soft_limits_m)"
    );
    assert_eq!(served.stop().stop_commands, 1);
}

/// The simulated rig announces its scene's sample; the station compares it with rig.toml's
/// `[sample]` and warns of every field that disagrees, with both values (stderr through
/// `shearcell run`, and the first `/rig/state`'s note); one that agrees is silent.
#[test]
fn an_announced_sample_that_disagrees_with_rig_toml_is_warned_of() {
    // The analytic rig: a pack to announce (the kinematic rig simulates none).
    let scene = "../../scenes/analytic-rig.toml";
    let cell = shearcell_daq::simulated::cell::load(&data(scene)).unwrap();
    let twin = SampleConfig::of_scene(cell.scene().unwrap());
    for (ours, warned) in [
        (twin, false),
        (
            SampleConfig {
                grain_area_m2: 2.0 * twin.grain_area_m2,
                gap_offset_m: twin.gap_offset_m + 0.005,
                ..twin
            },
            true,
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("rig.link");
        let served = Served::announcing(scene, &link, "", PACE, true);
        let mut c = config(&link);
        c.sample = Some(ours);
        let mut rig = SerialRig::connect(c.clone(), &serial_protocol(), "p").unwrap();
        assert_eq!(rig.report().announced_sample, twin.fields());
        let warnings = rig.warnings().to_vec();
        if !warned {
            assert!(warnings.is_empty(), "{warnings:?}");
        } else {
            assert_eq!(warnings.len(), 1, "{warnings:?}");
            let w = &warnings[0];
            for said in [
                format!(
                    "grain_area_m2: rig.toml {}, the controller {}",
                    ours.grain_area_m2, twin.grain_area_m2
                ),
                format!(
                    "gap_offset_m: rig.toml {}, the controller {}",
                    ours.gap_offset_m, twin.gap_offset_m
                ),
            ] {
                assert!(w.contains(&said), "{w}");
            }
            assert!(!w.contains("free_width_m"), "{w}");
            let (path, mut log) = cell_log(dir.path(), &c);
            rig.advance(0.05, &mut |s| {
                shearcell_daq::run::executor::record(&mut log, s)
            })
            .unwrap();
            log.finish().unwrap();
            let first = decode::<RigState>(&read_log(&path).unwrap(), RIG_STATE)
                .into_iter()
                .next()
                .unwrap();
            assert_eq!(&first.note, w);
        }
        drop(rig);
        served.stop();
    }
}

/// An e-stop from the live view (the recorder's tap refusing) stops the run and the cell. It
/// comes with a displacement frame, so in the middle of a phase whatever the host's load (a stop
/// that comes with a phase's end event finds that phase completed; tests/executor.rs covers it).
#[test]
fn the_e_stop_stops_every_motion() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start("../../scenes/kinematic-rig.toml", &link, "", PACE);
    let protocol = serial_protocol();
    let config = config(&link);
    let mut rig = SerialRig::connect(config.clone(), &protocol, "p").unwrap();
    let (path, mut log) = cell_log(dir.path(), &config);
    let mut seen = 0;
    log.set_tap(Box::new(move |topic: &str, _data: &[u8]| {
        seen += usize::from(topic == DISPLACEMENT);
        if seen > 20 {
            Err("e-stop from the dashboard".to_string())
        } else {
            Ok(())
        }
    }));
    let result = execute_safely(&protocol, &mut rig, &mut log);
    assert!(
        matches!(result, Err(DaqError::Stopped { .. })),
        "{result:?}"
    );
    log.finish().unwrap();
    drop(rig);
    let controller = served.stop();
    assert!(controller.motion_stops >= 1);
    let log = read_log(&path).unwrap();
    assert!(last_state(&log)
        .interlock
        .contains("e-stop from the dashboard"));
    let last = decode::<ProtocolPhase>(&log, PROTOCOL_PHASE).pop().unwrap();
    assert_eq!(
        (last.event.as_str(), last.reason.as_str()),
        ("end", "stopped: e-stop from the dashboard")
    );
}

/// A controller that never answers the handshake is a refused connection, quickly, with the
/// port in the message; nothing is recorded.
#[test]
fn a_silent_controller_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start("../../scenes/kinematic-rig.toml", &link, "silent", 0.0);
    let started = Instant::now();
    let err = SerialRig::connect(config(&link), &serial_protocol(), "p")
        .err()
        .unwrap();
    assert!(matches!(err, DaqError::Link { .. }));
    let text = err.to_string();
    assert!(
        text.contains("rig.link: no answer to the handshake (2 tries of 200 ms)"),
        "{text}"
    );
    assert!(started.elapsed() < Duration::from_secs(3));
    assert_eq!(served.stop().handshakes, 0);
}

/// No port at the path (an unplugged cable before the run): refused with the path.
#[test]
fn a_missing_port_is_refused() {
    let err = SerialRig::connect(
        config(Path::new("/nonexistent/tty")),
        &serial_protocol(),
        "p",
    )
    .err()
    .unwrap();
    assert!(
        err.to_string().contains("/nonexistent/tty: cannot open"),
        "{err}"
    );
}

/// The station going quiet (killed, unplugged at its end) trips the controller's watchdog:
/// the simulated rig stops every motion by itself.
#[test]
fn the_controller_stops_motion_when_the_station_goes_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rig.link");
    let served = Served::start("../../scenes/kinematic-rig.toml", &link, "", 1.0);
    let mut c = config(&link);
    c.safety.watchdog_ms = 100;
    let mut rig = SerialRig::connect(c, &serial_protocol(), "p").unwrap();
    rig.set_shear_speed(1e-3).unwrap();
    drop(rig);
    std::thread::sleep(Duration::from_millis(400));
    let controller = served.stop();
    assert_eq!(controller.watchdog_trips, 1);
    assert!(controller.motion_stops >= 1);
}

/// Protocols the cell cannot run are refused before anything is opened.
#[test]
fn protocols_the_cell_cannot_run_are_refused() {
    let piston = protocol::parse(
        &std::fs::read_to_string(data("short-protocol.toml")).unwrap(),
        "short-protocol.toml",
    )
    .unwrap();
    let err = SerialRig::connect(
        config(Path::new("/dev/null")),
        &piston,
        "short-protocol.toml",
    )
    .err()
    .unwrap();
    assert!(
        err.to_string().contains(
            "short-protocol.toml: training.control: the cell's compression boundary is a stage"
        ),
        "{err}"
    );
}
