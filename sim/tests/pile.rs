//! A settled pile under gravity: the mean force per length on the bottom wall equals the weight
//! per length; with a piston, P + M g / L_x is added.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::World;

/// Settle with velocity damping until the kinetic energy per grain is 1e-12 m g d: the residual
/// dynamic forces are then ~√(1e-12)·γ ≈ 1e-5 of the weight per grain, far below 1%.
fn settle(w: &mut World) {
    let r = w.relax(1e-12, 1.0, 400.0).unwrap();
    assert!(
        r.converged,
        "pile did not settle: KE/grain = {:.3e}",
        r.kinetic_energy_per_grain
    );
}

#[test]
fn bottom_wall_carries_the_weight_of_the_pile() {
    let toml = common::pile_toml(
        60,
        12.0,
        30.0,
        0.5,
        "[[effect]]\nkind = \"damping\"\nrate = 2.0",
    );
    let mut w = common::world(&toml);
    settle(&mut w);
    let weight_per_length = 120.0 / 12.0;
    let o = w.observe();
    let bottom = o.bottom_pressure.unwrap();
    // In static equilibrium the wall balances the weight exactly; 1% is the tolerance.
    assert!(
        (bottom - weight_per_length).abs() / weight_per_length < 0.01,
        "bottom {bottom} vs weight {weight_per_length}"
    );
}

#[test]
fn piston_pressure_and_weight_add_to_the_bottom_load() {
    let (mass, pressure) = (5.0, 2.0);
    let extra = format!(
        "[[effect]]\nkind = \"damping\"\nrate = 2.0\n[[effect]]\nkind = \"piston\"\nmass = {mass}\npressure = {pressure}"
    );
    let mut w = common::world(&common::pile_toml(60, 12.0, 30.0, 0.5, &extra));
    settle(&mut w);
    let o = w.observe();
    let expect_bottom = 120.0 / 12.0 + pressure + mass / 12.0;
    let expect_top = pressure + mass / 12.0;
    let bottom = o.bottom_pressure.unwrap();
    let top = o.top_pressure.unwrap();
    assert!(
        (bottom - expect_bottom).abs() / expect_bottom < 0.01,
        "bottom {bottom} vs {expect_bottom}"
    );
    assert!(
        (top - expect_top).abs() / expect_top < 0.01,
        "top {top} vs {expect_top}"
    );
    // The packing fraction of a settled frictional bidisperse pack lies in the random loose to
    // random close range of 2D disks.
    assert!(
        (0.70..0.86).contains(&o.packing_fraction),
        "Φ = {}",
        o.packing_fraction
    );
}
