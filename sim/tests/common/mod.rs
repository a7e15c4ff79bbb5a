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
