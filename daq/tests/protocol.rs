//! Protocol files: the shipped ones validate and plan exactly the phases and cycles they say;
//! malformed ones give precise errors.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use shearcell_daq::protocol::{load, parse, PhaseKind};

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
