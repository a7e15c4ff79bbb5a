//! Periodic wrap: a contact across x = 0 / L_x keeps its tangential history; a pack translated
//! by any x gives the same forces.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

/// Two frictional disks colliding obliquely (closing at 0.4 in x, sliding at 0.1 in y) while both
/// drift in −x at about 1, the first centred at `x0`. A small skin forces list rebuilds.
fn sliding_pair(x0: f64) -> shearcell_sim::World {
    common::world(&format!(
        r#"
        cell = {{ width = 10.0, height = 10.0 }}
        [grains]
        kind = "list"
        disks = [ {{ x = {x0}, y = 5.0, vx = -0.8, vy = 0.05, omega = 0.2 }},
                  {{ x = {x1}, y = 5.0, vx = -1.2, vy = -0.05 }} ]
        [[effect]]
        kind = "friction"
        coefficient = 0.5
        [[effect]]
        kind = "rotation"
        [[effect]]
        kind = "periodic_x"
        [integration]
        skin = 0.02
        dt = 2e-5
        "#,
        x1 = x0 + 1.01,
    ))
}

#[test]
fn contact_across_the_boundary_keeps_its_history() {
    // Pair A straddles x = 0 and its first disk crosses it during the contact; pair B is the
    // same pair in mid-cell.
    let mut a = sliding_pair(0.005);
    let mut b = sliding_pair(5.005);
    let mut max_ft: f64 = 0.0;
    for _ in 0..100 {
        a.run_for(0.001).unwrap();
        b.run_for(0.001).unwrap();
        let (pa, pb) = (&a.state().particles, &b.state().particles);
        // Same forces to round-off. Positions near 5 carry an ulp of 9e-16, near 0 far less; on
        // an overlap of ~3e-3 d that is 3e-13 relative per step, ~2e-9 over the 5000 steps. A
        // lost spring would change the force by O(1): 1e-7 separates the two cases.
        let tol = |f: f64| 1e-7 * (1.0 + f.abs());
        for k in 0..2 {
            assert!(
                (pa.fx[k] - pb.fx[k]).abs() < tol(pb.fx[k]),
                "fx {} vs {}",
                pa.fx[k],
                pb.fx[k]
            );
            assert!(
                (pa.fy[k] - pb.fy[k]).abs() < tol(pb.fy[k]),
                "fy {} vs {}",
                pa.fy[k],
                pb.fy[k]
            );
            assert!((pa.torque[k] - pb.torque[k]).abs() < tol(pb.torque[k]));
        }
        max_ft = max_ft.max(pa.fy[0].abs());
    }
    // The tangential (here vertical) force built up, the first disk wrapped to x ≈ L_x, and the
    // list was rebuilt on the way: the history survived both.
    assert!(max_ft > 0.1, "no tangential force built up: {max_ft}");
    assert!(
        a.state().particles.x[0] > 9.0,
        "did not wrap: x = {}",
        a.state().particles.x[0]
    );
    assert!(a.observe().contacts == 0, "the disks should have separated");
    assert!(
        a.neighbor_builds() > 3,
        "list rebuilt only {} times",
        a.neighbor_builds()
    );
    assert!(a.tangential_history_len() > 0);
}

/// A dense periodic triangular pack with slight overlaps and small random velocities.
fn lattice_pack(shift: f64) -> String {
    let spacing = 0.997;
    let (cols, rows) = (10, 8);
    let width = cols as f64 * spacing;
    let mut disks = Vec::new();
    let mut seed: u64 = 99;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for r in 0..rows {
        for c in 0..cols {
            let x = (c as f64 + 0.5 * (r % 2) as f64) * spacing + 1e-3 * rnd() + shift;
            let y = 2.0 + r as f64 * spacing * 3f64.sqrt() / 2.0;
            disks.push(format!(
                "{{ x = {x}, y = {y}, vx = {}, vy = {}, omega = {} }}",
                0.1 * rnd(),
                0.1 * rnd(),
                0.1 * rnd()
            ));
        }
    }
    format!(
        r#"
        cell = {{ width = {width}, height = 20.0 }}
        [grains]
        kind = "list"
        disks = [ {} ]
        [[effect]]
        kind = "friction"
        coefficient = 0.5
        [[effect]]
        kind = "rotation"
        [[effect]]
        kind = "periodic_x"
        "#,
        disks.join(",\n")
    )
}

#[test]
fn translating_a_pack_in_x_changes_no_force() {
    let reference = common::world(&lattice_pack(0.0));
    let rp = &reference.state().particles;
    let scale = rp
        .fx
        .iter()
        .chain(&rp.fy)
        .fold(0.0_f64, |m, f| m.max(f.abs()));
    assert!(
        reference.observe().contacts > 100,
        "the pack must be in contact"
    );
    for shift in [0.37, 3.1, 7.77, -2.5] {
        let moved = common::world(&lattice_pack(shift));
        let mp = &moved.state().particles;
        for i in rp.grains() {
            // Positions are rounded differently after the shift and the wrap: agreement to
            // 1e-9 of the largest force is round-off of an overlap of ~1e-3 d.
            assert!(
                (rp.fx[i] - mp.fx[i]).abs() < 1e-9 * scale,
                "shift {shift}: fx[{i}] {} vs {}",
                rp.fx[i],
                mp.fx[i]
            );
            assert!(
                (rp.fy[i] - mp.fy[i]).abs() < 1e-9 * scale,
                "shift {shift}: fy[{i}]"
            );
            assert!(
                (rp.torque[i] - mp.torque[i]).abs() < 1e-9 * scale,
                "shift {shift}: torque[{i}]"
            );
        }
    }
}
