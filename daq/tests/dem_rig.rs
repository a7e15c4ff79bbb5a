//! The DEM rig's stage and clamps: the lab's protocol (stage steps under force feedback, clamped
//! before the shear) on a small DEM pack holds every target by the protocol's own criterion, and
//! a clamped boundary does not move; a scene whose top wall does not fit the protocol's control
//! is refused with a clear message.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{data, decode};

use std::path::Path;

use shearcell_daq::run::protocol::{self, Protocol};
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::DaqError;
use shearcell_format::messages::{
    Pressure, ProtocolPhase, RigState, StagePosition, PRESSURE, PROTOCOL_PHASE, RIG_STATE,
    STAGE_POSITION,
};
use shearcell_format::Log;
use shearcell_sim::Scene;

fn run(scene: &str, protocol: &Protocol, dir: &Path) -> Log {
    let scene = Scene::load(&data(scene)).unwrap();
    let (run, log) = common::run_dem(scene, protocol, &dir.join("run.mcap"));
    assert_eq!(run.unsettled_steps, 0);
    log
}

/// The gap over the shear phase.
fn gaps_during_shear(log: &Log) -> Vec<f64> {
    let events: Vec<ProtocolPhase> = decode(log, PROTOCOL_PHASE);
    let at = |event: &str| {
        events
            .iter()
            .find(|e| e.phase == "shear" && e.event == event)
            .unwrap()
            .t_s
    };
    let (start, end) = (at("start"), at("end"));
    decode::<StagePosition>(log, STAGE_POSITION)
        .into_iter()
        .filter(|s| (start..=end).contains(&s.t_s))
        .map(|s| s.position_m)
        .collect()
}

#[test]
fn the_stage_holds_each_target_by_force_feedback_and_the_clamp_holds_the_gap() {
    let protocol = protocol::load(&data("stage-protocol.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let log = run("dem-stage-small.toml", &protocol, dir.path());
    // What the force-stable criterion promised, read back from the log: every gauge reading of
    // the window before each step's end within the tolerance of its target.
    let gauge: Vec<Pressure> = decode(&log, PRESSURE);
    let steps: Vec<ProtocolPhase> = decode::<ProtocolPhase>(&log, PROTOCOL_PHASE)
        .into_iter()
        .filter(|e| e.event == "step")
        .collect();
    assert_eq!(steps.len(), 5);
    for e in &steps {
        assert!(e.settled, "{e:?}");
        let window: Vec<f64> = gauge
            .iter()
            .filter(|p| p.t_s <= e.t_s && p.t_s >= e.t_s - 0.1)
            .map(|p| p.pressure_n_per_m)
            .collect();
        assert!(window.len() >= 10, "{e:?}");
        for p in window {
            assert!(
                (p - e.target_pressure_n_per_m).abs() < 0.8,
                "step to {}: gauge {p}",
                e.target_pressure_n_per_m
            );
        }
    }
    // Clamped before the shear: logged, and the boundary does not move at all.
    let state: Vec<RigState> = decode(&log, RIG_STATE);
    assert!(state.last().unwrap().compression_clamped);
    let gaps = gaps_during_shear(&log);
    assert!(gaps.len() > 20);
    assert!(gaps.iter().all(|g| *g == gaps[0]), "{gaps:?}");
}

#[test]
fn a_clamped_piston_holds_the_gap_through_the_shear() {
    let text = std::fs::read_to_string(data("short-protocol.toml")).unwrap();
    let unclamped = protocol::parse(&text, "short-protocol.toml").unwrap();
    let clamped = protocol::parse(
        &text.replace(
            "averaging_window_s = [0.1, 0.32]",
            "averaging_window_s = [0.1, 0.32]\nclamp_compression_boundary = true",
        ),
        "clamped.toml",
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let free = gaps_during_shear(&run("dem-rig-small.toml", &unclamped, dir.path()));
    let held = gaps_during_shear(&run("dem-rig-small.toml", &clamped, dir.path()));
    // Free, the piston rides on the sheared pack; clamped, it does not move.
    assert!(free.iter().any(|g| *g != free[0]));
    assert!(held.iter().all(|g| *g == held[0]), "{held:?}");
}

#[test]
fn a_top_wall_that_does_not_fit_the_protocols_control_is_refused() {
    let stage = protocol::load(&data("stage-protocol.toml")).unwrap();
    let piston = protocol::load(&data("short-protocol.toml")).unwrap();
    for (scene, protocol, wall) in [
        ("dem-rig-small.toml", &stage, "a piston"),
        ("dem-stage-small.toml", &piston, "a stage"),
    ] {
        let scene = Scene::load(&data(scene)).unwrap();
        match DemRig::for_protocol(scene, protocol) {
            Err(DaqError::Invalid { message, .. }) => {
                assert!(message.contains(wall), "{message}");
                assert!(message.contains("training.control"), "{message}");
            }
            Err(e) => panic!("expected a refusal, got {e}"),
            Ok(_) => panic!("expected a refusal"),
        }
    }
    // A recording builds its rig first: refused, it leaves no log (nor a .partial) behind.
    use shearcell_daq::simulated::recording::{Recording, RigStart};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("refused.mcap");
    let scene = Scene::load(&data("dem-rig-small.toml")).unwrap();
    let refused = Recording::create(&out, scene, stage, "stage", RigStart::Fresh, |_| Ok(()));
    assert!(refused.is_err());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "left a file"
    );
}

/// A shear so fast that the top wall would jump more than 0.01 d a time step
/// (`dem::MAX_WALL_STEP_D`) is refused at its field, `shear.rate_per_s`: before the run, on the
/// scene's initial gap and dt, and by the rig at the shear's start, on the gap and dt it has then
/// (the run's training recorded before it is kept). The test scene's 0.2 /s moves the wall about
/// 10⁻⁵ d a step; 10¹² /s and 10³⁰⁰ /s are refused.
#[test]
fn a_shear_too_fast_for_the_scenes_dt_is_refused_at_its_field() {
    use shearcell_daq::run::executor::execute;
    use shearcell_daq::simulated::check_protocol_fits;
    let text = std::fs::read_to_string(data("short-protocol.toml")).unwrap();
    let at = |rate: &str| {
        protocol::parse(
            &text.replace("rate_per_s = 0.2", &format!("rate_per_s = {rate}")),
            "p.toml",
        )
        .unwrap()
    };
    let scene = Scene::load(&data("dem-rig-small.toml")).unwrap();
    check_protocol_fits(&scene, &at("0.2"), "p.toml").unwrap();
    for rate in ["1e12", "1e300"] {
        let err = check_protocol_fits(&scene, &at(rate), "p.toml").unwrap_err();
        let message = err.to_string();
        assert!(
            message.starts_with("p.toml: shear.rate_per_s: the shear drive's speed"),
            "{message}"
        );
        assert!(err.is_bad_input());
    }
    // The rig's own check, when the run was started without the pre-check.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let protocol = at("1e12");
    let mut log =
        shearcell_format::LogWriter::create(&path, shearcell_format::LogOptions::default())
            .unwrap();
    let mut rig = DemRig::for_protocol(scene, &protocol).unwrap();
    let err = execute(&protocol, &mut rig, &mut log).unwrap_err();
    assert!(
        matches!(&err, DaqError::Invalid { field, .. } if field == "shear.rate_per_s"),
        "{err}"
    );
    log.finish().unwrap();
    let recorded = shearcell_format::read_log(&path).unwrap();
    let phases: Vec<ProtocolPhase> = decode(&recorded, PROTOCOL_PHASE);
    assert!(
        phases.iter().any(|p| p.phase == "decompress"),
        "the training before the shear is in the log"
    );
}

/// P_max is written twice, in the protocol (N/m) and in the scene (m g/d, for its dt); the rig
/// refuses a protocol that presses harder than the scene's dt is chosen for, and a DEM scene that
/// says nothing of its pressure. On the test scene's units (d = 1 cm, m = 1 g, g = 9.81 m/s²)
/// 1 m g/d is 0.981 N/m, so short-protocol's 9.81 N/m is 10 m g/d, the scene's max_pressure.
#[test]
fn a_protocol_pressing_harder_than_the_scene_was_made_for_is_refused() {
    use shearcell_daq::simulated::{check_protocol_pressure, PRESSURE_AGREEMENT};
    let text = std::fs::read_to_string(data("short-protocol.toml")).unwrap();
    let scene = shearcell_sim::scene::parse(
        &std::fs::read_to_string(data("dem-rig-small.toml")).unwrap(),
        "dem-rig-small.toml",
    )
    .unwrap();
    let at = |p_n_per_m: f64| {
        let t = text.replace(
            "max_pressure_n_per_m = 9.81",
            &format!("max_pressure_n_per_m = {p_n_per_m}"),
        );
        protocol::parse(&t, "p.toml").unwrap()
    };
    check_protocol_pressure(&scene, &at(9.81), "p.toml").unwrap();
    // Within the agreement (a rounded conversion), and below (a smaller dt than needed).
    check_protocol_pressure(
        &scene,
        &at(9.81 * (1.0 + PRESSURE_AGREEMENT / 2.0)),
        "p.toml",
    )
    .unwrap();
    check_protocol_pressure(&scene, &at(5.0), "p.toml").unwrap();
    let err = check_protocol_pressure(&scene, &at(20.0), "p.toml").unwrap_err();
    let message = err.to_string();
    assert!(
        message
            .starts_with("p.toml: training.max_pressure_n_per_m: P_max = 20 N/m is 20.3874 m g/d")
            && message.contains("max_pressure = 10 m g/d"),
        "{message}"
    );
    assert!(err.is_bad_input());
    let mut silent = scene.clone();
    silent.integration.max_pressure = None;
    let err = check_protocol_pressure(&silent, &at(9.81), "p.toml").unwrap_err();
    assert!(err.to_string().contains("set it to 10.0000"), "{err}");
    // A scene that chose its own force is taken at its word.
    silent.integration.max_expected_force = Some(100.0);
    check_protocol_pressure(&silent, &at(9.81), "p.toml").unwrap();
}

/// With worker threads the rig runs stretches of engine steps on them and hands each stretch's
/// samples to the sink after it (`HANDOFF_STEPS`, 2 048 steps). One disk thrown out of an open
/// cell at dt = 1e-4 (about 13 000 steps, so several stretches): on two threads the sink gets
/// the samples one thread gives, in the same order (one grain: the same run bit for bit), and
/// when the engine stops the run mid-stretch every sample taken before is handed over.
#[test]
fn on_worker_threads_the_rig_hands_over_every_sample_one_thread_does() {
    use shearcell_daq::run::protocol::Sampling;
    use shearcell_daq::run::rig::{Rig, Sample};
    let samples_until_the_escape = |threads: usize| {
        let scene = Scene::from_toml(
            &format!(
                "cell = {{ width = 10.0, height = 5.0 }}\n[grains]\nkind = \"list\"\n\
                 disks = [ {{ x = 5.0, y = 2.0, vy = 10.0 }} ]\n[[effect]]\nkind = \"periodic_x\"\n\
                 [[effect]]\nkind = \"bottom_wall\"\n[integration]\ndt = 1e-4\nthreads = {threads}\n"
            ),
            "escape.toml",
        )
        .unwrap();
        let sampling = Sampling {
            particles_interval_s: Some(1e-4),
            ..Sampling::default()
        };
        let mut rig = DemRig::free(scene, sampling).unwrap();
        let mut got: Vec<Sample> = Vec::new();
        let err = rig
            .advance(10.0, &mut |s| {
                got.push(s.clone());
                Ok(())
            })
            .unwrap_err();
        (got, format!("{err:?}"), rig.time_s())
    };
    let (one, one_err, one_end_s) = samples_until_the_escape(1);
    let (two, two_err, two_end_s) = samples_until_the_escape(2);
    assert!(one_err.contains("ParticleEscaped"), "{one_err}");
    assert_eq!(one_err, two_err);
    assert_eq!(one_end_s, two_end_s);
    // The particles' stream alone is 10 kHz (the disk escapes after 0.043 s): hundreds of
    // samples, up to just before the escape.
    let last_t_s = |samples: &[Sample]| match samples.last() {
        Some(Sample::Particles(p)) => p.t_s,
        other => panic!("expected a particles sample last, got {other:?}"),
    };
    assert!(one.len() > 300, "{}", one.len());
    assert!(
        two_end_s - last_t_s(&two) <= 1e-4,
        "{two_end_s} {}",
        last_t_s(&two)
    );
    assert!(one == two, "{} samples against {}", one.len(), two.len());
}
