//! Many contacts at scale (issue 35, item 8; the other tests hold at most a few hundred disks):
//! a triangular crystal of 19 500 disks in which every nearest-neighbour pair overlaps, 57 941
//! contacts, checked against a reference written here from the contact law alone (an x-sorted
//! sweep over the pairs, not the engine's cell grid), then released and stepped with the whole
//! model.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use rand::{Rng, SeedableRng};
use shearcell_sim::World;

const COLS: usize = 150;
const ROWS: usize = 130;
/// Nearest-neighbour bonds of a triangular patch, rows offset by half a spacing: COLS − 1 in
/// each row and 2 COLS − 1 between adjacent rows.
const BONDS: usize = ROWS * (COLS - 1) + (ROWS - 1) * (2 * COLS - 1);
/// The paper's k_n′ (the scene leaves the default).
const KN: f64 = 2e5;

/// The crystal: spacing 1 − 0.0025 (overlap 0.0025 d), every position jittered by up to
/// ±0.0004 and every diameter drawn in [0.9995, 1.0005], so that nearest neighbours overlap by
/// 0.0009–0.0041 d (under the 1% of the radius a scene may start with) and no two contacts are
/// alike; second neighbours, 1.73 d apart, never touch. `effects` are appended (TOML).
fn crystal(effects: &str) -> String {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
    let a = 1.0 - 0.0025;
    let mut disks = Vec::with_capacity(ROWS * COLS);
    for row in 0..ROWS {
        for col in 0..COLS {
            let x = 20.0 + a * (col as f64 + 0.5 * (row % 2) as f64);
            let y = 20.0 + a * 3f64.sqrt() / 2.0 * row as f64;
            disks.push(format!(
                "{{ x = {}, y = {}, diameter = {} }}",
                x + rng.gen_range(-4e-4..4e-4),
                y + rng.gen_range(-4e-4..4e-4),
                rng.gen_range(0.9995..1.0005)
            ));
        }
    }
    format!(
        "cell = {{ width = 200.0, height = 160.0 }}\n[grains]\nkind = \"list\"\ndisks = [ {} ]\n{effects}",
        disks.join(",\n")
    )
}

/// Every overlapping pair (i < j) and its overlap, by a sweep along x: the reference the
/// engine's neighbour grid is checked against.
fn overlapping_pairs(w: &World) -> Vec<(usize, usize, f64)> {
    let p = &w.state().particles;
    let mut order: Vec<usize> = p.grains().collect();
    order.sort_by(|&a, &b| p.x[a].total_cmp(&p.x[b]));
    let reach = 2.0 * p.radius.iter().copied().fold(0.0, f64::max);
    let mut pairs = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if p.x[j] - p.x[i] > reach {
                break;
            }
            let overlap = p.radius[i] + p.radius[j] - (p.x[j] - p.x[i]).hypot(p.y[j] - p.y[i]);
            if overlap > 0.0 {
                pairs.push((i.min(j), i.max(j), overlap));
            }
        }
    }
    pairs
}

/// The elastic energy stored in the contacts, Σ (2/5) k_n′ √R_eff Δ^{5/2} (the integral of
/// F_n = k_n′ √(R_eff Δ) Δ).
fn elastic_energy(w: &World) -> f64 {
    let p = &w.state().particles;
    overlapping_pairs(w)
        .iter()
        .map(|&(i, j, d)| {
            let reff = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
            0.4 * KN * reff.sqrt() * d.powf(2.5)
        })
        .sum()
}

/// The crystal's forces at rest are the Hertz law summed over the reference's pairs: every
/// contact is found (57 941, the bond count) and every disk's force agrees to 1e-10 of a typical
/// contact force (about 12; the sums of six terms differ by round-off, ~1e-15 of it), and the
/// forces sum to zero. At rest, with fresh springs, friction and damping add nothing, so the
/// whole model is on.
#[test]
fn every_contact_of_a_large_crystal_is_found_with_its_hertz_force() {
    let mut w = common::world(&crystal(
        "[[effect]]\nkind = \"friction\"\ncoefficient = 0.5\n[[effect]]\nkind = \"rotation\"",
    ));
    let pairs = overlapping_pairs(&w);
    assert_eq!(
        pairs.len(),
        BONDS,
        "the reference must see the crystal's bonds"
    );
    assert_eq!(w.observe().contacts, BONDS, "contacts the engine counts");

    let p = &w.state().particles;
    let n = p.n_grains;
    let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
    for &(i, j, d) in &pairs {
        let (ri, rj) = (p.radius[i], p.radius[j]);
        let reff = ri * rj / (ri + rj);
        let f = KN * (d * reff).sqrt() * d;
        let dist = ri + rj - d;
        let (ux, uy) = ((p.x[i] - p.x[j]) / dist, (p.y[i] - p.y[j]) / dist);
        fx[i] += f * ux;
        fy[i] += f * uy;
        fx[j] -= f * ux;
        fy[j] -= f * uy;
    }
    let typical = KN * (0.0025f64 * 0.25).sqrt() * 0.0025;
    let worst = p
        .grains()
        .map(|i| (p.fx[i] - fx[i]).hypot(p.fy[i] - fy[i]))
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-10 * typical,
        "largest force difference {worst:.3e} against a contact force of {typical:.3}"
    );
    let (sx, sy): (f64, f64) = p
        .grains()
        .fold((0.0, 0.0), |(a, b), i| (a + p.fx[i], b + p.fy[i]));
    assert!(
        sx.abs() < 1e-9 * typical && sy.abs() < 1e-9 * typical,
        "Σ F = ({sx:.3e}, {sy:.3e})"
    );
    assert!(p.torque.iter().all(|t| *t == 0.0), "torques at rest");
    // Stepped once, the springs start: still every contact.
    w.step().unwrap();
    assert_eq!(w.observe().contacts, BONDS);
}

/// Released, the crystal unloads from its edges inward (a stress wave at about 100 d per time
/// unit, so by t = 0.92 most contacts have opened): over 2 000 steps with friction, rotation and damping, the engine's contacts stay the
/// reference's pairs as they open (its neighbour list rebuilt by the skin as the disks move),
/// Σ m v stays zero to round-off (1e-12 of Σ m |v|), and two workers step it bit for bit as one.
#[test]
fn a_released_crystal_keeps_its_contacts_momentum_and_bits_on_one_and_two_threads() {
    let full =
        "[[effect]]\nkind = \"friction\"\ncoefficient = 0.5\n[[effect]]\nkind = \"rotation\"";
    // The checks on one worker; two are held to its bits.
    let run = |threads: usize| {
        let mut w = common::world(&crystal(&format!(
            "{full}\n[integration]\nthreads = {threads}"
        )));
        for _ in 0..4 {
            w.run_steps(500).unwrap();
            if threads > 1 {
                continue;
            }
            let reference = overlapping_pairs(&w).len();
            assert_eq!(w.observe().contacts, reference, "t = {}", w.time());
            let (px, py, scale) = common::momentum(&w);
            assert!(
                px.abs() < 1e-12 * scale && py.abs() < 1e-12 * scale,
                "t = {}: Σ m v = ({px:.3e}, {py:.3e}) against Σ m|v| = {scale:.3e}",
                w.time()
            );
        }
        let opened = BONDS - w.observe().contacts;
        assert!(
            opened > 1000,
            "the crystal must unload: {opened} contacts opened"
        );
        assert!(w.neighbor_builds() > 1, "the list must have been rebuilt");
        common::exact_state(&w)
    };
    let one = run(1);
    assert!(one == run(2), "two workers differ from one at scale");
}

/// The released crystal without friction or damping conserves kinetic plus elastic energy: as it
/// unloads (by t = 0.92 nearly all its elastic energy has turned into motion), velocity Verlet's
/// error stays bounded and second order in dt. At the scene's own dt (4.6e-4) the largest error
/// over the run is 2.7e-5 of E₀, at dt/2 6.8e-6 (measured); a drift or a contact force wrong at
/// scale would not fall fourfold with dt.
#[test]
fn a_released_undamped_crystal_conserves_its_energy_at_second_order() {
    let error = |halvings: u32| {
        let mut w = common::world(&crystal("[contact]\ngamma_n = 0.0\ngamma_t = 0.0"));
        let dt = w.dt() / f64::from(1 << halvings);
        w = common::world(&crystal(&format!(
            "[contact]\ngamma_n = 0.0\ngamma_t = 0.0\n[integration]\ndt = {dt}"
        )));
        let e0 = elastic_energy(&w);
        let mut worst: f64 = 0.0;
        for _ in 0..4 {
            w.run_steps(500 << halvings).unwrap();
            let e = common::kinetic_energy(&w) + elastic_energy(&w);
            worst = worst.max((e - e0).abs() / e0);
        }
        let kinetic = common::kinetic_energy(&w);
        eprintln!(
            "dt {dt:.3e}, t = {:.3}: energy error {worst:.3e}; kinetic energy at the end {:.3}% of E₀",
            w.time(),
            100.0 * kinetic / e0
        );
        assert!(
            kinetic > 0.5 * e0,
            "the crystal must unload: E_kin = {kinetic}"
        );
        worst
    };
    let (coarse, fine) = (error(0), error(1));
    assert!(coarse < 1e-4, "energy error {coarse:.3e}");
    assert!(
        fine < coarse / 3.0,
        "not second order: {coarse:.3e} → {fine:.3e}"
    );
}
