//! Friction: a disk on an incline of glued particles sticks when tan θ < μ and slides with
//! a = g (sin θ − μ cos θ) when tan θ > μ; a spinning disk dropped on a frictional floor ends
//! rolling at v = ω₀R/3, the speed set by the disc's inertia ½ m R².

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

/// A unit disk resting on a floor of glued unit disks spaced 0.1 apart (a nearly flat surface:
/// bumps of 0.0025 d), in a periodic cell tilted by `tilt_deg`.
fn incline(tilt_deg: f64, mu: f64, rotation: bool, omega: f64, y: f64) -> shearcell_sim::World {
    floor(30.0, tilt_deg, mu, rotation, omega, y, 0.1)
}

/// As [`incline`], in a periodic cell `width` wide, with the floor's spacing given.
fn floor(
    width: f64,
    tilt_deg: f64,
    mu: f64,
    rotation: bool,
    omega: f64,
    y: f64,
    spacing: f64,
) -> shearcell_sim::World {
    common::world(&format!(
        r#"
        cell = {{ width = {width}, height = 10.0 }}
        [grains]
        kind = "list"
        disks = [ {{ x = {x}, y = {y}, omega = {omega} }} ]
        [[effect]]
        kind = "gravity"
        accel = 1.0
        tilt_deg = {tilt_deg}
        [[effect]]
        kind = "friction"
        coefficient = {mu}
        {rotation}
        [[effect]]
        kind = "periodic_x"
        [[effect]]
        kind = "bottom_wall"
        row = {{ diameter_min = 1.0, diameter_max = 1.0, spacing = {spacing} }}
        "#,
        x = width / 2.0,
        rotation = if rotation {
            "[[effect]]\nkind = \"rotation\""
        } else {
            ""
        },
    ))
}

/// Distance travelled along the incline (unwrapped across the period), sampled every 0.05 time
/// units (the disk moves far less than half the period between samples).
fn travel(w: &mut shearcell_sim::World, duration: f64) -> Vec<(f64, f64)> {
    let width = w.config().width;
    let mut out = Vec::new();
    let mut x_prev = w.state().particles.x[0];
    let mut s = 0.0;
    let every = (0.05 / w.dt()).round() as u64;
    let steps = (duration / w.dt()).round() as u64;
    let mut done = 0;
    while done < steps {
        let chunk = every.min(steps - done);
        w.run_steps(chunk).unwrap();
        done += chunk;
        let x = w.state().particles.x[0];
        let mut dx = x - x_prev;
        dx -= width * (dx / width).round();
        s += dx;
        x_prev = x;
        out.push((w.time(), s));
    }
    out
}

#[test]
fn disk_on_an_incline_sticks_below_the_friction_angle() {
    // μ = 0.5 is a friction angle of 26.6°; at 20° the floor's bumps tilt the contact by at most
    // asin(0.05) = 2.9°, still well inside the cone. The only motion is the tangential spring's
    // elastic deflection, F_t / k_t ≈ 0.34 / (5.7e4 · √(Δ R_eff)) ≈ 1e-3 d, then nothing.
    // While the disk lands it rings on its contact (damping ratio ≈ 0.005, decay time ≈ 4), and
    // at the troughs of the normal force the contact slips a little. Once the ringing has died
    // the contact holds: no motion at all between t = 20 and t = 25.
    let mut w = incline(20.0, 0.5, false, 0.0, 1.0);
    let path = travel(&mut w, 25.0);
    let s_end = path.last().unwrap().1;
    let s_settled = path.iter().find(|(t, _)| *t >= 20.0).unwrap().1;
    assert!(s_settled.abs() < 0.05, "slipped {s_settled} while landing");
    assert!(
        (s_end - s_settled).abs() < 1e-5,
        "creeping: {s_settled} -> {s_end}"
    );
}

#[test]
fn disk_on_an_incline_slides_above_the_friction_angle_at_the_coulomb_rate() {
    // At 33° > 26.6°, a non-rotating disk (a block) slides with a = g(sin θ − μ cos θ).
    let theta = 33.0_f64.to_radians();
    let expect = theta.sin() - 0.5 * theta.cos();
    let mut w = incline(33.0, 0.5, false, 0.0, 1.0);
    let path = travel(&mut w, 6.0);
    // Fit s = s0 + v0 t + a t²/2 by least squares over t ∈ [1, 6] (after the landing transient).
    let pts: Vec<(f64, f64)> = path.into_iter().filter(|(t, _)| *t >= 1.0).collect();
    let a = quadratic_coefficient(&pts) * 2.0;
    // The floor's bumps (±2.9° on the normal) modulate the friction force; averaged over many
    // bumps the acceleration is within 5% of the flat-incline value.
    assert!(
        (a - expect).abs() / expect < 0.05,
        "a = {a}, expected {expect}"
    );
}

/// Least-squares coefficient c2 of s ≈ c0 + c1 t + c2 t².
fn quadratic_coefficient(pts: &[(f64, f64)]) -> f64 {
    // Normal equations of the 3×3 system, solved by Cramer's rule.
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for &(t, s) in pts {
        let b = [1.0, t, t * t];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += b[i] * b[j];
            }
            r[i] += b[i] * s;
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let mut m2 = m;
    for i in 0..3 {
        m2[i][2] = r[i];
    }
    det(&m2) / det(&m)
}

#[test]
fn spinning_disk_dropped_on_a_floor_ends_rolling_at_a_third_of_its_rim_speed() {
    // Angular momentum about the contact point is conserved (friction acts there, gravity and
    // the normal force pass through it): I ω₀ = I ω − m R v with ω = −v/R at rolling, so
    // v = −ω₀ R I/(I + m R²) = −ω₀ R / 3 for a disc (I = ½ m R²).
    let omega0 = 6.0;
    let r = 0.5;
    // Dropped from 0.02 d above the floor; the floor's spacing 0.02 d makes bumps 1e-4 d high.
    let mut w = floor(30.0, 0.0, 0.5, true, omega0, 1.02, 0.02);
    w.run_for(6.0).unwrap();
    // Average over t ∈ [6, 10]: the disk still hops a little on the bumps.
    let (mut v, mut rim, mut n) = (0.0, 0.0, 0.0);
    for _ in 0..40 {
        w.run_for(0.1).unwrap();
        let p = &w.state().particles;
        v += p.vx[0];
        rim += p.omega[0] * r;
        n += 1.0;
    }
    let (v, rim) = (v / n, rim / n);
    let expect = -omega0 * r / 3.0;
    // Normal damping at each bump costs a little rolling energy: measured 0.4% over the ~8 d
    // rolled; accept 1.5%.
    assert!(
        (v - expect).abs() / expect.abs() < 0.015,
        "v = {v}, expected {expect}"
    );
    // And it rolls without slipping: v = −ω R to 1%.
    assert!((v + rim).abs() / v.abs() < 0.01, "v = {v}, ωR = {rim}");
}

/// Slow frictional creep over 10⁶ steps (issue 35, item 8; the tests above run 10⁴–10⁵): a
/// block (no rotation) on a nearly flat floor (bumps of 1e-4 d, tilting the normal by ±0.57°),
/// in a cell 6 d wide so that a million steps stay cheap.
/// - Below the friction angle (20° against 26.6°) the contact holds for the million steps: after
///   landing, no creep, though the spring carries m g sin θ the whole time. A spring that leaked,
///   or whose rotation shortened it (LAMMPS's projection does, by cos θ per step), would creep.
///   Measured: 2e-10 d between t = 20 and t = 263; accepted 1e-6.
/// - Just above (28°) it slides at a = g (sin θ − μ cos θ) = 0.028, a sixth of the slide at 33°,
///   for the whole million steps, about 900 d: the fitted acceleration is within 5% of Coulomb's
///   in each half of the run (measured 1.2% below in the first, 3.5% in the second: the bumps,
///   met faster as the block speeds up, tilt its normal force, as they do at 33°).
#[test]
fn a_block_neither_creeps_below_the_friction_angle_nor_strays_from_coulomb_above_it_over_a_million_steps(
) {
    let steps = 1_000_000u64;
    let probe = |tilt_deg: f64| {
        let mut w = floor(6.0, tilt_deg, 0.5, false, 0.0, 1.0, 0.02);
        let t_end = steps as f64 * w.dt();
        let path = travel(&mut w, t_end);
        assert!(w.state().step >= steps, "{} steps", w.state().step);
        (path, t_end)
    };
    let at = |path: &[(f64, f64)], t: f64| path.iter().find(|(ti, _)| *ti >= t).unwrap().1;

    let (stuck, _) = probe(20.0);
    let (settled, end) = (at(&stuck, 20.0), stuck.last().unwrap().1);
    eprintln!("stuck: s(20) = {settled:.3e}, then {:.3e}", end - settled);
    assert!(settled.abs() < 0.05, "slipped {settled} while landing");
    assert!((end - settled).abs() < 1e-6, "creeping: {settled} -> {end}");

    let theta = 28.0_f64.to_radians();
    let coulomb = theta.sin() - 0.5 * theta.cos();
    let (slid, t_end) = probe(28.0);
    let half = |from: f64, to: f64| {
        let pts: Vec<(f64, f64)> = slid
            .iter()
            .copied()
            .filter(|(t, _)| *t >= from && *t < to)
            .collect();
        quadratic_coefficient(&pts) * 2.0
    };
    let (first, second) = (half(1.0, t_end / 2.0), half(t_end / 2.0, t_end));
    eprintln!("slid: a = {first:.5} then {second:.5}, Coulomb {coulomb:.5}");
    for a in [first, second] {
        assert!(
            (a - coulomb).abs() / coulomb < 0.05,
            "a = {a}, Coulomb {coulomb}"
        );
    }
}
