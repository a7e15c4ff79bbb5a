//! Threads: a run with N worker threads is the single-threaded run bit for bit (each disk's
//! contact forces are summed in the one-thread order, whichever worker sums them).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

/// A pile under a piston (so that every worker's grains load a wall) after 10 time units, when
/// it has landed (the free fall from the cell's top takes √(2 · 30 / g) ≈ 7.7): positions and
/// the walls' loads. Earlier, the pile is still falling, and whether the piston touches it at
/// the last step depends on the round-off of the contact law.
fn run(threads: usize) -> (Vec<(f64, f64)>, Vec<f64>) {
    let extra = format!(
        "[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 1.0\n[integration]\nthreads = {threads}"
    );
    let toml = common::pile_toml(60, 12.0, 30.0, 0.5, &extra);
    let mut w = common::world(&toml);
    w.run_for(10.0).unwrap();
    assert!(w.observe().contacts > 30, "the pile must have collided");
    let loads = w.state().bodies.iter().map(|b| b.contact_fy).collect();
    (common::positions(&w), loads)
}

#[test]
fn threaded_runs_are_the_single_threaded_run_bit_for_bit() {
    let bits = |(positions, loads): (Vec<(f64, f64)>, Vec<f64>)| {
        let p: Vec<[u64; 2]> = positions
            .iter()
            .map(|(x, y)| [x.to_bits(), y.to_bits()])
            .collect();
        (p, loads.iter().map(|l| l.to_bits()).collect::<Vec<u64>>())
    };
    let (one, loads_one) = run(1);
    assert!(
        loads_one.iter().all(|l| l.abs() > 1.0),
        "walls unloaded: {loads_one:?}"
    );
    let one = bits((one, loads_one));
    // Two and three workers: every worker's grains load the walls, and the workers' contact
    // ranges (balanced by entries) differ from their grain ranges (an even split), so entries
    // computed by one worker are summed by another. A force summed in another order, a
    // worker's contacts missing or counted twice, would change the bits at once.
    for threads in [2, 3] {
        let other = bits(run(threads));
        let moved = one.0.iter().zip(&other.0).filter(|(a, b)| a != b).count();
        assert_eq!(
            moved, 0,
            "{threads} threads: {moved} grains differ from 1 thread's"
        );
        assert_eq!(one.1, other.1, "{threads} threads: the walls' loads differ");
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
        // Ten time units, in loops of about one (the last step's dt decides the next loop's):
        // the pile has landed by the eighth (see `run`).
        let mut dts = std::collections::BTreeSet::new();
        for _ in 0..10 {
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

#[test]
fn the_stages_are_timed_only_when_asked_and_timing_changes_no_bit() {
    // The step reads the clock only for benchmarks (`World::time_stages`): untimed, every
    // stage's timer stays zero; timed, they count, and the run is the same bit for bit.
    let extra =
        "[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 1.0\n[integration]\nthreads = 2";
    let toml = common::pile_toml(60, 12.0, 30.0, 0.5, extra);
    let (mut untimed, mut timed) = (common::world(&toml), common::world(&toml));
    timed.time_stages();
    for w in [&mut untimed, &mut timed] {
        w.run_steps(2000).unwrap();
    }
    let t = untimed.timers();
    assert_eq!(
        [t.grains, t.walls, t.neighbors, t.contacts],
        [std::time::Duration::ZERO; 4]
    );
    let t = timed.timers();
    assert!(t.grains > std::time::Duration::ZERO && t.contacts > std::time::Duration::ZERO);
    assert_eq!(common::positions(&untimed), common::positions(&timed));
}
