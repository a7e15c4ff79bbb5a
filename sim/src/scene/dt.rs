//! The scene's timestep: the largest expected contact force, what it would do to the disks, and
//! the dt chosen from it (the formulas are in [`crate::timestep`]).

use super::limits;
use super::plan::GrainPlan;
use super::spec::SceneSpec;
use super::validate::InitialOverlap;
use crate::check::Checker;
use crate::contact::ContactLaw;
use crate::effects::{EffectSpec, Plan};
use crate::error::Result;
use crate::state::BodyMotion;
use crate::timestep::{self, PairKind, TimestepInfo};
use crate::toml_input::number;

/// Largest impact overlap accepted, as a fraction of the smaller radius.
pub const MAX_IMPACT_OVERLAP: f64 = 0.2;
/// Largest overlap under the static load estimate, as a fraction of the smaller radius: the
/// engine stops a run there (`SimError::ExcessiveOverlap`), so a scene whose estimate (three
/// times the mean force per disk, an upper bound) reaches it is refused before it runs.
pub const MAX_STATIC_OVERLAP: f64 = 0.5;

/// The scene's timestep (explicit or the default fraction of the collision time at the largest
/// expected force), after refusing what the Hertz model or the engine cannot hold: impacts
/// overlapping beyond [`MAX_IMPACT_OVERLAP`], a static load beyond [`MAX_STATIC_OVERLAP`], a dt
/// finer than [`limits::MIN_DT_FRACTION`] of the collision time or beyond the stable bound.
pub(crate) fn choose(
    c: &Checker<'_>,
    spec: &SceneSpec,
    plan: &Plan,
    law: &ContactLaw,
    grains: &[GrainPlan],
    pairs: &[PairKind],
    initial_overlap: InitialOverlap,
) -> Result<TimestepInfo> {
    let integ = &spec.integration;
    let g = plan.set.gravity.map_or(0.0, |[gx, gy]| gx.hypot(gy));
    let top_motion = plan.top.map(|t| t.motion);
    let piston = match top_motion {
        Some(BodyMotion::Piston { mass, pressure }) => Some((mass, pressure)),
        _ => None,
    };
    let pressure = integ
        .max_pressure
        .unwrap_or(0.0)
        .max(piston.map_or(0.0, |p| p.1));
    let weight: f64 =
        grains.iter().map(|gp| gp.mass).sum::<f64>() * g + piston.map_or(0.0, |p| p.0) * g;
    let d_max = grains
        .iter()
        .map(|gp| 2.0 * gp.placed.radius)
        .fold(0.0, f64::max);
    let m_max = grains.iter().map(|gp| gp.mass).fold(0.0, f64::max);
    let static_force = timestep::static_force(d_max, pressure, weight, spec.cell.width, m_max * g);
    let wall_speed = plan.shear.iter().map(|s| s.1.abs()).fold(0.0, f64::max)
        + match top_motion {
            Some(BodyMotion::Stage { speed, .. }) => speed,
            _ => 0.0,
        };
    let mut speeds: Vec<f64> = grains
        .iter()
        .map(|gp| gp.velocity[0].hypot(gp.velocity[1]) + (gp.velocity[2] * gp.placed.radius).abs())
        .collect();
    speeds.sort_by(|a, b| b.total_cmp(a));
    let fastest = speeds.first().copied().unwrap_or(0.0);
    let second = speeds.get(1).copied().unwrap_or(0.0);
    // The worst head-on approach: the two fastest grains, or the fastest against a moving wall.
    let launch_speed = |p: &PairKind| {
        if p.with_wall {
            fastest + wall_speed
        } else {
            fastest + second
        }
    };
    for p in pairs {
        let v = launch_speed(p);
        let o = timestep::impact_overlap(law, p, v);
        if !limits::at_most(o, MAX_IMPACT_OVERLAP * p.r_min) {
            return Err(c.err(
                "grains",
                format!(
                    "an impact at relative speed {v:.4} would overlap disks by {o:.4} d, more than {:.0}% of \
                     the smaller radius {:.4}: the Hertz model does not hold there; lower the speeds or stiffen contact.kn",
                    100.0 * MAX_IMPACT_OVERLAP,
                    p.r_min
                ),
            ));
        }
    }
    let fall = (2.0 * g * spec.cell.height).sqrt();
    let impact = pairs
        .iter()
        .map(|p| timestep::impact_force(law, p, launch_speed(p) + fall))
        .fold(0.0, f64::max);
    // The largest force of an initial overlap, and a floor (an overlap of 1e-4 of the radius) so
    // that a scene at rest without gravity still gets a finite timestep.
    let floor = timestep::floor_force(law, pairs);
    let initial = (law.kn * initial_overlap.force_over_kn).max(floor);
    let max_force = integ
        .max_expected_force
        .unwrap_or(static_force.max(impact).max(initial));
    // A static load that would squash disks beyond what the engine runs with (a huge pressure,
    // gravity or mass) is refused, not integrated.
    // (The free-fall impact in F_max is an upper bound of a transient; impacts are checked above.)
    let load = integ.max_expected_force.unwrap_or(static_force);
    for p in pairs {
        let o = timestep::overlap_at_force(law, p, load);
        if !limits::at_most(o, MAX_STATIC_OVERLAP * p.r_min) {
            // Name what makes the load: the pressure (piston or max_pressure) or the weight.
            let effect_at = |is: fn(&EffectSpec) -> bool| spec.effects.iter().position(is);
            let field = if integ.max_expected_force.is_some() {
                "integration.max_expected_force".to_string()
            } else if pressure * spec.cell.width >= weight {
                match (piston, effect_at(|e| matches!(e, EffectSpec::Piston(_)))) {
                    (Some((_, p)), Some(k)) if p >= integ.max_pressure.unwrap_or(0.0) => {
                        format!("effect[{k}].pressure")
                    }
                    _ => "integration.max_pressure".to_string(),
                }
            } else {
                effect_at(|e| matches!(e, EffectSpec::Gravity(_)))
                    .map_or("grains".to_string(), |k| format!("effect[{k}].accel"))
            };
            return Err(c.err(
                field,
                format!(
                    "the largest static contact force F = {load:.4e} m g (from the pressure {pressure:.4e} m g/d and the weight \
                     {weight:.4e} m g) would overlap disks by {o:.4e} d, more than {:.0}% of the smaller radius \
                     {:.4}, where the Hertz model no longer holds and the engine stops; lower the pressure, gravity or masses, or stiffen contact.kn",
                    100.0 * MAX_STATIC_OVERLAP,
                    p.r_min
                ),
            ));
        }
    }
    let info = timestep::choose(
        law,
        pairs,
        max_force,
        plan.set.rotation,
        integ.dt,
        integ.dt_fraction,
    );
    if !limits::at_most(limits::MIN_DT_FRACTION * info.collision_time, info.dt) {
        return Err(c.err(
            "integration.dt",
            format!(
                "dt = {:e} is below {:e} of the collision time {:.4e}: a collision would take more than {:.0} steps",
                info.dt,
                limits::MIN_DT_FRACTION,
                info.collision_time,
                1.0 / limits::MIN_DT_FRACTION
            ),
        ));
    }
    if !limits::at_most(info.dt, info.stable_dt) {
        let field = if integ.dt.is_some() {
            "integration.dt"
        } else {
            "integration.dt_fraction"
        };
        return Err(c.err(
            field,
            format!(
                "dt = {:.4e} exceeds the stable bound {:.4e} = (2/ω)(√(1+ζ²) − ζ) of the stiffest contact at the largest \
                 expected force F = {:.4e} m g (collision time {:.4e}); use dt ≤ {:.4e}, or omit dt for the default \
                 {:.4e} (1/50 of the collision time)",
                info.dt,
                info.stable_dt,
                info.max_force,
                info.collision_time,
                info.stable_dt,
                info.collision_time / 50.0
            ),
        ));
    }
    check_against_dt(c, spec, grains, info.dt)?;
    Ok(info)
}

/// What the chosen dt cannot hold, though each value is valid alone: a velocity damping that
/// removes more than the whole velocity in one explicit step (rate · dt > 1), and a piston so
/// light that its contacts ring faster than the grains' that dt resolves (below 1/100 of the
/// lightest grain's mass: the contact frequency goes as 1/√m, and dt = t_c/50 leaves a factor
/// of about 30 in frequency to the stable bound).
fn check_against_dt(
    c: &Checker<'_>,
    spec: &SceneSpec,
    grains: &[GrainPlan],
    dt: f64,
) -> Result<()> {
    let lightest = grains
        .iter()
        .map(|gp| gp.mass)
        .fold(f64::INFINITY, f64::min);
    for (k, e) in spec.effects.iter().enumerate() {
        match e {
            EffectSpec::Damping(d) => {
                let rate = d.rate.max(d.angular_rate());
                if !limits::at_most(rate * dt, 1.0) {
                    let field = if d.rate >= rate {
                        "rate"
                    } else {
                        "angular_rate"
                    };
                    return Err(c.err(
                        format!("effect[{k}].{field}"),
                        format!(
                            "{} √(g/d) at dt = {dt:.4e} removes {:.3e} of a velocity in one step; the explicit step \
                             holds rate · dt ≤ 1: expected at most {:.4e}",
                            number(rate),
                            rate * dt,
                            1.0 / dt
                        ),
                    ));
                }
            }
            EffectSpec::Piston(p)
                if lightest.is_finite() && !limits::at_most(0.01 * lightest, p.mass) =>
            {
                return Err(c.err(
                    format!("effect[{k}].mass"),
                    format!(
                        "{} m: a piston under 1/100 of the lightest grain's mass ({}) rings faster than \
                         the step resolves; expected at least {}",
                        number(p.mass),
                        number(lightest),
                        number(0.01 * lightest)
                    ),
                ));
            }
            _ => {}
        }
    }
    Ok(())
}
