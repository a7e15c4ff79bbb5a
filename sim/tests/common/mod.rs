//! Helpers shared by the physics tests.
#![allow(dead_code)]

use shearcell_sim::{Scene, World};

/// Build a world from scene text; panics with the engine's message on an invalid scene.
pub fn world(toml: &str) -> World {
    let scene = Scene::from_toml(toml, "<test>").unwrap_or_else(|e| panic!("{e}"));
    World::new(&scene).unwrap_or_else(|e| panic!("{e}"))
}

/// Total kinetic energy of the grains, translational plus rotational.
pub fn kinetic_energy(w: &World) -> f64 {
    w.observe().kinetic_energy
}

/// ∫₀¹ (1 − x^{5/2})^{−1/2} dx, the Hertz contact-time integral, by Simpson's rule after the
/// substitution x = 1 − s² that removes the end-point singularity.
pub fn hertz_time_integral() -> f64 {
    let f = |s: f64| {
        if s == 0.0 {
            2.0 / 2.5_f64.sqrt()
        } else {
            2.0 * s / (1.0 - (1.0 - s * s).powf(2.5)).sqrt()
        }
    };
    let n = 20_000;
    let h = 1.0 / n as f64;
    let mut sum = f(0.0) + f(1.0);
    for k in 1..n {
        sum += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    sum * h / 3.0
}

/// A random bidisperse pile in a periodic cell of width `width`: `per_species` disks of each
/// size, bottom wall, gravity, friction μ, rotation, and `extra` effects (TOML) appended.
pub fn pile_toml(per_species: usize, width: f64, height: f64, mu: f64, extra: &str) -> String {
    format!(
        r#"
        seed = 7
        cell = {{ width = {width}, height = {height} }}
        [grains]
        kind = "random"
        species = [ {{ diameter = 1.0, count = {per_species} }}, {{ diameter = 1.4, count = {per_species} }} ]
        [[effect]]
        kind = "gravity"
        accel = 1.0
        [[effect]]
        kind = "friction"
        coefficient = {mu}
        [[effect]]
        kind = "rotation"
        [[effect]]
        kind = "periodic_x"
        [[effect]]
        kind = "bottom_wall"
        {extra}
        "#
    )
}

/// Positions of all grains, for bit-level comparisons.
pub fn positions(w: &World) -> Vec<(f64, f64)> {
    let p = &w.state().particles;
    p.grains().map(|i| (p.x[i], p.y[i])).collect()
}

/// The grains' linear momentum Σ m v, and Σ m |v| (the scale its round-off is judged on).
pub fn momentum(w: &World) -> (f64, f64, f64) {
    let p = &w.state().particles;
    let (mut px, mut py, mut scale) = (0.0, 0.0, 0.0);
    for i in p.grains() {
        px += p.mass[i] * p.vx[i];
        py += p.mass[i] * p.vy[i];
        scale += p.mass[i] * p.vx[i].hypot(p.vy[i]);
    }
    (px, py, scale)
}

/// Every disk's position, velocity and spin, bit for bit, the walls' loads and dt.
pub fn exact_state(w: &World) -> Vec<u64> {
    let p = &w.state().particles;
    let mut bits: Vec<u64> = [&p.x, &p.y, &p.vx, &p.vy, &p.omega]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect();
    bits.extend(w.state().bodies.iter().map(|b| b.contact_fy.to_bits()));
    bits.push(w.dt().to_bits());
    bits
}
