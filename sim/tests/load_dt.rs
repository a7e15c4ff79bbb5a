//! `[integration.dt_from_load]` (issue 16, item 3): dt re-derived from the load. Without the
//! option nothing changes; with it dt at a low pressure is longer than at P_max and never above
//! the stable bound of the load of now; a sudden jump from a low pressure to P_max stays stable
//! and within the energy the piston put in.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::timestep;
use shearcell_sim::{Scene, Snapshot, WallRole, World};

/// P_max of these tests, m g/d, and the low pressure the pack is settled at.
const P_MAX: f64 = 100.0;
const P_LOW: f64 = 1.0;

/// A pile of 60 disks under a piston at `P_LOW`, dt chosen for `P_MAX`; `load` is appended to
/// its `[integration]` table.
fn pile(load: &str) -> String {
    let extra = format!(
        "[[effect]]\nkind = \"piston\"\nmass = 20.0\npressure = {P_LOW}\n[[effect]]\nkind = \"damping\"\nrate = 0.5\n\
         [integration]\nmax_pressure = {P_MAX}\n{load}"
    );
    common::pile_toml(30, 8.0, 20.0, 0.5, &extra)
}

/// The pile at rest at `P_LOW` (kinetic energy per grain below 1e-6 m g d), dt re-derived at
/// rest.
fn settled(load: &str) -> World {
    let mut w = common::world(&pile(load));
    w.retime(P_LOW);
    let relaxed = w.relax(1e-6, 1.0, 100.0).unwrap();
    assert!(relaxed.converged, "{relaxed:?}");
    // A window of the load at rest (the one above holds the fall's impacts).
    w.retime(P_LOW);
    w.run_steps(500).unwrap();
    w
}

/// The tightest stable bound over the scene's pair kinds at the force of the largest overlap now.
fn stable_bound_now(w: &World) -> f64 {
    let c = w.config();
    let force = timestep::force_at_overlap(&c.law, &c.pair_kinds, w.observe().max_overlap);
    c.pair_kinds
        .iter()
        .map(|p| timestep::stable_dt(&c.law, p, force, c.effects.rotation))
        .fold(f64::INFINITY, f64::min)
}

fn bits(w: &World) -> Vec<u64> {
    let p = &w.state().particles;
    [&p.x, &p.y, &p.vx, &p.vy, &p.omega]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect()
}

#[test]
fn without_the_option_retime_changes_nothing() {
    let toml = pile("");
    let mut plain = common::world(&toml);
    let mut retimed = common::world(&toml);
    let dt = plain.dt();
    for k in 0..20 {
        plain.run_steps(200).unwrap();
        // What the rig does at every protocol step: a no-op for a fixed-dt scene.
        let info = retimed.retime(if k % 2 == 0 { P_LOW } else { P_MAX });
        assert_eq!(info.dt.to_bits(), dt.to_bits());
        retimed.run_steps(200).unwrap();
    }
    assert_eq!(bits(&plain), bits(&retimed));
}

#[test]
fn dt_is_longer_at_low_pressure_and_never_above_the_stable_bound() {
    let mut w = settled("dt_from_load = { margin = 2.0 }");
    let fixed = common::world(&pile("")).dt();
    let low = w.retime(P_LOW);
    assert!(low.dt <= low.stable_dt, "{low:?}");
    w.set_piston_pressure(P_MAX).unwrap();
    let high = w.retime(P_MAX);
    // dt ∝ F^(-1/6): a hundredfold load (plus the weight, the same at both) is well over 10% finer.
    assert!(low.dt > 1.1 * high.dt, "low {low:?}, high {high:?}");
    // At rest at P_LOW the load is far below the F_max of the fixed dt (P_max and a free fall).
    assert!(low.dt > fixed, "low {low:?}, fixed {fixed}");
    // While the pack takes the load: every step's dt within the bound of its largest contact.
    for _ in 0..3000 {
        w.step().unwrap();
        assert!(w.dt() <= stable_bound_now(&w), "t = {}", w.time());
        assert!(w.dt() <= w.config().timestep.stable_dt);
    }
}

#[test]
fn the_smallest_dt_is_the_fixed_dt_or_the_dt_at_the_largest_accepted_overlap() {
    let fixed = Scene::from_toml(&pile(""), "<test>").unwrap();
    assert_eq!(fixed.smallest_dt().to_bits(), fixed.config.dt().to_bits());
    let load = Scene::from_toml(&pile("dt_from_load = { margin = 2.0 }"), "<test>").unwrap();
    // At an overlap of half the smallest radius the force is far above F_max (set by P_max):
    // with t_c ∝ F^(-1/6) the floor is below the scene's dt, but by a bounded factor (a bound
    // of steps at the floor refuses only what could not run).
    let ratio = load.config.dt() / load.smallest_dt();
    assert!(ratio > 1.5 && ratio < 20.0, "dt / smallest dt = {ratio}");
}

#[test]
fn a_jump_from_low_pressure_to_p_max_stays_stable_and_within_the_work_done() {
    let mut w = settled("dt_from_load = { margin = 2.0 }");
    let dt_low = w.retime(P_LOW).dt;
    // The hard case: the load jumps a hundredfold and dt is not re-derived for it beforehand,
    // so only the engine's own tightening (a contact above the force dt was chosen for) holds it.
    let c = w.config().clone();
    let g = c.effects.gravity.map_or(0.0, |v| -v[1]);
    let potential = |w: &World| {
        let p = &w.state().particles;
        let grains: f64 = p.grains().map(|i| p.mass[i] * g * p.y[i]).sum();
        let piston = w.state().body(WallRole::Top).unwrap();
        grains + 20.0 * g * piston.y
    };
    let y0 = w.state().body(WallRole::Top).unwrap().y;
    let e0 = w.total_kinetic_energy() + potential(&w);
    // Energy stored in the contacts at the start, which the jump may release: Hertz normal
    // energy (2/5) K Δ^{5/2} per contact at most at the largest overlap, and the tangential
    // springs, which under Coulomb hold at most μ² k_n′/(0.8 k_t′) times their normal energy
    // (F_t ≤ μ F_n, E_t = F_t²/2k_t, k_t = k_t′√(ΔR), E_n = (2/5) F_n Δ).
    let o = w.observe();
    let k_max = c
        .pair_kinds
        .iter()
        .map(|p| c.law.kn * p.reff.sqrt())
        .fold(0.0, f64::max);
    let tangential = 1.0 + c.law.mu * c.law.mu * c.law.kn / (0.8 * c.law.kt);
    let stored = o.contacts as f64 * 0.4 * k_max * o.max_overlap.powf(2.5) * tangential;
    w.set_piston_pressure(P_MAX).unwrap();
    // The floor a bound on a run's steps counts with (`Scene::smallest_dt`).
    let smallest = Scene::from_toml(&pile("dt_from_load = { margin = 2.0 }"), "<test>")
        .unwrap()
        .smallest_dt();
    let mut peak_overlap: f64 = 0.0;
    for _ in 0..4000 {
        w.step().unwrap();
        assert!(
            w.dt() >= smallest,
            "dt {} below the floor {smallest}",
            w.dt()
        );
        // With damping (contact and velocity) the mechanical energy gained is at most the work
        // of the pressure on the piston plus what the contacts held: 1% covers the integration
        // error of velocity Verlet at ≥ 50 steps a collision (second order, ~(π/50)² per one).
        let piston_y = w.state().body(WallRole::Top).unwrap().y;
        let work = P_MAX * c.width * (y0 - piston_y);
        let gained = w.total_kinetic_energy() + potential(&w) - e0;
        assert!(
            gained <= 1.01 * work.max(0.0) + stored + 1e-9,
            "t = {}: gained {gained:.4e}, work {work:.4e}, stored {stored:.4e}",
            w.time()
        );
        assert!(w.dt() <= stable_bound_now(&w), "t = {}", w.time());
        peak_overlap = peak_overlap.max(w.observe().max_overlap);
    }
    // The engine tightened dt as the load came (and stopped no run on an excessive overlap:
    // every step above returned Ok).
    assert!(w.dt() < dt_low, "dt {} vs {dt_low} before the jump", w.dt());
    assert!(peak_overlap < 0.25, "largest overlap {peak_overlap}");
}

#[test]
fn a_restored_run_with_dt_from_load_continues_bit_identically() {
    let toml = pile("dt_from_load = {}");
    let mut uninterrupted = common::world(&toml);
    uninterrupted.run_steps(3000).unwrap();
    let branch = uninterrupted.snapshot();
    uninterrupted.retime(P_LOW);
    uninterrupted.run_steps(2000).unwrap();
    let mut restored = World::restore(branch).unwrap();
    restored.retime(P_LOW);
    restored.run_steps(2000).unwrap();
    assert_eq!(uninterrupted.dt().to_bits(), restored.dt().to_bits());
    assert_eq!(bits(&uninterrupted), bits(&restored));
    // The snapshot file keeps the window of the load too.
    let dir = std::env::temp_dir().join(format!("shearcell-load-dt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("w.snap");
    uninterrupted.snapshot().save(&path).unwrap();
    let loaded = Snapshot::load(&path).unwrap();
    assert_eq!(
        loaded.load_peak_overlap.to_bits(),
        uninterrupted.snapshot().load_peak_overlap.to_bits()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_invalid_dt_from_load_is_refused_with_its_field() {
    for (load, field) in [
        (
            "dt_from_load = { margin = 0.5 }",
            "integration.dt_from_load.margin",
        ),
        ("dt = 1e-4\ndt_from_load = {}", "integration.dt_from_load"),
        ("dt_from_load = { margin = 2.0, every = 3 }", "every"),
    ] {
        let err = shearcell_sim::Scene::from_toml(&pile(load), "pile.toml")
            .err()
            .unwrap_or_else(|| panic!("{load} accepted"))
            .to_string();
        assert!(
            err.contains("pile.toml") && err.contains(field),
            "{load}: {err}"
        );
    }
}
