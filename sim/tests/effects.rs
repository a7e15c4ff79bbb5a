//! Absent effects cost nothing: a frictionless scene stores no tangential history, a scene
//! without rotation no spins or torques; cross-effect rules are checked once, at validation.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::Scene;

const TWO_DISKS: &str = r#"
    cell = { width = 10.0, height = 10.0 }
    [grains]
    kind = "list"
    disks = [ { x = 4.0, y = 5.0, vx = 1.0 }, { x = 5.2, y = 5.1, vx = -1.0 } ]
"#;

#[test]
fn frictionless_scene_stores_no_tangential_history() {
    let mut w = common::world(TWO_DISKS);
    w.run_for(0.15).unwrap();
    assert!(w.neighbor_entries() > 0);
    assert_eq!(w.tangential_history_len(), 0);
    let p = &w.state().particles;
    assert!(p.omega.is_empty() && p.torque.is_empty() && p.inv_inertia.is_empty());
    // μ = 0 is no friction at all.
    let w = common::world(&format!(
        "{TWO_DISKS}\n[[effect]]\nkind = \"friction\"\ncoefficient = 0.0"
    ));
    assert_eq!(w.tangential_history_len(), 0);
}

#[test]
fn friction_stores_one_spring_per_listed_pair() {
    let w = common::world(&format!(
        "{TWO_DISKS}\n[[effect]]\nkind = \"friction\"\ncoefficient = 0.3"
    ));
    assert_eq!(w.tangential_history_len(), w.neighbor_entries());
    assert!(
        w.state().particles.omega.is_empty(),
        "no rotation asked for"
    );
}

#[test]
fn rotation_without_friction_is_refused() {
    let err = Scene::from_toml(
        &format!("{TWO_DISKS}\n[[effect]]\nkind = \"rotation\""),
        "s.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("s.toml") && err.contains("effect[0]") && err.contains("needs `friction`"),
        "{err}"
    );
}

#[test]
fn conflicting_and_repeated_effects_are_refused() {
    let err = Scene::from_toml(
        &format!(
            "{TWO_DISKS}\n[[effect]]\nkind = \"periodic_x\"\n[[effect]]\nkind = \"side_walls\""
        ),
        "s.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("effect[1]") && err.contains("exclude each other"),
        "{err}"
    );
    let err = Scene::from_toml(
        &format!("{TWO_DISKS}\n[[effect]]\nkind = \"lid\"\n[[effect]]\nkind = \"piston\"\nmass = 1.0\npressure = 0.0"),
        "s.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("effect[1].kind") && err.contains("conflicts with effect[0]"),
        "{err}"
    );
}

/// Every effect refuses a key it does not know, even the ones without settings (`rotation`,
/// `periodic_x` accepted any key before they became structs of their own): a misspelt setting
/// is an error, never silently ignored.
#[test]
fn an_effect_refuses_keys_it_does_not_know() {
    for kind in ["rotation", "periodic_x", "gravity", "friction"] {
        let err = Scene::from_toml(
            &format!("{TWO_DISKS}\n[[effect]]\nkind = \"{kind}\"\nfoo = 1"),
            "s.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("effect[0]") && err.contains("unknown field `foo`"),
            "{kind}: {err}"
        );
    }
}
