//! Validation: every check on a scene happens here, once, and names the field it is about.
//! A scene that passes builds a state the engine can step.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::limits;
use super::placement::{horizontal_row, random_sequential_addition, vertical_column, Placed};
use super::spec::{DiskSpec, EffectSpec, GrainsKind, RowSpec, SceneSpec, SpeciesSpec, WallSide};
use super::Scene;
use crate::config::EngineConfig;
use crate::contact::ContactLaw;
use crate::effects::{Damping, EffectSet};
use crate::error::{Result, SimError};
use crate::state::{Body, BodyHandle, BodyMotion, Particles, State, WallRole};
use crate::timestep::{self, PairKind};
use crate::toml_input::number;
use crate::walls;

/// Overlap of initial disks tolerated, as a fraction of the smaller radius; more is refused.
pub const MAX_INITIAL_OVERLAP: f64 = 0.01;
/// Largest impact overlap accepted, as a fraction of the smaller radius.
pub const MAX_IMPACT_OVERLAP: f64 = 0.2;
/// Largest overlap under the static load estimate, as a fraction of the smaller radius: the
/// engine stops a run there (`SimError::ExcessiveOverlap`), so a scene whose estimate (three
/// times the mean force per disk, an upper bound) reaches it is refused before it runs.
pub const MAX_STATIC_OVERLAP: f64 = 0.5;
/// Attempts per disk of random sequential addition before giving up.
const PLACEMENT_TRIES: usize = 100_000;

/// What the top wall is.
#[derive(Debug, Clone, Copy)]
enum Top {
    Piston {
        mass: f64,
        pressure: f64,
        row: RowSpec,
    },
    Stage {
        speed: f64,
        row: RowSpec,
    },
    Lid {
        row: RowSpec,
    },
}

/// The effect list resolved, before geometry.
#[derive(Default)]
struct Resolved {
    effects: EffectSet,
    mu: f64,
    bottom: Option<RowSpec>,
    sides: Option<RowSpec>,
    top: Option<Top>,
    shear: Vec<(WallSide, f64, usize)>,
}

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn err(&self, field: impl Into<String>, message: impl Into<String>) -> SimError {
        SimError::invalid(self.file, field, message)
    }
    fn positive(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number > 0, got {}", number(value)),
            ))
        }
    }
    fn non_negative(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number ≥ 0, got {}", number(value)),
            ))
        }
    }
    fn finite(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number, got {}", number(value)),
            ))
        }
    }
    fn row(&self, field: &str, row: &RowSpec) -> Result<()> {
        self.positive(&format!("{field}.row.diameter_min"), row.diameter_min)?;
        self.positive(&format!("{field}.row.diameter_max"), row.diameter_max)?;
        if row.diameter_max < row.diameter_min {
            return Err(self.err(
                format!("{field}.row.diameter_max"),
                format!(
                    "expected ≥ diameter_min = {}, got {}",
                    row.diameter_min, row.diameter_max
                ),
            ));
        }
        if !(row.spacing > 0.0 && row.spacing <= 1.0) {
            return Err(self.err(
                format!("{field}.row.spacing"),
                format!(
                    "expected a fraction of the touching distance in (0, 1], got {}",
                    row.spacing
                ),
            ));
        }
        Ok(())
    }
}

/// Validate `spec` and build the scene; `file` names it in errors.
pub fn build(spec: SceneSpec, file: &str) -> Result<Scene> {
    let c = Checker { file };
    c.positive("cell.width", spec.cell.width)?;
    c.positive("cell.height", spec.cell.height)?;
    let units = &spec.units;
    for (field, value, [lo, hi]) in [
        (
            "units.diameter_m",
            units.diameter_m,
            limits::DIAMETER_RANGE_M,
        ),
        ("units.mass_kg", units.mass_kg, limits::MASS_RANGE_KG),
        (
            "units.gravity_m_per_s2",
            units.gravity_m_per_s2,
            limits::GRAVITY_RANGE_M_PER_S2,
        ),
    ] {
        if !(lo..=hi).contains(&value) {
            return Err(c.err(
                field,
                format!("expected {lo:e} to {hi:e}, got {}", number(value)),
            ));
        }
    }
    c.positive("contact.kn", spec.contact.kn)?;
    c.non_negative("contact.kt_over_kn", spec.contact.kt_over_kn)?;
    c.non_negative("contact.gamma_n", spec.contact.gamma_n)?;
    c.non_negative("contact.gamma_t", spec.contact.gamma_t)?;
    let integ = &spec.integration;
    c.positive("integration.skin", integ.skin)?;
    c.positive("integration.dt_fraction", integ.dt_fraction)?;
    if integ.dt_fraction < limits::MIN_DT_FRACTION {
        return Err(c.err(
            "integration.dt_fraction",
            format!(
                "expected at least {:e} (that many collision times a step; finer only multiplies the cost), got {}",
                limits::MIN_DT_FRACTION,
                integ.dt_fraction
            ),
        ));
    }
    if let Some(dt) = integ.dt {
        c.positive("integration.dt", dt)?;
    }
    if let Some(f) = integ.max_expected_force {
        c.positive("integration.max_expected_force", f)?;
    }
    if let Some(p) = integ.max_pressure {
        c.non_negative("integration.max_pressure", p)?;
    }
    if integ.threads == 0 || integ.threads > 256 {
        return Err(c.err(
            "integration.threads",
            format!("expected 1 to 256, got {}", integ.threads),
        ));
    }
    c.non_negative("run.duration", spec.run.duration)?;
    c.positive("run.sample_interval", spec.run.sample_interval)?;

    let resolved = resolve_effects(&c, &spec)?;
    check_sizes(&c, &spec, &resolved)?;
    let law = ContactLaw {
        kn: spec.contact.kn,
        kt: spec.contact.kn * spec.contact.kt_over_kn,
        gamma_n: spec.contact.gamma_n,
        gamma_t: spec.contact.gamma_t,
        mu: resolved.mu,
    };

    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let walls = build_walls(&spec, &resolved, &mut rng);
    let grains = build_grains(&c, &spec, &resolved, &walls, &mut rng)?;
    let initial_overlap =
        check_initial_overlaps(&c, &spec, &grains, &walls, resolved.effects.periodic_x)?;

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
    if resolved.effects.periodic_x && spec.cell.width < 2.0 * (2.0 * max_radius + integ.skin) {
        return Err(c.err(
            "cell.width",
            format!(
                "a periodic cell must be at least twice the largest cut-off 2 R_max + skin = {:.4}; got {}",
                2.0 * max_radius + integ.skin,
                spec.cell.width
            ),
        ));
    }
    let info = choose_timestep(
        &c,
        &spec,
        &resolved,
        &law,
        &grains,
        &pair_kinds,
        initial_overlap,
    )?;

    check_run_length(&c, &spec, info.dt)?;
    let state = assemble_state(&spec, &resolved, &grains, &walls);
    let config = EngineConfig {
        law,
        effects: resolved.effects,
        timestep: info,
        skin: integ.skin,
        threads: integ.threads,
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

fn resolve_effects(c: &Checker<'_>, spec: &SceneSpec) -> Result<Resolved> {
    let mut r = Resolved::default();
    let mut seen: Vec<(&'static str, usize)> = Vec::new();
    let mut rotation_at = None;
    let mut side_walls_at = None;
    for (k, effect) in spec.effects.iter().enumerate() {
        let field = format!("effect[{k}]");
        let kind = effect.kind();
        let exclusive_top = matches!(kind, "piston" | "stage" | "lid");
        if let Some((_, first)) = seen.iter().find(|(s, _)| {
            *s == kind || (exclusive_top && matches!(*s, "piston" | "stage" | "lid"))
        }) {
            return Err(c.err(
                format!("{field}.kind"),
                format!("`{kind}` conflicts with effect[{first}] (each effect appears once; the top wall is one of piston, stage, lid)"),
            ));
        }
        seen.push((kind, k));
        match *effect {
            EffectSpec::Gravity { accel, tilt_deg } => {
                c.non_negative(&format!("{field}.accel"), accel)?;
                c.finite(&format!("{field}.tilt_deg"), tilt_deg)?;
                let tilt = tilt_deg.to_radians();
                r.effects.gravity = Some([accel * tilt.sin(), -accel * tilt.cos()]);
            }
            EffectSpec::Friction { coefficient } => {
                c.non_negative(&format!("{field}.coefficient"), coefficient)?;
                r.mu = coefficient;
                r.effects.friction = coefficient > 0.0;
            }
            EffectSpec::Rotation => {
                rotation_at = Some(k);
                r.effects.rotation = true;
            }
            EffectSpec::Damping { rate, angular_rate } => {
                c.non_negative(&format!("{field}.rate"), rate)?;
                let angular_rate = angular_rate.unwrap_or(rate);
                c.non_negative(&format!("{field}.angular_rate"), angular_rate)?;
                r.effects.damping = Some(Damping { rate, angular_rate });
            }
            EffectSpec::PeriodicX => r.effects.periodic_x = true,
            EffectSpec::SideWalls { row } => {
                c.row(&field, &row)?;
                side_walls_at = Some(k);
                r.sides = Some(row);
            }
            EffectSpec::BottomWall { row } => {
                c.row(&field, &row)?;
                r.bottom = Some(row);
            }
            EffectSpec::Piston {
                mass,
                pressure,
                row,
            } => {
                c.positive(&format!("{field}.mass"), mass)?;
                c.non_negative(&format!("{field}.pressure"), pressure)?;
                c.row(&field, &row)?;
                r.top = Some(Top::Piston {
                    mass,
                    pressure,
                    row,
                });
            }
            EffectSpec::Stage { speed, row } => {
                c.positive(&format!("{field}.speed"), speed)?;
                c.row(&field, &row)?;
                r.top = Some(Top::Stage { speed, row });
            }
            EffectSpec::Lid { row } => {
                c.row(&field, &row)?;
                r.top = Some(Top::Lid { row });
            }
            EffectSpec::Shear { wall, velocity } => {
                c.finite(&format!("{field}.velocity"), velocity)?;
                r.shear.push((wall, velocity, k));
            }
        }
    }
    if let Some(k) = rotation_at {
        if !r.effects.friction {
            return Err(c.err(
                format!("effect[{k}]"),
                "`rotation` needs `friction` with coefficient > 0: without tangential forces no torque acts",
            ));
        }
    }
    if let Some(k) = side_walls_at {
        if r.effects.periodic_x {
            return Err(c.err(
                format!("effect[{k}]"),
                "`side_walls` and `periodic_x` exclude each other",
            ));
        }
    }
    for &(wall, _, k) in &r.shear {
        let exists = match wall {
            WallSide::Top => r.top.is_some(),
            WallSide::Bottom => r.bottom.is_some(),
        };
        if !exists {
            return Err(c.err(
                format!("effect[{k}].wall"),
                format!("shear drives the {wall:?} wall, but the scene has none"),
            ));
        }
    }
    Ok(r)
}

/// Refuse, before anything is allocated, a scene whose particles or placement grid exceed
/// [`limits`]: every size here is computed from the spec alone.
fn check_sizes(c: &Checker<'_>, spec: &SceneSpec, r: &Resolved) -> Result<()> {
    let (width, height) = (spec.cell.width, spec.cell.height);
    let mut wall_rows: Vec<(String, &RowSpec, f64)> = Vec::new();
    for (k, effect) in spec.effects.iter().enumerate() {
        let field = format!("effect[{k}].row");
        match effect {
            EffectSpec::BottomWall { row }
            | EffectSpec::Piston { row, .. }
            | EffectSpec::Stage { row, .. }
            | EffectSpec::Lid { row } => wall_rows.push((field, row, width)),
            // Two columns, one each side.
            EffectSpec::SideWalls { row } => wall_rows.push((field, row, 2.0 * height)),
            _ => {}
        }
    }
    let max = limits::MAX_PARTICLES as f64;
    let mut particles = 0.0;
    for (field, row, length) in &wall_rows {
        let n = limits::row_particles(*length, row.diameter_min, row.spacing);
        if !limits::at_most(n, max) {
            return Err(c.err(
                field.clone(),
                format!(
                    "a row of {n:.3e} particles (length {} d at diameter_min = {} d, spacing {}); at most {} particles are accepted",
                    number(*length),
                    number(row.diameter_min),
                    number(row.spacing),
                    limits::MAX_PARTICLES
                ),
            ));
        }
        particles += n;
    }
    let g = &spec.grains;
    let (grains, grain_field, d_max) = match (&g.species, &g.disks) {
        (Some(species), _) => (
            species.iter().map(|s| s.count as f64).sum::<f64>(),
            "grains.species",
            species.iter().map(|s| s.diameter).fold(0.0, f64::max),
        ),
        (None, Some(disks)) => (
            disks.len() as f64,
            "grains.disks",
            disks.iter().map(|d| d.diameter).fold(0.0, f64::max),
        ),
        (None, None) => (0.0, "grains", 0.0),
    };
    if !limits::at_most(grains + particles, max) {
        return Err(c.err(
            grain_field,
            format!(
                "{grains:.0} grains and up to {particles:.0} wall particles; at most {} particles are accepted",
                limits::MAX_PARTICLES
            ),
        ));
    }
    let wall_d_max = wall_rows
        .iter()
        .map(|(_, row, _)| row.diameter_max)
        .fold(0.0, f64::max);
    let cut_off = d_max.max(wall_d_max);
    let cells = limits::grid_cells(width, height, cut_off);
    if cut_off > 0.0 && !limits::at_most(cells, limits::MAX_GRID_CELLS) {
        return Err(c.err(
            "cell",
            format!(
                "a {} × {} cell spans {cells:.3e} cells of the largest disk ({} d); at most {:e} \
                 (placement and the neighbour search keep one bucket per cell): make the cell smaller",
                number(width),
                number(height),
                number(cut_off),
                limits::MAX_GRID_CELLS
            ),
        ));
    }
    if let Some(disks) = &g.disks {
        for (k, d) in disks.iter().enumerate() {
            let f = format!("grains.disks[{k}]");
            if !limits::at_most(d.diameter, width.min(height)) {
                return Err(c.err(
                    format!("{f}.diameter"),
                    format!(
                        "expected at most the cell's smaller side {}, got {}",
                        number(width.min(height)),
                        number(d.diameter)
                    ),
                ));
            }
            if !r.effects.periodic_x && !(0.0..=width).contains(&d.x) {
                return Err(c.err(
                    format!("{f}.x"),
                    format!(
                        "expected a centre inside the cell, 0 ≤ x ≤ {}, got {}",
                        number(width),
                        number(d.x)
                    ),
                ));
            }
            if !(0.0..=height).contains(&d.y) {
                return Err(c.err(
                    format!("{f}.y"),
                    format!(
                        "expected a centre inside the cell, 0 ≤ y ≤ {}, got {}",
                        number(height),
                        number(d.y)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Refuse a `shearcell sim` run longer than [`limits::MAX_STEPS`] or sampled more often than
/// [`limits::MAX_SAMPLES`] times.
fn check_run_length(c: &Checker<'_>, spec: &SceneSpec, dt: f64) -> Result<()> {
    let run = &spec.run;
    let steps = run.duration / dt;
    if !limits::at_most(steps, limits::MAX_STEPS) {
        return Err(c.err(
            "run.duration",
            format!(
                "{} time units at dt = {dt:.4e} are {steps:.3e} steps; at most {:e} are accepted",
                number(run.duration),
                limits::MAX_STEPS
            ),
        ));
    }
    let rig_seconds = spec.units.t_s(run.duration);
    if !limits::at_most(rig_seconds, limits::MAX_RIG_SECONDS) {
        return Err(c.err(
            "run.duration",
            format!(
                "{} time units are {rig_seconds:.3e} s of rig time at these units (√(d/g) = {:.3e} s); at most {:e} s \
                 are accepted (the simulated sensor samples at 10 kHz of rig time)",
                number(run.duration),
                spec.units.t_s(1.0),
                limits::MAX_RIG_SECONDS
            ),
        ));
    }
    let samples = run.duration / run.sample_interval;
    if !limits::at_most(samples, limits::MAX_SAMPLES) {
        return Err(c.err(
            "run.sample_interval",
            format!(
                "{} time units sampled every {} are {samples:.3e} samples; at most {:e} are accepted",
                number(run.duration),
                number(run.sample_interval),
                limits::MAX_SAMPLES
            ),
        ));
    }
    Ok(())
}

/// A wall before it becomes a body.
struct WallPlan {
    role: WallRole,
    motion: BodyMotion,
    origin: [f64; 2],
    vx: f64,
    particles: Vec<Placed>,
}

fn build_walls(spec: &SceneSpec, r: &Resolved, rng: &mut ChaCha8Rng) -> Vec<WallPlan> {
    let (width, height) = (spec.cell.width, spec.cell.height);
    let periodic = r.effects.periodic_x;
    let shear_of = |side: WallSide| r.shear.iter().find(|s| s.0 == side).map_or(0.0, |s| s.1);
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
    if let Some(row) = r.bottom {
        plans.push(row_plan(
            rng,
            &row,
            WallRole::Bottom,
            BodyMotion::Fixed,
            0.0,
            shear_of(WallSide::Bottom),
        ));
    }
    if let Some(top) = r.top {
        let (row, motion) = match top {
            Top::Piston {
                mass,
                pressure,
                row,
            } => (row, BodyMotion::Piston { mass, pressure }),
            Top::Stage { speed, row } => (
                row,
                BodyMotion::Stage {
                    target_y: height,
                    speed,
                },
            ),
            Top::Lid { row } => (row, BodyMotion::Fixed),
        };
        plans.push(row_plan(
            rng,
            &row,
            WallRole::Top,
            motion,
            height,
            shear_of(WallSide::Top),
        ));
    }
    if let Some(row) = r.sides {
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

/// Every wall particle, in cell coordinates.
fn wall_disks(walls: &[WallPlan]) -> Vec<Placed> {
    walls
        .iter()
        .flat_map(|w| {
            w.particles.iter().map(move |p| Placed {
                x: p.x + w.origin[0],
                y: p.y + w.origin[1],
                radius: p.radius,
            })
        })
        .collect()
}

/// A grain before it becomes state.
struct GrainPlan {
    placed: Placed,
    mass: f64,
    velocity: [f64; 3],
}

fn build_grains(
    c: &Checker<'_>,
    spec: &SceneSpec,
    r: &Resolved,
    walls: &[WallPlan],
    rng: &mut ChaCha8Rng,
) -> Result<Vec<GrainPlan>> {
    let g = &spec.grains;
    let (disks, species): (Option<&Vec<DiskSpec>>, Option<&Vec<SpeciesSpec>>) =
        match g.kind {
            GrainsKind::List => {
                if g.species.is_some() {
                    return Err(c.err(
                        "grains.species",
                        "a `list` of grains takes `disks`, not `species`",
                    ));
                }
                (
                    Some(
                        g.disks.as_ref().ok_or_else(|| {
                            c.err("grains.disks", "kind = \"list\" needs `disks`")
                        })?,
                    ),
                    None,
                )
            }
            GrainsKind::Random => {
                if g.disks.is_some() {
                    return Err(c.err(
                        "grains.disks",
                        "`random` grains take `species`, not `disks`",
                    ));
                }
                (
                    None,
                    Some(g.species.as_ref().ok_or_else(|| {
                        c.err("grains.species", "kind = \"random\" needs `species`")
                    })?),
                )
            }
        };
    match (disks, species) {
        (Some(disks), _) => {
            if disks.is_empty() {
                return Err(c.err("grains.disks", "expected at least one disk"));
            }
            let mut out = Vec::with_capacity(disks.len());
            for (k, d) in disks.iter().enumerate() {
                let f = format!("grains.disks[{k}]");
                c.finite(&format!("{f}.x"), d.x)?;
                c.finite(&format!("{f}.y"), d.y)?;
                c.positive(&format!("{f}.diameter"), d.diameter)?;
                c.positive(&format!("{f}.mass"), d.mass)?;
                c.finite(&format!("{f}.vx"), d.vx)?;
                c.finite(&format!("{f}.vy"), d.vy)?;
                c.finite(&format!("{f}.omega"), d.omega)?;
                if d.omega != 0.0 && !r.effects.rotation {
                    return Err(c.err(format!("{f}.omega"), "a spin needs the `rotation` effect"));
                }
                let x = if r.effects.periodic_x {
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
        (None, Some(species)) => {
            if species.is_empty() {
                return Err(c.err("grains.species", "expected at least one species"));
            }
            let mut radii_mass = Vec::new();
            for (k, s) in species.iter().enumerate() {
                let f = format!("grains.species[{k}]");
                c.positive(&format!("{f}.diameter"), s.diameter)?;
                c.positive(&format!("{f}.mass"), s.mass)?;
                if s.count == 0 {
                    return Err(c.err(format!("{f}.count"), "expected at least 1"));
                }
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
            let period = r.effects.periodic_x.then_some(spec.cell.width);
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
        (None, None) => Err(c.err("grains", "expected disks or species")),
    }
}

fn check_initial_overlaps(
    c: &Checker<'_>,
    spec: &SceneSpec,
    grains: &[GrainPlan],
    walls: &[WallPlan],
    periodic: bool,
) -> Result<InitialOverlap> {
    let width = spec.cell.width;
    let name = |k: usize| match spec.grains.kind {
        GrainsKind::List => format!("grains.disks[{k}]"),
        GrainsKind::Random => format!("grain {k}"),
    };
    let overlap = |a: &Placed, b: &Placed| {
        let mut dx = a.x - b.x;
        if periodic {
            dx -= width * (dx / width).round();
        }
        let dy = a.y - b.y;
        a.radius + b.radius - (dx * dx + dy * dy).sqrt()
    };
    let wall_disks = wall_disks(walls);
    let mut largest = InitialOverlap::default();
    // Explicit lists are small; random placement is overlap-free by construction.
    if spec.grains.kind == GrainsKind::Random {
        return Ok(largest);
    }
    for (a, ga) in grains.iter().enumerate() {
        for (b, gb) in grains.iter().enumerate().skip(a + 1) {
            let o = overlap(&ga.placed, &gb.placed);
            largest.note(o, &ga.placed, &gb.placed);
            if o > MAX_INITIAL_OVERLAP * ga.placed.radius.min(gb.placed.radius) {
                return Err(c.err(
                    name(a),
                    format!(
                        "overlaps {} by {o:.4} d; at most {:.0}% of the smaller radius is accepted at the start",
                        name(b),
                        100.0 * MAX_INITIAL_OVERLAP
                    ),
                ));
            }
        }
        for w in &wall_disks {
            let o = overlap(&ga.placed, w);
            largest.note(o, &ga.placed, w);
            if o > MAX_INITIAL_OVERLAP * ga.placed.radius.min(w.radius) {
                return Err(c.err(
                    name(a),
                    format!(
                        "overlaps a wall particle at ({:.3}, {:.3}) by {o:.4} d",
                        w.x, w.y
                    ),
                ));
            }
        }
    }
    Ok(largest)
}

/// The initial overlap exerting the largest Hertz force: Δ^{3/2} √R_eff, the force over k_n′.
#[derive(Debug, Default, Clone, Copy)]
struct InitialOverlap {
    force_over_kn: f64,
}

impl InitialOverlap {
    fn note(&mut self, overlap: f64, a: &Placed, b: &Placed) {
        if overlap > 0.0 {
            let reff = a.radius * b.radius / (a.radius + b.radius);
            self.force_over_kn = self.force_over_kn.max(overlap.powf(1.5) * reff.sqrt());
        }
    }
}

fn pair_kinds(grains: &[GrainPlan], walls: &[WallPlan]) -> Vec<PairKind> {
    let mut species: Vec<(f64, f64)> = grains.iter().map(|g| (g.placed.radius, g.mass)).collect();
    species.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    species.dedup();
    let mut wall_radii: Vec<f64> = Vec::new();
    for w in walls {
        let (lo, hi) = w
            .particles
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), p| {
                (lo.min(p.radius), hi.max(p.radius))
            });
        wall_radii.extend([lo, hi]);
    }
    wall_radii.sort_by(f64::total_cmp);
    wall_radii.dedup();
    let mut kinds = Vec::new();
    for (a, &(ra, ma)) in species.iter().enumerate() {
        for &(rb, mb) in &species[a..] {
            kinds.push(PairKind {
                reff: ra * rb / (ra + rb),
                meff: ma * mb / (ma + mb),
                r_min: ra.min(rb),
                with_wall: false,
            });
        }
        for &rw in &wall_radii {
            kinds.push(PairKind {
                reff: ra * rw / (ra + rw),
                meff: ma,
                r_min: ra.min(rw),
                with_wall: true,
            });
        }
    }
    kinds
}

fn choose_timestep(
    c: &Checker<'_>,
    spec: &SceneSpec,
    r: &Resolved,
    law: &ContactLaw,
    grains: &[GrainPlan],
    pairs: &[PairKind],
    initial_overlap: InitialOverlap,
) -> Result<timestep::TimestepInfo> {
    let integ = &spec.integration;
    let g = r.effects.gravity.map_or(0.0, |[gx, gy]| gx.hypot(gy));
    let piston = match r.top {
        Some(Top::Piston { mass, pressure, .. }) => Some((mass, pressure)),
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
    let static_force = 3.0 * d_max * (pressure + weight / spec.cell.width) + m_max * g;
    let wall_speed = r.shear.iter().map(|s| s.1.abs()).fold(0.0, f64::max)
        + match r.top {
            Some(Top::Stage { speed, .. }) => speed,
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
    let floor = pairs
        .iter()
        .map(|p| law.kn * p.reff.sqrt() * (1e-4 * p.r_min).powf(1.5))
        .fold(0.0, f64::max);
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
            let effect_at = |kind: &str| spec.effects.iter().position(|e| e.kind() == kind);
            let field = if integ.max_expected_force.is_some() {
                "integration.max_expected_force".to_string()
            } else if pressure * spec.cell.width >= weight {
                match (piston, effect_at("piston")) {
                    (Some((_, p)), Some(k)) if p >= integ.max_pressure.unwrap_or(0.0) => {
                        format!("effect[{k}].pressure")
                    }
                    _ => "integration.max_pressure".to_string(),
                }
            } else {
                effect_at("gravity").map_or("grains".to_string(), |k| format!("effect[{k}].accel"))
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
        r.effects.rotation,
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
    Ok(info)
}

fn assemble_state(
    spec: &SceneSpec,
    r: &Resolved,
    grains: &[GrainPlan],
    walls: &[WallPlan],
) -> State {
    let n_grains = grains.len();
    let n_walls: usize = walls.iter().map(|w| w.particles.len()).sum();
    let n = n_grains + n_walls;
    let rotation = r.effects.rotation;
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
                .push(2.0 / (g.mass * g.placed.radius * g.placed.radius));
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
    walls::place_wall_particles(&mut state, r.effects.periodic_x.then_some(spec.cell.width));
    state
}
