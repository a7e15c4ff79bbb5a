//! Hard cases stay numerically stable (no NaN, no energy blow-up) or are refused with a clear
//! message.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::{Scene, SimError, World};

fn pair(x1: f64, v: f64, extra: &str) -> String {
    format!(
        r#"
        cell = {{ width = 20.0, height = 20.0 }}
        [grains]
        kind = "list"
        disks = [ {{ x = 9.0, y = 10.0, vx = {v} }}, {{ x = {x1}, y = 10.0, vx = {mv} }} ]
        {extra}
        "#,
        mv = -v
    )
}

/// Every position, velocity and force finite.
fn assert_finite(w: &World) {
    let p = &w.state().particles;
    for v in [&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy, &p.omega] {
        assert!(
            v.iter().all(|a| a.is_finite()),
            "non-finite state at t = {}",
            w.time()
        );
    }
}

#[test]
fn overlapping_initial_placement_is_refused_naming_both_disks() {
    let err = Scene::from_toml(&pair(9.8, 0.0, ""), "hard.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("hard.toml")
            && err.contains("grains.disks[0]")
            && err.contains("grains.disks[1]"),
        "{err}"
    );
    // A slight overlap (0.4% of the radius, below the 1% accepted) is resolved gently.
    let mut w = common::world(&pair(9.998, 0.0, ""));
    w.run_for(1.0).unwrap();
    assert_finite(&w);
    assert!(
        w.observe().contacts == 0,
        "the disks should have been pushed apart"
    );
    // Released elastic energy only: (2/5) K Δ^{5/2} with K = 1e5, Δ = 0.002.
    assert!(w.observe().kinetic_energy <= 0.4 * 1e5 * 0.002f64.powf(2.5) * 1.000_001);
}

#[test]
fn very_stiff_contacts_get_a_smaller_default_dt_and_stay_stable() {
    let stiff = "[contact]\nkn = 2.0e9";
    let soft = Scene::from_toml(&pair(10.2, 1.0, ""), "<t>").unwrap();
    let scene = Scene::from_toml(&pair(10.2, 1.0, stiff), "<t>").unwrap();
    // t_c ∝ k^{-2/5} at fixed impact speed: 10⁴ stiffer is 40× shorter.
    let ratio = soft.config.timestep.dt / scene.config.timestep.dt;
    assert!((30.0..50.0).contains(&ratio), "dt ratio {ratio}");
    let mut w = World::new(&scene).unwrap();
    let e0 = w.observe().kinetic_energy;
    w.run_for(1.5).unwrap();
    assert_finite(&w);
    let e1 = w.observe().kinetic_energy;
    assert!(
        e1 > 0.0 && e1 < e0,
        "energy must decrease in a damped collision: {e0} -> {e1}"
    );
}

#[test]
fn high_speed_impacts_run_or_are_refused_beyond_the_hertz_range() {
    // ±10, closing at 20: Hertz overlap (5·0.5·20²/(4·1e5))^0.4 = 0.091 d, below the 0.1 d (20% of
    // the radius) accepted.
    let mut w = common::world(&pair(11.0, 10.0, ""));
    let e0 = w.observe().kinetic_energy;
    w.run_for(0.2).unwrap();
    assert_finite(&w);
    assert!(w.observe().kinetic_energy < e0);
    // v = 1000 would overlap the disks by more than their radius: refused, with the reason.
    let err = Scene::from_toml(&pair(11.0, 1000.0, ""), "fast.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("fast.toml") && err.contains("impact") && err.contains("Hertz"),
        "{err}"
    );
}

#[test]
fn near_zero_overlaps_give_finite_forces() {
    let extra =
        "[[effect]]\nkind = \"friction\"\ncoefficient = 0.5\n[[effect]]\nkind = \"rotation\"";
    // Overlap at round-off, 1e-15 d, at rest, stepped: the force is finite, repulsive, at most
    // the Hertz force at that overlap (√(Δ R_eff) k_n Δ ≈ 3e-18 m g with k_n = 2e5: the bound
    // 1e-12 leaves six decades for the damping term and round-off), equal and opposite (the
    // velocities stay opposite to round-off), and head-on, so no spin arises.
    let mut w = common::world(&pair(9.0 + 1.0 - 1e-15, 0.0, extra));
    w.run_steps(10).unwrap();
    assert_finite(&w);
    let p = &w.state().particles;
    assert!(p.fx[0] <= 0.0 && p.fx[1] >= 0.0, "repulsive: {:?}", p.fx);
    assert!(p.fx[0].abs() < 1e-12, "{:?}", p.fx);
    assert!((p.vx[0] + p.vx[1]).abs() <= 1e-25, "{:?}", p.vx);
    assert!(p.omega.iter().all(|&w| w == 0.0), "{:?}", p.omega);
    // Touching exactly and approaching at 1e-9: the contact forms from zero overlap. Stepped
    // through the collision, nothing becomes non-finite and no energy is created (the damped
    // contact can only remove it).
    let mut w = common::world(&pair(10.0, 1e-9, extra));
    let e0 = w.observe().kinetic_energy;
    for _ in 0..50 {
        w.run_for(0.01).unwrap();
        assert_finite(&w);
        assert!(
            w.observe().kinetic_energy <= e0 * (1.0 + 1e-9),
            "t = {}: energy created",
            w.time()
        );
    }
    assert!(
        w.observe().contacts == 1 || w.state().particles.vx[0] < 0.0,
        "the disks met: in contact, or bounced apart"
    );
}

#[test]
fn extreme_friction_coefficients_stay_stable() {
    for mu in [0.0, 10.0] {
        let extra = "[[effect]]\nkind = \"damping\"\nrate = 1.0";
        let mut w = common::world(&common::pile_toml(30, 8.0, 20.0, mu, extra).replace(
            "[[effect]]\n        kind = \"rotation\"",
            if mu == 0.0 {
                ""
            } else {
                "[[effect]]\n        kind = \"rotation\""
            },
        ));
        let r = w.relax(1e-8, 1.0, 100.0).unwrap();
        assert_finite(&w);
        assert!(
            r.converged,
            "μ = {mu}: did not settle (KE/grain {:.3e})",
            r.kinetic_energy_per_grain
        );
    }
}

#[test]
fn heavy_pistons_released_onto_a_pack_come_to_rest() {
    for mass in [100.0, 1.0e4] {
        let extra = format!(
            "[[effect]]\nkind = \"damping\"\nrate = 1.0\n[[effect]]\nkind = \"piston\"\nmass = {mass}\npressure = 0.0"
        );
        let mut w = common::world(&common::pile_toml(30, 8.0, 20.0, 0.5, &extra));
        let r = w.relax(1e-8, 1.0, 200.0).unwrap();
        assert_finite(&w);
        assert!(
            r.converged,
            "M = {mass}: KE/grain {:.3e}",
            r.kinetic_energy_per_grain
        );
        // Statics: the top wall carries M g / L_x.
        let top = w.observe().top_pressure.unwrap();
        assert!(
            (top - mass / 8.0).abs() / (mass / 8.0) < 0.01,
            "M = {mass}: top pressure {top}"
        );
        // The Hertz overlap under M g shared by a row of ~6 contacts stays well below the limit.
        assert!(
            w.observe().max_overlap < 0.25,
            "overlap {}",
            w.observe().max_overlap
        );
    }
}

#[test]
fn decompression_to_zero_pressure_is_stable() {
    let extra = "[[effect]]\nkind = \"damping\"\nrate = 1.0\n[[effect]]\nkind = \"piston\"\nmass = 10.0\npressure = 50.0";
    let mut w = common::world(&common::pile_toml(30, 8.0, 20.0, 0.5, extra));
    w.relax(1e-8, 1.0, 200.0).unwrap();
    let gap_loaded = w.observe().wall_gap.unwrap();
    w.set_piston_pressure(0.0).unwrap();
    let r = w.relax(1e-8, 1.0, 200.0).unwrap();
    assert_finite(&w);
    assert!(r.converged);
    // Unloading releases elastic energy: the gap grows back a little, never shrinks.
    assert!(
        w.observe().wall_gap.unwrap() >= gap_loaded,
        "gap shrank on unloading"
    );
}

#[test]
fn a_particle_escaping_the_cell_is_reported() {
    // No top wall; a disk thrown up at 10 d/√(d/g) leaves the region y ≤ 3 H.
    let toml = r#"
        cell = { width = 10.0, height = 5.0 }
        [grains]
        kind = "list"
        disks = [ { x = 5.0, y = 2.0, vy = 10.0 } ]
        [[effect]]
        kind = "periodic_x"
        [[effect]]
        kind = "bottom_wall"
    "#;
    let mut w = common::world(toml);
    let err = w.run_for(5.0).unwrap_err();
    assert!(
        matches!(err, SimError::ParticleEscaped { index: 0, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("escaped the cell"), "{err}");
}

#[test]
fn dt_at_the_stable_bound_runs_and_beyond_it_is_refused() {
    let base = common::pile_toml(
        30,
        8.0,
        20.0,
        0.5,
        "[[effect]]\nkind = \"damping\"\nrate = 1.0",
    );
    let bound = Scene::from_toml(&base, "<t>")
        .unwrap()
        .config
        .timestep
        .stable_dt;
    // At the bound (computed for the largest expected force, so actual contacts are softer).
    let mut w = common::world(&format!("{base}\n[integration]\ndt = {bound}"));
    let r = w.relax(1e-8, 1.0, 100.0).unwrap();
    assert_finite(&w);
    assert!(r.converged, "KE/grain {:.3e}", r.kinetic_energy_per_grain);
    // Beyond it: refused, stating the bound.
    let err = Scene::from_toml(
        &format!("{base}\n[integration]\ndt = {}", bound * 1.01),
        "dt.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("dt.toml") && err.contains("integration.dt") && err.contains("stable bound"),
        "{err}"
    );
    assert!(err.contains(&format!("{bound:.4e}")), "{err}");
}

/// Values valid alone that the chosen dt cannot hold are refused by the scene's check, naming
/// the field (issue 35: `check` had passed them and the run then blew up): a damping rate whose
/// one step removes more than the velocity, and a piston far lighter than any grain.
#[test]
fn damping_and_piston_mass_beyond_what_dt_holds_are_refused_at_the_field() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../campaigns/reproduction/scene.toml"
    );
    let scene = std::fs::read_to_string(path).unwrap();
    assert!(Scene::from_toml(&scene, "ok.toml").is_ok());
    for (from, to, field) in [
        ("rate = 0.5", "rate = 1e12", "].rate"),
        ("rate = 0.5", "rate = 1e300", "].rate"),
        ("mass = 40.0", "mass = 5e-324", "].mass"),
        ("mass = 40.0", "mass = 1e-4", "].mass"),
    ] {
        let text = scene.replacen(from, to, 1);
        let err = Scene::from_toml(&text, "bad.toml").unwrap_err().to_string();
        assert!(
            err.contains("bad.toml") && err.contains(field) && err.contains("expected"),
            "{to}: {err}"
        );
    }
    // At the bounds' safe side they run: damping 10 (rate · dt ≈ 2e-3) and a piston of 0.05 m.
    for text in [
        scene.replacen("rate = 0.5", "rate = 10.0", 1),
        scene.replacen("mass = 40.0", "mass = 0.05", 1),
    ] {
        let mut w = World::new(&Scene::from_toml(&text, "ok.toml").unwrap()).unwrap();
        w.run_for(2.0).unwrap();
        assert_finite(&w);
    }
}

/// A gas of 100 disks of two sizes (1 and 1.4) on a lattice, random velocities, in an open cell
/// (no walls, no gravity): `extra` adds effects and contact constants.
fn gas(extra: &str, seed: u64) -> String {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut disks = Vec::new();
    for i in 0..10 {
        for j in 0..10 {
            let d = if (i + j) % 2 == 0 { 1.0 } else { 1.4 };
            disks.push(format!(
                "{{ x = {}, y = {}, diameter = {d}, vx = {}, vy = {} }}",
                80.0 + 1.25 * f64::from(i),
                80.0 + 1.25 * f64::from(j),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0)
            ));
        }
    }
    format!(
        "cell = {{ width = 200.0, height = 200.0 }}\n[grains]\nkind = \"list\"\ndisks = [ {} ]\n{extra}",
        disks.join(", ")
    )
}

/// Linear momentum to round-off (issue 35, item 8): every contact force is applied equal and
/// opposite, so Σ m v stays its initial value through hundreds of frictional, damped
/// collisions, to 1e-12 of Σ m |v| (round-off of 100 sums over 10⁴ steps).
#[test]
fn momentum_is_conserved_to_round_off_through_frictional_damped_collisions() {
    let extra =
        "[[effect]]\nkind = \"friction\"\ncoefficient = 0.5\n[[effect]]\nkind = \"rotation\"";
    let mut w = common::world(&gas(extra, 3));
    let (px0, py0, scale) = common::momentum(&w);
    let mut collided = 0;
    for _ in 0..200 {
        w.run_for(0.01).unwrap();
        collided += w.observe().contacts;
        let (px, py, _) = common::momentum(&w);
        assert!(
            (px - px0).abs() < 1e-12 * scale && (py - py0).abs() < 1e-12 * scale,
            "t = {}: Σ m v = ({px}, {py}), initially ({px0}, {py0})",
            w.time()
        );
    }
    assert!(
        collided > 100,
        "the gas must collide: {collided} contacts over the samples"
    );
}

/// Energy over a long undamped run (issue 35, item 8): the frictionless, undamped gas (γ_n′ = 0)
/// conserves kinetic plus Hertz elastic energy; velocity Verlet's error per collision is second
/// order in dt and does not accumulate into a drift. Over 10⁵ steps and every collision of the
/// expanding gas, the energy once every contact has ended is within 1e-5 of the initial
/// (measured 7.7e-7 at dt = 2e-4, about t_c/50, and 1.2e-7 at 1e-4), and at dt/2 the error
/// falls more than 2.5-fold (second order would be 4).
#[test]
fn energy_is_conserved_over_a_long_undamped_run_at_second_order() {
    let error = |dt: f64| {
        let mut w = common::world(&gas(
            &format!("[contact]\ngamma_n = 0.0\ngamma_t = 0.0\n[integration]\ndt = {dt}"),
            5,
        ));
        let e0 = common::kinetic_energy(&w);
        let steps = (20.0 / dt) as u64;
        w.run_steps(steps).unwrap();
        // 20 time units: the gas has spread and no contact remains (no elastic energy).
        assert_eq!(w.observe().contacts, 0);
        assert_finite(&w);
        (common::kinetic_energy(&w) - e0).abs() / e0
    };
    let (coarse, fine) = (error(2e-4), error(1e-4));
    eprintln!("energy error over 20 time units: {coarse:.3e} at dt = 2e-4, {fine:.3e} at 1e-4");
    assert!(coarse < 1e-5, "{coarse}");
    assert!(fine < coarse / 2.5, "not second order: {coarse} → {fine}");
}

/// A pile whose disks span a size ratio of 1:10 (issue 35, item 8): 60 disks of d = 1 and 3 of
/// d = 10 fall under gravity onto the bottom wall, with friction, rotation and damping. The
/// neighbour grid is sized by the largest disk, so the small ones are found beside the large;
/// once settled the bottom wall carries the whole weight: its pressure equals Σ m g / L_x (the
/// reference), to 0.5% (measured at t = 65–80: within 4e-5, with the kinetic energy at 1e-9 of
/// the weight; at t = 60 the pile is still settling its last contacts).
#[test]
fn a_pile_of_size_ratio_one_to_ten_settles_and_carries_its_weight() {
    let toml = r#"
        seed = 3
        cell = { width = 40.0, height = 60.0 }
        [grains]
        kind = "random"
        species = [ { diameter = 1.0, count = 60 }, { diameter = 10.0, count = 3, mass = 100.0 } ]
        [[effect]]
        kind = "gravity"
        accel = 1.0
        [[effect]]
        kind = "friction"
        coefficient = 0.5
        [[effect]]
        kind = "rotation"
        [[effect]]
        kind = "damping"
        rate = 0.5
        [[effect]]
        kind = "periodic_x"
        [[effect]]
        kind = "bottom_wall"
        "#;
    let mut w = common::world(toml);
    w.run_for(60.0).unwrap();
    assert_finite(&w);
    let o = w.observe();
    let p = &w.state().particles;
    let weight: f64 = p.grains().map(|i| p.mass[i]).sum();
    let expected = weight / 40.0;
    let bottom = o.bottom_pressure.unwrap();
    assert!(
        o.kinetic_energy < 1e-3 * weight,
        "not settled: KE {}",
        o.kinetic_energy
    );
    assert!(
        (bottom / expected - 1.0).abs() < 0.005,
        "bottom wall {bottom} m g/d, the weight over the width {expected}"
    );
    assert!(o.max_overlap < 0.1, "largest overlap {} d", o.max_overlap);
}

/// A pack jammed under P = 10⁴ m g/d (issue 35, item 8). At the paper's stiffness the load
/// would overlap disks by about 0.2 d, and the scene check refuses it, naming the load; ten
/// times stiffer (k_n′ = 2×10⁷, overlaps about 0.01 d) the pack holds it: at rest the piston
/// carries P and the bottom wall P plus the grains' weight over the width, each to 1%.
#[test]
fn a_pack_under_ten_thousand_is_refused_at_the_papers_stiffness_and_holds_when_stiffer() {
    let scene = |kn: f64| {
        common::pile_toml(
            50,
            12.0,
            20.0,
            0.5,
            &format!(
                "[[effect]]\nkind = \"damping\"\nrate = 5.0\n[[effect]]\nkind = \"piston\"\nmass = 20.0\npressure = 1e4\n[contact]\nkn = {kn}\n[integration]\nmax_pressure = 1e4"
            ),
        )
    };
    let err = Scene::from_toml(&scene(2e5), "jammed.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("jammed.toml") && err.contains("pressure") && err.contains("contact.kn"),
        "{err}"
    );
    let mut w = common::world(&scene(2e7));
    w.run_for(10.0).unwrap();
    assert_finite(&w);
    let o = w.observe();
    let p = &w.state().particles;
    let weight: f64 = p.grains().map(|i| p.mass[i]).sum();
    let (top, bottom) = (o.top_pressure.unwrap(), o.bottom_pressure.unwrap());
    assert!((top / 1e4 - 1.0).abs() < 0.01, "piston carries {top}");
    let expected = 1e4 + (weight + 20.0) / 12.0;
    assert!(
        (bottom / expected - 1.0).abs() < 0.01,
        "bottom wall {bottom}, expected {expected}"
    );
}
