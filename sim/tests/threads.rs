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
    let max_diff = |other: &[(f64, f64)]| {
        one.iter()
            .zip(other)
            .map(|(a, b)| (a.0 - b.0).abs().max((a.1 - b.1).abs()))
            .fold(0.0, f64::max)
    };
    let diff = max_diff(&two_a);
    eprintln!("1 vs 2 threads: positions differ by at most {diff:.3e} d");
    assert!(diff < 1e-6, "1 vs 2 threads differ by {diff}");
    // Three workers: two force buffers, each summed over every chunk and the walls.
    let (three, loads_three) = run(3);
    let diff = max_diff(&three);
    eprintln!("1 vs 3 threads: positions differ by at most {diff:.3e} d");
    assert!(diff < 1e-6, "1 vs 3 threads differ by {diff}");
    for (a, b) in loads_one.iter().zip(&loads_three) {
        assert!(
            (a - b).abs() <= 1e-4 * a.abs().max(1.0),
            "wall load {a} (1 thread) vs {b} (3 threads)"
        );
    }
}

#[test]
fn a_step_loop_is_its_single_steps_bit_for_bit() {
    // run_steps fuses the pass that ends a step with the one that starts the next; it must be
    // the same arithmetic. A pile falling onto a piston-loaded floor, with friction, periodic x,
    // gravity, damping and dt from the load (dt changes between steps), on 1 and 2 threads, and
    // without damping (the fused pass is compiled for each set of field forces).
    for (threads, damping) in [(1, true), (2, true), (1, false)] {
        let damping = if damping {
            "[[effect]]\nkind = \"damping\"\nrate = 0.1\n"
        } else {
            ""
        };
        let extra = format!(
            "[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 1.0\n{damping}\
             [integration]\nthreads = {threads}\nmax_pressure = 1.0\ndt_from_load = {{ margin = 2.0 }}"
        );
        let toml = common::pile_toml(60, 12.0, 30.0, 0.5, &extra);
        let (mut fused, mut single) = (common::world(&toml), common::world(&toml));
        let mut total = 0;
        // Six time units, in loops of about one (the last step's dt decides the next loop's).
        let mut dts = std::collections::BTreeSet::new();
        for _ in 0..6 {
            // A new window of the load, as a protocol step opens one: dt re-derived from the
            // last loop's peak, then tightened within the loop whenever a contact exceeds it.
            fused.retime(0.0);
            single.retime(0.0);
            let steps = (1.0 / fused.dt()).round() as u64;
            fused.run_steps(steps).unwrap();
            for _ in 0..steps {
                single.step().unwrap();
            }
            total += steps;
            dts.insert(fused.dt().to_bits());
            assert_eq!(
                common::exact_state(&fused),
                common::exact_state(&single),
                "{threads} threads"
            );
        }
        assert!(fused.observe().contacts > 30, "the pile must have collided");
        assert_eq!(fused.state().step, total);
        assert!(dts.len() > 2, "dt never changed: {dts:?}");
    }
}
