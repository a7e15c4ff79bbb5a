//! Skin independence: the Verlet skin changes when the list is rebuilt, never the trajectory.
//! The list is sorted per grain and pairs out of contact add nothing, so forces are summed in the
//! same order whatever the skin: trajectories agree bit for bit, which this test asserts (a
//! tolerance would hide a change of summation order, which is what the guarantee is about).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

#[test]
fn trajectories_are_identical_for_any_skin() {
    let run = |skin: f64| {
        let toml = common::pile_toml(
            40,
            10.0,
            25.0,
            0.5,
            &format!("[integration]\nskin = {skin}"),
        );
        let mut w = common::world(&toml);
        // A falling, colliding pile: contacts form and break, the list is rebuilt often.
        w.run_for(6.0).unwrap();
        (
            common::positions(&w),
            w.neighbor_builds(),
            w.observe().contacts,
        )
    };
    let (reference, builds_ref, contacts) = run(0.3);
    assert!(
        contacts > 20,
        "the pile must have collided: {contacts} contacts"
    );
    for skin in [0.02, 0.1, 1.0] {
        let (positions, builds, _) = run(skin);
        assert_ne!(
            builds, builds_ref,
            "skin {skin} should rebuild at other times"
        );
        let max_diff = positions
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a.0 - b.0).abs().max((a.1 - b.1).abs()))
            .fold(0.0, f64::max);
        assert_eq!(
            max_diff, 0.0,
            "skin {skin}: trajectories differ by {max_diff}"
        );
    }
}
