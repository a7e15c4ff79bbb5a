//! Protocol files: the shipped ones validate and plan exactly the phases and cycles they say;
//! malformed ones give precise errors.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use shearcell_daq::run::protocol::{load, parse, PhaseKind};

fn shipped(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../protocols")
        .join(name)
}

#[test]
fn the_paper_protocol_plans_its_cycles_and_steps() {
    let p = load(&shipped("paper-sim.toml")).unwrap();
    let kinds: Vec<PhaseKind> = p.plan.iter().map(|ph| ph.kind).collect();
    // Prepare, 9 × (compress, decompress), compress to P_w, shear.
    assert_eq!(kinds.len(), 1 + 2 * 9 + 2);
    assert_eq!(kinds[0], PhaseKind::Prepare);
    assert_eq!(*kinds.last().unwrap(), PhaseKind::Shear);
    for c in 1..=9u32 {
        let legs: Vec<_> = p.plan.iter().filter(|ph| ph.cycle == c).collect();
        assert_eq!(legs.len(), 2, "cycle {c}");
        assert_eq!(legs[0].kind, PhaseKind::Compress);
        assert_eq!(legs[1].kind, PhaseKind::Decompress);
        // 20 steps of 5 m g/d up to P_max, and down to 0 (the first leg starts from the initial pressure).
        assert_eq!(*legs[0].pressure_targets_n_per_m.last().unwrap(), 98.1);
        assert_eq!(legs[1].pressure_targets_n_per_m.len(), 20);
        assert_eq!(*legs[1].pressure_targets_n_per_m.last().unwrap(), 0.0);
    }
    let working = &p.plan[kinds.len() - 2];
    assert_eq!(working.kind, PhaseKind::CompressToWorking);
    assert_eq!(working.pressure_targets_n_per_m, vec![4.905]);
    assert_eq!(p.plan.last().unwrap().duration_s, Some(22.4));
}

#[test]
fn the_lab_protocol_clamps_before_shearing() {
    let p = load(&shipped("lab.toml")).unwrap();
    let n = p.plan.len();
    assert_eq!(p.plan[n - 2].kind, PhaseKind::Clamp);
    assert_eq!(p.plan[n - 1].kind, PhaseKind::Shear);
    assert_eq!(
        p.plan
            .iter()
            .filter(|ph| ph.kind == PhaseKind::Compress)
            .count(),
        9
    );
}

#[test]
fn malformed_protocols_name_the_file_the_field_and_what_was_expected() {
    let good = std::fs::read_to_string(shipped("paper-sim.toml")).unwrap();
    let cases = [
        (
            good.replace("cycles = 9", "cycles = 9\nrepeats = 2"),
            "training.repeats",
            "unknown field",
        ),
        (
            good.replace("step_n_per_m = 4.905", "step_n_per_m = 400.0"),
            "training.control",
            "exceeds P_max",
        ),
        (
            good.replace("[6.4, 22.4]", "[6.4, 30.0]"),
            "shear.averaging_window_s",
            "≤ shear.duration_s",
        ),
        (
            good.replace("kind = \"pressure_steps\"", "kind = \"hydraulic\""),
            "training.control",
            "unknown variant",
        ),
        (
            good.replace("rate_per_s = 0.0313", "rate_per_s = -1.0"),
            "shear.rate_per_s",
            "≥ 0",
        ),
        (
            good.replace("[shear]", "[shearing]"),
            "shearing",
            "unknown field",
        ),
    ];
    for (k, (text, field, expect)) in cases.iter().enumerate() {
        let err = parse(text, "p.toml").unwrap_err().to_string();
        assert!(err.starts_with("p.toml: "), "case {k}: {err}");
        assert!(
            err.contains(field) && err.contains(expect),
            "case {k}: {err}"
        );
    }
}

/// Protocols whose run would not end, or whose log would fill the disk, are refused on the
/// field that makes them so (issue: reliability — `shear.duration_s = 1e300` ran a kinematic
/// rig that wrote 40 MB/s, `working_pressure_n_per_m = 1e300` was a `capacity overflow`).
#[test]
fn protocols_beyond_the_run_limits_are_refused_on_their_field() {
    let good = std::fs::read_to_string(shipped("paper-sim.toml")).unwrap();
    let cases = [
        (
            "working_pressure_n_per_m = 4.905",
            "working_pressure_n_per_m = 1e300",
            "shear.working_pressure_n_per_m",
            "steps in one leg",
        ),
        (
            "working_pressure_n_per_m = 4.905",
            "working_pressure_n_per_m = 1e12",
            "shear.working_pressure_n_per_m",
            "steps in one leg",
        ),
        (
            "duration_s = 22.4 ",
            "duration_s = 1e300 ",
            "shear.duration_s",
            "30 days",
        ),
        (
            "timeout_s = 3.2 ",
            "timeout_s = 1e4 ",
            "equilibrium.timeout_s",
            "30 days",
        ),
        (
            "displacement_hz = 10000",
            "displacement_hz = 1e9",
            "sampling.displacement_hz",
            "1e6 Hz",
        ),
        (
            "check_interval_s = 0.032 ",
            "check_interval_s = 1e-12 ",
            "equilibrium.check_interval_s",
            "checks",
        ),
        (
            "pressure_hz = 100",
            "pressure_hz = 100\nparticles_interval_s = 1e-9",
            "sampling.particles_interval_s",
            "pictures",
        ),
        (
            "duration_s = 22.4 ",
            "duration_s = 2e6 ",
            "sampling",
            "max_log_gb",
        ),
        (
            "[6.4, 22.4]",
            "[6.4, 22.4, 30.0]",
            "shear.averaging_window_s",
            "invalid length 3",
        ),
    ];
    for (from, to, field, says) in cases {
        assert!(good.contains(from), "{from:?}");
        let err = parse(&good.replacen(from, to, 1), "p.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(&format!("p.toml: {field}: ")) && err.contains(says),
            "{to}: {err}"
        );
    }
    // The same long shear is accepted when the protocol allows a larger log.
    let long = good
        .replacen("duration_s = 22.4 ", "duration_s = 2e6 ", 1)
        .replacen(
            "pressure_hz = 100",
            "pressure_hz = 100\nmax_log_gb = 250",
            1,
        );
    let p = parse(&long, "p.toml").unwrap();
    assert!(p.bounds.log_bytes > 8e9 && p.bounds.log_bytes <= 250e9);
}

#[test]
fn a_protocol_states_its_longest_run_and_largest_log() {
    let p = load(&shipped("paper-sim.toml")).unwrap();
    // 362 steps of at most 3.2 s, then 22.4 s of shear.
    assert_eq!(p.bounds.steps, 362);
    assert!((p.bounds.rig_time_s - (362.0 * 3.2 + 22.4)).abs() < 1e-9);
    // 8 B per displacement sample at 10 kHz, 100 B per slow sample at 2 × 100 Hz.
    let bytes_per_s = 10_000.0 * 8.0 + 200.0 * 100.0;
    assert!((p.bounds.log_bytes - p.bounds.rig_time_s * bytes_per_s).abs() < 1.0);
}
