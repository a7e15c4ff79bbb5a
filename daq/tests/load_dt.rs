//! `[integration.dt_from_load]` on the DEM rig (issue 16, item 3): each protocol step re-derives
//! dt, the log's `/sim/diagnostics` carries the dt in use, so the shear at P_w runs on longer
//! steps than the step at P_max; and the timing of a run read from its log agrees with what the
//! executor measured.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{data, decode};

use shearcell_daq::run::{protocol, timing};
use shearcell_format::messages::{
    PhaseKind, ProtocolPhase, SimDiagnostics, PROTOCOL_PHASE, SIM_DIAGNOSTICS,
};
use shearcell_sim::Scene;

/// The small DEM test scene with `dt_from_load` on (the file ends with its [integration] table).
fn small_scene_with_dt_from_load() -> Scene {
    let text = std::fs::read_to_string(data("dem-rig-small.toml")).unwrap();
    Scene::from_toml(
        &format!("{text}\ndt_from_load = {{}}\n"),
        "dem-rig-small.toml",
    )
    .unwrap()
}

#[test]
fn each_protocol_step_re_derives_dt_and_the_log_shows_it() {
    let scene = small_scene_with_dt_from_load();
    let fixed_dt_s = scene.spec.units.t_s(scene.config.dt());
    let protocol = protocol::load(&data("short-protocol.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (run, log) = common::run_dem(scene, &protocol, &dir.path().join("run.mcap"));

    let events: Vec<ProtocolPhase> = decode(&log, PROTOCOL_PHASE);
    let diagnostics: Vec<SimDiagnostics> = decode(&log, SIM_DIAGNOSTICS);
    let dt_between = |from: f64, to: f64| -> Vec<f64> {
        diagnostics
            .iter()
            .filter(|d| d.t_s > from && d.t_s <= to)
            .map(|d| d.dt_s)
            .collect()
    };
    // The P_max step: from the compression's step before it to its own event.
    let steps: Vec<&ProtocolPhase> = events
        .iter()
        .filter(|e| e.event == shearcell_format::messages::PhaseEvent::Step)
        .collect();
    let k = steps
        .iter()
        .position(|e| {
            e.phase == PhaseKind::Compress
                && e.target_pressure_n_per_m == protocol.spec.training.max_pressure_n_per_m
        })
        .unwrap();
    let at_max = dt_between(steps[k - 1].t_s, steps[k].t_s);
    let shear_start = events
        .iter()
        .find(|e| e.phase == PhaseKind::Shear)
        .unwrap()
        .t_s;
    let at_shear = dt_between(shear_start, f64::INFINITY);
    assert!(!at_max.is_empty() && !at_shear.is_empty());
    let max_dt_at_max = at_max.iter().copied().fold(0.0, f64::max);
    let min_dt_at_shear = at_shear.iter().copied().fold(f64::INFINITY, f64::min);
    // P_w is half of P_max here: dt ∝ F^(-1/6) of the load, weight included, is longer at P_w.
    assert!(
        min_dt_at_shear > max_dt_at_max,
        "dt at P_max up to {max_dt_at_max:e} s, in the shear from {min_dt_at_shear:e} s"
    );
    // Below P_max dt is longer than the scene's fixed dt (chosen for P_max and a free fall).
    assert!(
        min_dt_at_shear > fixed_dt_s,
        "{min_dt_at_shear:e} vs fixed {fixed_dt_s:e}"
    );

    // The log's step times are the executor's, and its engine steps are those of the dt logged.
    let times = timing::with_wall_times(
        timing::from_log(&log, "run.mcap").unwrap(),
        &run.step_records,
    );
    assert_eq!(times.len(), run.steps);
    for (t, r) in times.iter().zip(&run.step_records) {
        assert_eq!((t.kind, t.cycle), (r.kind, r.cycle));
        // Both are differences of the same clock readings, as written to the log (f64 in JSON).
        assert!(
            (t.rig_time_s - r.rig_time_s).abs() <= 1e-9 * r.rig_time_s.abs(),
            "{t:?} {r:?}"
        );
        let steps = t.engine_steps.unwrap();
        // Bounded by the finest and coarsest dt logged (the diagnostics sample at 10 Hz: the
        // first ~0.1 s of a step is counted at the dt of the sample before, within these bounds).
        let (lo, hi) = diagnostics
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), d| {
                (lo.min(d.dt_s), hi.max(d.dt_s))
            });
        assert!(
            steps <= t.rig_time_s / lo * 1.000_001 && steps >= (t.rig_time_s - 0.1) / hi,
            "{t:?}"
        );
        assert_eq!(t.wall_time_s, Some(r.wall_time_s));
    }
    let table = timing::table(&times, 1.0);
    assert!(
        table.contains("by cycle") && table.contains(&format!("all {} steps", run.steps)),
        "{table}"
    );
}

/// The shear's wall step is checked on the dt the shear runs with: the `MAX_WALL_STEP_D` check
/// had run before the shear's retime, which re-derives a `dt_from_load` scene's dt at P_w (here
/// it shortens it, 3.438e-4 → 3.386e-4, as the window's largest force counts; at another load it
/// lengthens it). A drive speed between the two dts' limits is judged on the dt after the
/// retime: the order decides the outcome, and the test fails with the old order.
#[test]
fn the_shears_wall_step_is_judged_on_the_retimed_dt() {
    use shearcell_daq::run::executor::{execute_phases, Execution};
    use shearcell_daq::run::rig::Rig;
    use shearcell_daq::simulated::dem::{DemRig, MAX_WALL_STEP_D};
    use shearcell_daq::DaqError;
    let scene = small_scene_with_dt_from_load();
    let protocol = protocol::load(&data("short-protocol.toml")).unwrap();
    let shear = protocol
        .plan
        .iter()
        .position(|p| p.kind == PhaseKind::Shear)
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut log = shearcell_format::LogWriter::create(
        &dir.path().join("run.mcap"),
        shearcell_format::LogOptions::default(),
    )
    .unwrap();
    let mut rig = DemRig::for_protocol(scene.clone(), &protocol).unwrap();
    let mut run = Execution::default();
    execute_phases(
        &protocol,
        &protocol.plan[..shear],
        &mut rig,
        &mut log,
        &mut run,
    )
    .unwrap();
    let before = rig.dt();
    // The dt after the retime, on a copy of the rig started with a slow drive.
    let (sampling, control) = (protocol.spec.sampling, protocol.spec.training.control);
    let mut probe =
        DemRig::continue_from(scene.clone(), rig.checkpoint().unwrap(), sampling, control).unwrap();
    probe.set_shear_speed(1e-9).unwrap();
    let after = probe.dt();
    assert!(after != before, "the retime must change dt here: {before}");
    // A speed between the two limits: MAX_WALL_STEP_D / √(before · after) d per time unit.
    let unit_m_per_s = scene.spec.units.velocity_m_per_s(1.0);
    let speed_m_per_s = MAX_WALL_STEP_D / (before * after).sqrt() * unit_m_per_s;
    let too_fast_after = speed_m_per_s / unit_m_per_s * after > MAX_WALL_STEP_D;
    match rig.set_shear_speed(speed_m_per_s) {
        Err(DaqError::Invalid { field, .. }) if too_fast_after => {
            assert_eq!(field, "shear.rate_per_s");
        }
        Ok(()) if !too_fast_after => {}
        other => panic!(
            "dt {before} → {after}: a step of {} d after the retime, got {other:?}",
            speed_m_per_s / unit_m_per_s * after
        ),
    }
    log.finish().unwrap();
}
