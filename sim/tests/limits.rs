//! Scenes that ask more than a run can give are refused before anything is allocated, naming
//! the field (issue: reliability — `height = 1e300` was a `capacity overflow` panic, `count =
//! 1000000000` an out-of-memory abort, `accel = 1e308` a check that printed dt = 0).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use shearcell_sim::{Scene, SimError};

/// The shipped demo scene with one line replaced.
fn demo_with(from: &str, to: &str) -> String {
    let text = include_str!("../../scenes/demo.toml");
    assert!(text.contains(from), "the demo scene has no {from:?}");
    text.replacen(from, to, 1)
}

/// The field an invalid scene is refused on.
fn refused_field(text: &str) -> (String, String) {
    match Scene::from_toml(text, "demo.toml") {
        Err(SimError::Invalid { field, message, .. }) => (field, message),
        Err(e) => panic!("refused, but not as invalid: {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn sizes_beyond_the_limits_are_refused_on_their_field() {
    let cases = [
        (
            "height = 50.0",
            "height = 1e300",
            "cell",
            "cells of the largest disk",
        ),
        ("width = 20.0", "width = 1e12", "effect[5].row", "particles"),
        (
            "count = 200 }, {",
            "count = 1000000000 }, {",
            "grains.species",
            "at most 1000000",
        ),
        (
            "row = { diameter_min = 1.0, diameter_max = 2.0 }",
            "row = { diameter_min = 1e-9, diameter_max = 2.0 }",
            "effect[5].row",
            "particles",
        ),
        (
            "row = { diameter_min = 1.0, diameter_max = 2.0 }",
            "row = { diameter_min = 1.0, diameter_max = 2.0, spacing = 1e-12 }",
            "effect[5].row",
            "particles",
        ),
        (
            "accel = 1.0",
            "accel = 1e308",
            "effect[0].accel",
            "Hertz model no longer holds",
        ),
        (
            "pressure = 0.5",
            "pressure = 1e12",
            "effect[6].pressure",
            "Hertz model no longer holds",
        ),
        (
            "[run]",
            "[integration]\nmax_pressure = 1e308\n[run]",
            "integration.max_pressure",
            "Hertz model no longer holds",
        ),
        (
            "[run]",
            "[integration]\ndt = 5e-324\n[run]",
            "integration.dt",
            "collision time",
        ),
        (
            "duration = 30.0",
            "duration = 1e300",
            "run.duration",
            "steps",
        ),
        (
            "sample_interval = 0.25",
            "sample_interval = 5e-324",
            "run.sample_interval",
            "samples",
        ),
    ];
    for (from, to, field, says) in cases {
        let (got, message) = refused_field(&demo_with(from, to));
        assert_eq!(got, field, "{to}: {message}");
        assert!(message.contains(says), "{to}: {message}");
        // Numbers are echoed short: 1e300 is not written out in 300 digits.
        assert!(message.len() < 400, "{to}: {message}");
    }
}

#[test]
fn listed_disks_must_fit_the_cell() {
    let scene = |disks: &str| {
        format!(
            "[cell]\nwidth = 20.0\nheight = 20.0\n[grains]\nkind = \"list\"\ndisks = [ {disks} ]\n"
        )
    };
    for (disks, field) in [
        ("{ x = 30.0, y = 10.0 }", "grains.disks[0].x"),
        ("{ x = 5.0, y = -1.0 }", "grains.disks[0].y"),
        (
            "{ x = 5.0, y = 10.0, diameter = 1e300 }",
            "grains.disks[0].diameter",
        ),
    ] {
        assert_eq!(refused_field(&scene(disks)).0, field, "{disks}");
    }
    assert!(Scene::from_toml(&scene("{ x = 10.0, y = 10.0 }"), "ok.toml").is_ok());
}
