//! Building a scene: the checks of [`super::validate`] and of each effect, run once and in
//! order, then the walls, the grains and the initial state they describe.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::dt;
use super::pairs::pair_kinds;
use super::placement::{horizontal_row, random_sequential_addition, vertical_column, Placed};
use super::plan::{wall_disks, GrainPlan, WallPlan};
use super::spec::{RowSpec, SceneSpec};
use super::validate::{self, CheckedGrains};
use super::Scene;
use crate::check::Checker;
use crate::config::EngineConfig;
use crate::contact::ContactLaw;
use crate::effects::{rotation, Plan, TopWall, WallSide};
use crate::error::Result;
use crate::state::{Body, BodyHandle, BodyMotion, Particles, State, WallRole};
use crate::timestep::LoadTimestep;
use crate::walls;

/// Attempts per disk of random sequential addition before giving up.
const PLACEMENT_TRIES: usize = 100_000;

/// Validate `spec` and build the scene; `file` names it in errors.
pub fn build(spec: SceneSpec, file: &str) -> Result<Scene> {
    let c = Checker { file };
    validate::check_scalars(&c, &spec)?;
    let plan = Plan::resolve(&c, &spec.cell, &spec.effects)?;
    validate::check_sizes(&c, &spec, &plan)?;
    let law = ContactLaw {
        kn: spec.contact.kn,
        kt: spec.contact.kn * spec.contact.kt_over_kn,
        gamma_n: spec.contact.gamma_n,
        gamma_t: spec.contact.gamma_t,
        mu: plan.mu,
    };

    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let walls = build_walls(&spec, &plan, &mut rng);
    let checked = validate::check_grains(&c, &spec, &plan)?;
    let grains = build_grains(&c, &spec, &plan, checked, &walls, &mut rng)?;
    let initial_overlap =
        validate::check_initial_overlaps(&c, &spec, &grains, &walls, plan.set.periodic_x)?;

    let pair_kinds = pair_kinds(&grains, &walls);
    let max_radius = grains
        .iter()
        .map(|g| g.placed.radius)
        .chain(
            walls
                .iter()
                .flat_map(|w| w.particles.iter().map(|p| p.radius)),
        )
        .fold(0.0, f64::max);
    validate::check_periodic_width(&c, &spec, &plan, max_radius)?;
    let info = dt::choose(
        &c,
        &spec,
        &plan,
        &law,
        &grains,
        &pair_kinds,
        initial_overlap,
    )?;

    validate::check_run_length(&c, &spec, info.dt)?;
    let state = assemble_state(&spec, &plan, &grains, &walls);
    let config = EngineConfig {
        law,
        effects: plan.set,
        timestep: info,
        dt_from_load: spec.integration.dt_from_load.map(|l| LoadTimestep {
            margin: l.margin,
            dt_fraction: spec.integration.dt_fraction,
        }),
        skin: spec.integration.skin,
        threads: spec.integration.threads,
        width: spec.cell.width,
        height: spec.cell.height,
        pair_kinds,
    };
    Ok(Scene {
        source: file.to_string(),
        spec,
        state,
        config,
    })
}

/// The walls the effects asked for, in a fixed order (bottom, top, sides) whatever the list order.
fn build_walls(spec: &SceneSpec, plan: &Plan, rng: &mut ChaCha8Rng) -> Vec<WallPlan> {
    let (width, height) = (spec.cell.width, spec.cell.height);
    let periodic = plan.set.periodic_x;
    let shear_of = |side: WallSide| plan.shear.iter().find(|s| s.0 == side).map_or(0.0, |s| s.1);
    let mut plans = Vec::new();
    let row_plan = |rng: &mut ChaCha8Rng, row: &RowSpec, role, motion, y: f64, vx| {
        let particles = horizontal_row(rng, row, 0.0, width, periodic);
        WallPlan {
            role,
            motion,
            origin: [0.0, y],
            vx,
            particles,
        }
    };
    if let Some(row) = plan.bottom {
        plans.push(row_plan(
            rng,
            &row,
            WallRole::Bottom,
            BodyMotion::Fixed,
            0.0,
            shear_of(WallSide::Bottom),
        ));
    }
    if let Some(TopWall { row, motion }) = plan.top {
        plans.push(row_plan(
            rng,
            &row,
            WallRole::Top,
            motion,
            height,
            shear_of(WallSide::Top),
        ));
    }
    if let Some(row) = plan.sides {
        for (role, x) in [(WallRole::Left, 0.0), (WallRole::Right, width)] {
            let particles = vertical_column(rng, &row, 0.0, 0.0, height);
            plans.push(WallPlan {
                role,
                motion: BodyMotion::Fixed,
                origin: [x, 0.0],
                vx: 0.0,
                particles,
            });
        }
    }
    plans
}

/// The grains: the listed disks, or the species placed by random sequential addition.
fn build_grains(
    c: &Checker<'_>,
    spec: &SceneSpec,
    plan: &Plan,
    checked: CheckedGrains<'_>,
    walls: &[WallPlan],
    rng: &mut ChaCha8Rng,
) -> Result<Vec<GrainPlan>> {
    match checked {
        CheckedGrains::List(disks) => {
            let mut out = Vec::with_capacity(disks.len());
            for d in disks {
                let x = if plan.set.periodic_x {
                    d.x.rem_euclid(spec.cell.width)
                } else {
                    d.x
                };
                out.push(GrainPlan {
                    placed: Placed {
                        x,
                        y: d.y,
                        radius: d.diameter / 2.0,
                    },
                    mass: d.mass,
                    velocity: [d.vx, d.vy, d.omega],
                });
            }
            Ok(out)
        }
        CheckedGrains::Random(species) => {
            let mut radii_mass = Vec::new();
            for s in species {
                radii_mass.extend(std::iter::repeat_n((s.diameter / 2.0, s.mass), s.count));
            }
            // Largest first: RSA fills best that way.
            radii_mass.sort_by(|a, b| b.0.total_cmp(&a.0));
            let radii: Vec<f64> = radii_mass.iter().map(|rm| rm.0).collect();
            let reach = |role| {
                walls.iter().find(|w| w.role == role).map_or(0.0, |w| {
                    w.particles.iter().map(|p| p.radius).fold(0.0, f64::max)
                })
            };
            let y_lo = reach(WallRole::Bottom);
            let y_hi = spec.cell.height - reach(WallRole::Top);
            let (x_lo, x_hi) = (
                reach(WallRole::Left),
                spec.cell.width - reach(WallRole::Right),
            );
            let obstacles = wall_disks(walls);
            let period = plan.set.periodic_x.then_some(spec.cell.width);
            let placed = random_sequential_addition(rng, &radii, (x_lo, x_hi), (y_lo, y_hi), period, &obstacles, PLACEMENT_TRIES)
                .map_err(|n| {
                    let area: f64 = radii.iter().map(|r| std::f64::consts::PI * r * r).sum();
                    c.err(
                        "grains.species",
                        format!(
                            "could place only {n} of {} disks without overlap (their area fills {:.3} of the cell); \
                             enlarge cell.height or place fewer",
                            radii.len(),
                            area / ((x_hi - x_lo) * (y_hi - y_lo))
                        ),
                    )
                })?;
            let mut grains: Vec<GrainPlan> = placed
                .into_iter()
                .zip(&radii_mass)
                .map(|(placed, &(_, mass))| GrainPlan {
                    placed,
                    mass,
                    velocity: [0.0; 3],
                })
                .collect();
            // Mix the species, then order grains in horizontal bands (2 d high) and by x within a
            // band: neighbours in space are near in memory, and each worker's contiguous index
            // range is a contiguous band of the pack.
            grains.shuffle(rng);
            grains.sort_by(|a, b| {
                let band = |g: &GrainPlan| (g.placed.y / 2.0).floor();
                band(a)
                    .total_cmp(&band(b))
                    .then(a.placed.x.total_cmp(&b.placed.x))
            });
            Ok(grains)
        }
    }
}

/// The initial state: grains first, then each wall's glued particles.
fn assemble_state(
    spec: &SceneSpec,
    plan: &Plan,
    grains: &[GrainPlan],
    walls: &[WallPlan],
) -> State {
    let n_grains = grains.len();
    let n_walls: usize = walls.iter().map(|w| w.particles.len()).sum();
    let n = n_grains + n_walls;
    let rotation = plan.set.rotation;
    let mut p = Particles {
        n_grains,
        ..Particles::default()
    };
    p.x = Vec::with_capacity(n);
    for g in grains {
        p.x.push(g.placed.x);
        p.y.push(g.placed.y);
        p.vx.push(g.velocity[0]);
        p.vy.push(g.velocity[1]);
        p.radius.push(g.placed.radius);
        p.mass.push(g.mass);
        p.inv_mass.push(1.0 / g.mass);
        if rotation {
            p.omega.push(g.velocity[2]);
            p.inv_inertia
                .push(rotation::inverse_inertia(g.mass, g.placed.radius));
        }
    }
    let mut bodies = Vec::new();
    for (b, w) in walls.iter().enumerate() {
        let first = p.x.len();
        for q in &w.particles {
            p.x.push(0.0);
            p.y.push(0.0);
            p.vx.push(0.0);
            p.vy.push(0.0);
            p.radius.push(q.radius);
            p.mass.push(0.0);
            p.inv_mass.push(0.0);
            p.wall_body.push(BodyHandle(b as u16));
            p.wall_offset.push([q.x, q.y]);
            if rotation {
                p.omega.push(0.0);
                p.inv_inertia.push(0.0);
            }
        }
        let mean_radius =
            w.particles.iter().map(|q| q.radius).sum::<f64>() / w.particles.len().max(1) as f64;
        bodies.push(Body {
            role: w.role,
            motion: w.motion,
            x: w.origin[0],
            y: w.origin[1],
            vx: w.vx,
            vy: 0.0,
            ay: 0.0,
            contact_fx: 0.0,
            contact_fy: 0.0,
            particles: first..p.x.len(),
            mean_radius,
        });
    }
    p.fx = vec![0.0; n];
    p.fy = vec![0.0; n];
    if rotation {
        p.torque = vec![0.0; n];
    }
    let mut state = State {
        particles: p,
        bodies,
        time: 0.0,
        step: 0,
    };
    walls::place_wall_particles(&mut state, plan.set.periodic_x.then_some(spec.cell.width));
    state
}
