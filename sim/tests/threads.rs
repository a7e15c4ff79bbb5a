//! Threads: a run with N worker threads is reproducible bit for bit run to run, and agrees with
//! the single-threaded run to round-off (forces are summed in another order).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

/// A pile under a piston (so that every worker's grains load a wall) after 6 time units:
/// positions and the walls' loads.
fn run(threads: usize) -> (Vec<(f64, f64)>, Vec<f64>) {
    let extra = format!(
        "[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 1.0\n[integration]\nthreads = {threads}"
    );
    let toml = common::pile_toml(60, 12.0, 30.0, 0.5, &extra);
    let mut w = common::world(&toml);
    w.run_for(6.0).unwrap();
    assert!(w.observe().contacts > 30, "the pile must have collided");
    let loads = w.state().bodies.iter().map(|b| b.contact_fy).collect();
    (common::positions(&w), loads)
}

#[test]
fn threaded_runs_repeat_exactly_and_match_one_thread_to_round_off() {
    let (one, loads_one) = run(1);
    let (two_a, loads_two) = run(2);
    let (two_b, _) = run(2);
    assert!(two_a
        .iter()
        .zip(&two_b)
        .all(|(a, b)| a.0.to_bits() == b.0.to_bits() && a.1.to_bits() == b.1.to_bits()));
    // The walls feel every worker's contacts: the loads agree to the round-off grown over the
    // collapse (measured 2e-6 relative); a worker's contacts missing would be an O(1) difference.
    for (a, b) in loads_one.iter().zip(&loads_two) {
        assert!(
            (a - b).abs() <= 1e-4 * a.abs().max(1.0),
            "wall load {a} (1 thread) vs {b} (2 threads)"
        );
    }
    assert!(
        loads_one.iter().all(|l| l.abs() > 1.0),
        "walls unloaded: {loads_one:?}"
    );
    // Round-off differences (1e-16 per force sum) grow in a colliding pile, exponentially in a
    // dense flow; over these 6 time units they stay far below a grain size.
    let max_diff = one
        .iter()
        .zip(&two_a)
        .map(|(a, b)| (a.0 - b.0).abs().max((a.1 - b.1).abs()))
        .fold(0.0, f64::max);
    eprintln!("1 vs 2 threads: positions differ by at most {max_diff:.3e} d");
    assert!(max_diff < 1e-6, "1 vs 2 threads differ by {max_diff}");
}
