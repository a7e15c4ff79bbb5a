//! Two-disk head-on collision: contact time against the analytic Hertz value, energy
//! conservation without damping, convergence of the restitution coefficient with dt.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

/// Outcome of one collision.
struct Collision {
    contact_time: f64,
    restitution: f64,
    energy_error: f64,
    max_energy_error: f64,
}

/// Two unit disks approaching at relative speed `v` (no gravity, open cell).
fn collide(v: f64, dt: f64, gamma_n: f64) -> Collision {
    let toml = format!(
        r#"
        cell = {{ width = 20.0, height = 20.0 }}
        [grains]
        kind = "list"
        disks = [ {{ x = 8.9, y = 10.0, vx = {h} }}, {{ x = 10.1, y = 10.0, vx = {mh} }} ]
        [contact]
        gamma_n = {gamma_n}
        [integration]
        dt = {dt}
        "#,
        h = v / 2.0,
        mh = -v / 2.0,
    );
    let mut w = common::world(&toml);
    let e0 = common::kinetic_energy(&w);
    let gap = |w: &shearcell_sim::World| {
        let p = &w.state().particles;
        (p.x[1] - p.x[0]) - 1.0
    };
    let (mut t_start, mut t_end) = (None, None);
    let mut prev = (w.time(), gap(&w));
    let mut max_energy_error: f64 = 0.0;
    while t_end.is_none() {
        w.step().unwrap();
        let now = (w.time(), gap(&w));
        // Total energy: kinetic plus the Hertz elastic energy (2/5) K Δ^{5/2}, K = k_n′ √R_eff.
        let elastic = 0.4 * 2.0e5 * 0.5 * (-now.1).max(0.0).powf(2.5);
        max_energy_error =
            max_energy_error.max((common::kinetic_energy(&w) + elastic - e0).abs() / e0);
        // Linear interpolation of the gap's zero crossings: O(dt²) accurate.
        let crossing = prev.0 + (now.0 - prev.0) * prev.1 / (prev.1 - now.1);
        if prev.1 > 0.0 && now.1 <= 0.0 {
            t_start = Some(crossing);
        } else if prev.1 <= 0.0 && now.1 > 0.0 {
            t_end = Some(crossing);
        }
        prev = now;
        // The 0.2 d gap closes at v, and the contact lasts well under a time unit.
        assert!(w.time() < 1.0 + 0.2 / v, "no collision");
    }
    let p = &w.state().particles;
    Collision {
        contact_time: t_end.unwrap() - t_start.unwrap(),
        restitution: (p.vx[1] - p.vx[0]) / v,
        energy_error: (common::kinetic_energy(&w) - e0).abs() / e0,
        max_energy_error,
    }
}

/// Analytic contact time of an undamped Hertz collision:
/// t_c = 2 (Δ_max / v) ∫₀¹ (1 − x^{5/2})^{−1/2} dx, Δ_max = (5 m_eff v² / 4K)^{2/5}, K = k_n′ √R_eff.
fn hertz_contact_time(v: f64) -> f64 {
    let (kn, reff, meff) = (2.0e5, 0.25, 0.5);
    let k = kn * f64::sqrt(reff);
    let overlap_max = (5.0 * meff * v * v / (4.0 * k)).powf(0.4);
    2.0 * overlap_max / v * common::hertz_time_integral()
}

#[test]
fn undamped_contact_time_matches_hertz_and_energy_error_is_second_order() {
    let v = 1.0;
    let tc = hertz_contact_time(v);
    // Sanity: the integral is B(2/5, 1/2)/(5/2) = 1.47164…
    assert!((common::hertz_time_integral() - 1.471_64).abs() < 1e-4);
    let mut errors = Vec::new();
    for divisions in [25.0, 50.0, 100.0, 200.0] {
        let c = collide(v, tc / divisions, 0.0);
        let rel = (c.contact_time - tc).abs() / tc;
        // Within 1% already at 25 steps per contact; the crossing interpolation is O(dt²).
        assert!(
            rel < 1e-2,
            "dt = tc/{divisions}: contact time {} vs {tc}",
            c.contact_time
        );
        errors.push((divisions, rel, c.energy_error, c.max_energy_error));
    }
    // Energy: velocity Verlet is second order. The largest deviation of the total energy
    // (kinetic + Hertz elastic) during the contact falls by 4× per halving of dt (measured:
    // 3.79, 3.84, 3.88 from tc/25 to tc/200); accept 3.5–4.5. The error left after the collision is
    // smaller still (it partly cancels, as for any time-reversible scheme), so bound it by the
    // in-contact error of the same dt.
    for pair in errors.windows(2) {
        let ratio = pair[0].3 / pair[1].3;
        assert!(
            (3.5..=4.5).contains(&ratio),
            "energy error {:.3e} -> {:.3e} (ratio {ratio:.2}) halving dt from tc/{}",
            pair[0].3,
            pair[1].3,
            pair[0].0
        );
        // The contact time converges at second order too.
        let ratio = pair[0].1 / pair[1].1;
        assert!(
            (3.0..=5.0).contains(&ratio),
            "contact-time error ratio {ratio:.2}"
        );
    }
    for (divisions, _, after, during) in &errors {
        assert!(
            after <= during,
            "energy error after the collision {after:.3e} > during {during:.3e} at tc/{divisions}"
        );
    }
}

#[test]
fn restitution_and_contact_time_converge_as_dt_shrinks() {
    let v = 1.0;
    let tc = hertz_contact_time(v);
    let runs: Vec<Collision> = [20.0, 40.0, 80.0, 160.0, 640.0]
        .iter()
        .map(|d| collide(v, tc / d, 50.0))
        .collect();
    let reference = runs.last().unwrap();
    // The paper's damping dissipates: 0 < e < 1.
    assert!(
        reference.restitution > 0.0 && reference.restitution < 1.0,
        "e = {}",
        reference.restitution
    );
    let e_err: Vec<f64> = runs[..4]
        .iter()
        .map(|c| (c.restitution - reference.restitution).abs())
        .collect();
    let t_err: Vec<f64> = runs[..4]
        .iter()
        .map(|c| (c.contact_time - reference.contact_time).abs())
        .collect();
    for k in 0..3 {
        assert!(
            e_err[k + 1] < e_err[k],
            "restitution error not shrinking: {e_err:?}"
        );
        assert!(
            t_err[k + 1] < t_err[k],
            "contact time error not shrinking: {t_err:?}"
        );
    }
    // At 160 steps per contact both are within 0.1% of the finest run.
    assert!(e_err[3] / reference.restitution < 1e-3, "{e_err:?}");
    assert!(t_err[3] / reference.contact_time < 1e-3, "{t_err:?}");
}

/// The restitution's dependence on impact speed (issue 35, item 8). The damping the model uses
/// grows with the overlap as √Δ (F_n = √(Δ R_eff)(k_n′ Δ − m_eff γ_n′ v_n)), so e is *not*
/// independent of the impact speed: scaling the collision onto its own overlap and time leaves a
/// damping number ∝ v^{1/5}, and to first order in the damping 1 − e = c γ_n′ v^{1/5}
/// (Kuwabara & Kono 1987; Brilliantov, Spahn, Hertzsch & Pöschel, Phys. Rev. E 53, 5382 (1996);
/// Schwager & Pöschel, Phys. Rev. E 57, 650 (1998)). Checked on weak damping (1 − e ≈ 5e-4),
/// where the second-order term is that small against the first: over two decades of speed
/// (1 − e) follows v^{1/5} to 0.5% (measured: ×1.5833 and ×1.5854 a decade against 1.5849), and
/// at fixed speed it is linear in γ_n′ to 2%. A speed-independent e would make each ratio 1,
/// a hundred times the tolerance away.
#[test]
fn the_restitution_follows_the_viscoelastic_law_one_fifth_power_of_the_impact_speed() {
    let loss = |v: f64, gamma: f64| {
        let dt = hertz_contact_time(v) / 400.0;
        1.0 - collide(v, dt, gamma).restitution
    };
    let gamma = 2.0;
    let (slow, mid, fast) = (loss(0.01, gamma), loss(0.1, gamma), loss(1.0, gamma));
    assert!(
        slow > 0.0 && fast < 0.05,
        "weak damping: 1 − e = {slow}, {fast}"
    );
    for (a, b, what) in [(slow, mid, "0.01 → 0.1"), (mid, fast, "0.1 → 1")] {
        let ratio = b / a;
        let law = 10f64.powf(0.2);
        eprintln!("{what}: 1 − e grew ×{ratio:.4} (law ×{law:.4}); 1 − e = {a:.5} → {b:.5}");
        assert!(
            (ratio / law - 1.0).abs() < 0.005,
            "{what}: (1 − e) grew ×{ratio:.4}, the law says ×{law:.4}"
        );
    }
    let twice = loss(0.1, 2.0 * gamma);
    assert!(
        (twice / mid / 2.0 - 1.0).abs() < 0.02,
        "1 − e at 2 γ: ×{:.4} of 1 − e at γ",
        twice / mid
    );
}

/// One two-disk collision against LAMMPS (issue 35, item 8): disk 1 (d = 1, m = 1) at the origin
/// moving at `v1x` with spin `w1`, disk 2 (`d2`, `m2`) at rest at (`x2`, `y2`), the paper's
/// stiffnesses, damping γ_n′ = γ_t′ = `gamma`, `steps` steps of `dt`; LAMMPS's final
/// (v_x, v_y, ω) of both.
struct LammpsCase {
    name: &'static str,
    d2: f64,
    m2: f64,
    x2: f64,
    y2: f64,
    v1x: f64,
    w1: f64,
    mu: f64,
    gamma: f64,
    kt_over_kn: f64,
    dt: f64,
    steps: u64,
    lammps: [[f64; 3]; 2],
    /// How far the engine may be from LAMMPS (see the test's doc for where each comes from).
    tolerance: f64,
}

/// From `lmp -in sim/tests/data/lammps-collide.in -var kt k_t -var gn γ -var gt γ -var d2 …
/// -var steps … -var out r.txt` (LAMMPS 7 Jan 2022, Debian's `lammps`: `pair_style
/// gran/hertz/history 2e5 k_t γ γ μ 1`, `fix nve/sphere disc`; k_t = 57142.857142857143, the
/// paper's 2/7 of k_n, except in the last two cases: k_t = k_n and k_n/20). The damped cases at dt = 4e-7, where
/// LAMMPS has converged (from 2e-6 its outcomes move by under 2e-7, from 1e-5 by under 1e-6).
// LAMMPS's outcomes as it printed them (%.17g), not rounded to the nearest f64's shortest form.
#[allow(clippy::excessive_precision)]
const LAMMPS_CASES: [LammpsCase; 6] = [
    LammpsCase {
        name: "unequal head-on, undamped, frictionless",
        d2: 1.4,
        m2: 1.96,
        x2: 1.25,
        y2: 0.0,
        v1x: 1.0,
        w1: 0.0,
        mu: 0.0,
        gamma: 0.0,
        kt_over_kn: 2.0 / 7.0,
        dt: 1e-5,
        steps: 15_000,
        lammps: [
            [-0.32432432425924251, 0.0, 0.0],
            [0.67567567564247188, 0.0, 0.0],
        ],
        tolerance: 1e-9,
    },
    LammpsCase {
        name: "unequal head-on, frictionless",
        d2: 1.4,
        m2: 1.96,
        x2: 1.25,
        y2: 0.0,
        v1x: 1.0,
        w1: 0.0,
        mu: 0.0,
        gamma: 50.0,
        kt_over_kn: 2.0 / 7.0,
        dt: 4e-7,
        steps: 375_000,
        lammps: [
            [-0.30915882176916543, 0.0, 0.0],
            [0.66793817437200431, 0.0, 0.0],
        ],
        tolerance: 3e-5,
    },
    LammpsCase {
        name: "equal, oblique (impact parameter 0.6), μ = 0.5",
        d2: 1.0,
        m2: 1.0,
        x2: 1.0,
        y2: 0.6,
        v1x: 1.0,
        w1: 0.0,
        mu: 0.5,
        gamma: 50.0,
        kt_over_kn: 2.0 / 7.0,
        dt: 4e-7,
        steps: 750_000,
        lammps: [
            [
                0.2589131698054784,
                -0.32936786718936134,
                0.74562691697725547,
            ],
            [
                0.74108683019452004,
                0.32936786718936134,
                0.74562691697725547,
            ],
        ],
        tolerance: 3e-5,
    },
    LammpsCase {
        name: "unequal, oblique, disk 1 spinning at 5, μ = 0.3",
        d2: 1.4,
        m2: 1.96,
        x2: 1.3,
        y2: 0.5,
        v1x: 1.0,
        w1: 5.0,
        mu: 0.3,
        gamma: 50.0,
        kt_over_kn: 2.0 / 7.0,
        dt: 4e-7,
        steps: 875_000,
        lammps: [
            [
                0.075243361093449534,
                -0.82302723121864041,
                3.5770766525500965,
            ],
            [
                0.4718146116870201,
                0.41991185266257947,
                -0.51855807122805986,
            ],
        ],
        tolerance: 3e-5,
    },
    LammpsCase {
        name: "equal, oblique, μ = 0.5, k_t = k_n (the stiffest tangential spring)",
        d2: 1.0,
        m2: 1.0,
        x2: 1.0,
        y2: 0.6,
        v1x: 1.0,
        w1: 0.0,
        mu: 0.5,
        gamma: 50.0,
        kt_over_kn: 1.0,
        dt: 4e-7,
        steps: 750_000,
        lammps: [
            [
                0.28397131920996022,
                -0.36265719003685631,
                0.57623903477146909,
            ],
            [
                0.71602868079001203,
                0.36265719003685631,
                0.57623903477146909,
            ],
        ],
        tolerance: 3e-5,
    },
    LammpsCase {
        name: "equal, oblique, μ = 0.5, k_t = k_n / 20 (a soft tangential spring)",
        d2: 1.0,
        m2: 1.0,
        x2: 1.0,
        y2: 0.6,
        v1x: 1.0,
        w1: 0.0,
        mu: 0.5,
        gamma: 50.0,
        kt_over_kn: 0.05,
        dt: 4e-7,
        steps: 750_000,
        lammps: [
            [
                0.3372227010683585,
                -0.43122955701158405,
                0.23409664451694101,
            ],
            [
                0.66277729893167048,
                0.43122955701158405,
                0.23409664451694101,
            ],
        ],
        tolerance: 1.5e-4,
    },
];

/// Unequal and oblique collisions, with friction and spin, against LAMMPS, which runs the same
/// model independently (issue 35, item 8: the damped restitution had been checked only against
/// the code's own finest run). Undamped, the two agree to 2e-12 (tolerance 1e-9). Damped, both
/// converged in dt (4e-7), they differ by up to 1.9e-5 in a speed or spin of order 1: a
/// difference of model, not of integration. Head-on it is the end of the contact: as the disks
/// separate, LAMMPS lets the damping term pull them together (F_n < 0), while the engine holds
/// F_n ≥ 0 (no cohesion; `contact::law`), so it dissipates 0.07% less (e = 0.977112 against
/// 0.977097; the engine's value moves by under 1e-7 from dt = 1e-5 to 4e-7); with friction the
/// two slip rules add theirs (LAMMPS rescales spring plus damping to μ|F_n|). Largest
/// differences: 1.7e-12 undamped, 9.8e-6 head-on, 1.9e-5, 8.3e-6 and 4.3e-6 oblique (the last
/// at k_t = k_n), and 7.3e-5 with the soft tangential spring k_t = k_n/20, which sticks longest
/// and so lets the slip rules differ longest. Tolerances 1e-9, 3e-5 and, for the soft spring,
/// 1.5e-4: far below what a wrong reduced mass, radius, torque arm or spring would give (1e-2
/// and more).
/// Noticed: in the frictional oblique case the engine at dt = 1e-5 is 6.4e-5 from its own
/// converged outcome where LAMMPS is within 1e-6 of its own, so its stick–slip step has the
/// larger dt error.
#[test]
fn unequal_and_oblique_collisions_agree_with_lammps() {
    for case in &LAMMPS_CASES {
        let friction = if case.mu > 0.0 {
            format!(
                "[[effect]]\nkind = \"friction\"\ncoefficient = {}\n[[effect]]\nkind = \"rotation\"",
                case.mu
            )
        } else {
            String::new()
        };
        let toml = format!(
            r#"
            cell = {{ width = 20.0, height = 20.0 }}
            [grains]
            kind = "list"
            disks = [ {{ x = 8.0, y = 10.0, vx = {}, omega = {} }},
                      {{ x = {}, y = {}, diameter = {}, mass = {} }} ]
            {friction}
            [contact]
            gamma_n = {gamma}
            gamma_t = {gamma}
            kt_over_kn = {kt}
            [integration]
            dt = {dt}
            "#,
            case.v1x,
            case.w1,
            8.0 + case.x2,
            10.0 + case.y2,
            case.d2,
            case.m2,
            gamma = case.gamma,
            kt = case.kt_over_kn,
            dt = case.dt
        );
        let mut w = common::world(&toml);
        w.run_steps(case.steps).unwrap();
        let p = &w.state().particles;
        let tolerance = case.tolerance;
        for (k, lammps) in case.lammps.iter().enumerate() {
            let omega = p.omega.get(k).copied().unwrap_or(0.0);
            let ours = [p.vx[k], p.vy[k], omega];
            for (what, (a, b)) in ["v_x", "v_y", "ω"].iter().zip(ours.iter().zip(lammps)) {
                assert!(
                    (a - b).abs() < tolerance,
                    "{}: disk {}'s {what} = {a}, LAMMPS {b}",
                    case.name,
                    k + 1
                );
            }
        }
    }
}
