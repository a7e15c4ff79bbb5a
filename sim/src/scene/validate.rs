//! Validation: the scene-wide checks (cell, units, contact constants, integration knobs, sizes
//! against [`limits`], grains, initial overlaps, run length), each naming the field it is about.
//! The effects check their own fields and the rules between them (`effects/`); [`super::build`]
//! calls these once, in order, and builds nothing it has not checked.

use super::limits;
use super::placement::Placed;
use super::plan::{wall_disks, GrainPlan, WallPlan};
use super::spec::{DiskSpec, GrainsKind, RowSpec, SceneSpec, SpeciesSpec};
use crate::check::Checker;
use crate::effects::Plan;
use crate::error::Result;
use crate::toml_input::number;

/// Overlap of initial disks tolerated, as a fraction of the smaller radius; more is refused.
pub const MAX_INITIAL_OVERLAP: f64 = 0.01;

/// The scalars of the scene: cell, units, contact constants, integration knobs, run.
pub(crate) fn check_scalars(c: &Checker<'_>, spec: &SceneSpec) -> Result<()> {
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
    if let Some(load) = integ.dt_from_load {
        if integ.dt.is_some() {
            return Err(c.err(
                "integration.dt_from_load",
                "dt follows the load, so it cannot be given with an explicit integration.dt; drop one of them",
            ));
        }
        if !(load.margin.is_finite() && load.margin >= 1.0) {
            return Err(c.err(
                "integration.dt_from_load.margin",
                format!(
                    "expected a number ≥ 1 (the factor on the load dt is chosen for), got {}",
                    number(load.margin)
                ),
            ));
        }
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
    Ok(())
}

/// Refuse, before anything is allocated, a scene whose particles or placement grid exceed
/// [`limits`]: every size here is computed from the spec alone.
pub(crate) fn check_sizes(c: &Checker<'_>, spec: &SceneSpec, plan: &Plan) -> Result<()> {
    let (width, height) = (spec.cell.width, spec.cell.height);
    let wall_rows: Vec<(String, RowSpec, f64)> = spec
        .effects
        .iter()
        .enumerate()
        .filter_map(|(k, e)| {
            let (row, length) = e.effect().wall_row(&spec.cell)?;
            Some((format!("effect[{k}].row"), row, length))
        })
        .collect();
    for (field, row, _) in &wall_rows {
        // As for a disk: a wall particle wider than the cell leaves no room for anything.
        if !limits::at_most(row.diameter_max, width.min(height)) {
            return Err(c.err(
                format!("{field}.diameter_max"),
                format!(
                    "{} d: a wall particle wider than the {} × {} cell; expected at most {}",
                    number(row.diameter_max),
                    number(width),
                    number(height),
                    number(width.min(height))
                ),
            ));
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
            if !plan.set.periodic_x && !(0.0..=width).contains(&d.x) {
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

/// The grains as checked: an explicit list, or species to place.
pub(crate) enum CheckedGrains<'a> {
    /// `kind = "list"`.
    List(&'a [DiskSpec]),
    /// `kind = "random"`.
    Random(&'a [SpeciesSpec]),
}

/// Check the grains: the fields their kind takes, and each disk's or species' numbers.
pub(crate) fn check_grains<'a>(
    c: &Checker<'_>,
    spec: &'a SceneSpec,
    plan: &Plan,
) -> Result<CheckedGrains<'a>> {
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
            for (k, d) in disks.iter().enumerate() {
                let f = format!("grains.disks[{k}]");
                c.finite(&format!("{f}.x"), d.x)?;
                c.finite(&format!("{f}.y"), d.y)?;
                c.positive(&format!("{f}.diameter"), d.diameter)?;
                c.positive(&format!("{f}.mass"), d.mass)?;
                c.finite(&format!("{f}.vx"), d.vx)?;
                c.finite(&format!("{f}.vy"), d.vy)?;
                c.finite(&format!("{f}.omega"), d.omega)?;
                if d.omega != 0.0 && !plan.set.rotation {
                    return Err(c.err(format!("{f}.omega"), "a spin needs the `rotation` effect"));
                }
            }
            Ok(CheckedGrains::List(disks))
        }
        (None, Some(species)) => {
            if species.is_empty() {
                return Err(c.err("grains.species", "expected at least one species"));
            }
            for (k, s) in species.iter().enumerate() {
                let f = format!("grains.species[{k}]");
                c.positive(&format!("{f}.diameter"), s.diameter)?;
                c.positive(&format!("{f}.mass"), s.mass)?;
                if s.count == 0 {
                    return Err(c.err(format!("{f}.count"), "expected at least 1"));
                }
            }
            Ok(CheckedGrains::Random(species))
        }
        (None, None) => Err(c.err("grains", "expected disks or species")),
    }
}

/// A periodic cell must be at least twice the largest cut-off, so that no pair meets twice.
pub(crate) fn check_periodic_width(
    c: &Checker<'_>,
    spec: &SceneSpec,
    plan: &Plan,
    max_radius: f64,
) -> Result<()> {
    let skin = spec.integration.skin;
    if plan.set.periodic_x && spec.cell.width < 2.0 * (2.0 * max_radius + skin) {
        return Err(c.err(
            "cell.width",
            format!(
                "a periodic cell must be at least twice the largest cut-off 2 R_max + skin = {:.4}; got {}",
                2.0 * max_radius + skin,
                spec.cell.width
            ),
        ));
    }
    Ok(())
}

pub(crate) fn check_initial_overlaps(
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
    if spec.grains.kind == GrainsKind::Random {
        // Random placement is overlap-free by construction.
        return Ok(InitialOverlap::default());
    }
    // Only disks closer than the sum of their radii overlap: a grid of cells 2 R_max wide finds
    // each grain's candidates among its 3 × 3 cells (an explicit list of 10⁵ disks had taken
    // 26 s pairwise). Candidates are checked in index order, grains then walls, so the first
    // refusal is the pairwise loop's (the unit test below compares them).
    let wall_disks = wall_disks(walls);
    let grid = Grid::new(grains, &wall_disks, width, periodic);
    let found = first_overlap(grains, &wall_disks, width, periodic, &|a, p| {
        grid.near(p, a)
    });
    match found.refused {
        None => Ok(found.largest),
        Some(Refusal::Grains { a, b, overlap }) => Err(c.err(
            name(a),
            format!(
                "overlaps {} by {overlap:.4} d; at most {:.0}% of the smaller radius is accepted at the start",
                name(b),
                100.0 * MAX_INITIAL_OVERLAP
            ),
        )),
        Some(Refusal::Wall { a, wall, overlap }) => {
            let w = &wall_disks[wall];
            Err(c.err(
                name(a),
                format!(
                    "overlaps a wall particle at ({:.3}, {:.3}) by {overlap:.4} d",
                    w.x, w.y
                ),
            ))
        }
    }
}

/// An initial overlap beyond [`MAX_INITIAL_OVERLAP`]: grain `a` and grain `b`, or a wall disk.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Refusal {
    Grains { a: usize, b: usize, overlap: f64 },
    Wall { a: usize, wall: usize, overlap: f64 },
}

/// What the initial overlaps hold: the first refusal (grain by grain, each grain's candidate
/// grains after it and then its candidate walls, in index order) and the largest force.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Overlaps {
    refused: Option<Refusal>,
    largest: InitialOverlap,
}

/// Candidate grains (after `a`) and wall disks that may overlap grain `a` at `p`, ascending.
type Candidates<'a> = dyn Fn(usize, &Placed) -> (Vec<usize>, Vec<usize>) + 'a;

fn first_overlap(
    grains: &[GrainPlan],
    walls: &[Placed],
    width: f64,
    periodic: bool,
    candidates: &Candidates<'_>,
) -> Overlaps {
    let overlap = |a: &Placed, b: &Placed| {
        let mut dx = a.x - b.x;
        if periodic {
            dx -= width * (dx / width).round();
        }
        let dy = a.y - b.y;
        a.radius + b.radius - (dx * dx + dy * dy).sqrt()
    };
    let mut largest = InitialOverlap::default();
    for (a, ga) in grains.iter().enumerate() {
        let (near, near_walls) = candidates(a, &ga.placed);
        for b in near {
            let gb = &grains[b].placed;
            let o = overlap(&ga.placed, gb);
            largest.note(o, &ga.placed, gb);
            if o > MAX_INITIAL_OVERLAP * ga.placed.radius.min(gb.radius) {
                let refused = Some(Refusal::Grains { a, b, overlap: o });
                return Overlaps { refused, largest };
            }
        }
        for wall in near_walls {
            let w = &walls[wall];
            let o = overlap(&ga.placed, w);
            largest.note(o, &ga.placed, w);
            if o > MAX_INITIAL_OVERLAP * ga.placed.radius.min(w.radius) {
                let refused = Some(Refusal::Wall {
                    a,
                    wall,
                    overlap: o,
                });
                return Overlaps { refused, largest };
            }
        }
    }
    Overlaps {
        refused: None,
        largest,
    }
}

/// Grains and wall disks bucketed in square cells at least as wide as the largest diameter,
/// for the initial-overlap check.
struct Grid {
    cell: f64,
    /// The cells' width in x: `cell`, or in a periodic cell its width over a whole number of
    /// columns (never narrower than `cell`, so that neighbours across the seam are adjacent).
    cell_x: f64,
    nx: i64,
    ny: i64,
    x0: f64,
    y0: f64,
    periodic: bool,
    /// Per cell: grain indices, ascending.
    grains: Vec<Vec<usize>>,
    /// Per cell: wall-disk indices, ascending.
    walls: Vec<Vec<usize>>,
}

impl Grid {
    /// At most this many cells a side: an explicit list within a checked cell spans at most
    /// [`limits::MAX_GRID_CELLS`] cells of its largest disk; wider cells only add candidates.
    const MAX_SIDE: f64 = 4096.0;

    fn new(grains: &[GrainPlan], walls: &[Placed], width: f64, periodic: bool) -> Grid {
        let all = || grains.iter().map(|g| &g.placed).chain(walls.iter());
        let r_max = all().map(|p| p.radius).fold(0.0, f64::max);
        let range = |f: fn(&Placed) -> f64| {
            all().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(f(p)), hi.max(f(p)))
            })
        };
        let (x_lo, x_hi) = range(|p| p.x);
        let (y_lo, y_hi) = range(|p| p.y);
        let (x0, span_x) = if periodic {
            (0.0, width)
        } else {
            (x_lo, x_hi - x_lo)
        };
        let span_y = y_hi - y_lo;
        let finite = span_x.is_finite() && span_y.is_finite();
        let cell = (2.0 * r_max)
            .max(span_x / Self::MAX_SIDE)
            .max(span_y / Self::MAX_SIDE)
            .max(f64::MIN_POSITIVE);
        let side = |span: f64| {
            if finite {
                ((span / cell).floor() as i64 + 1).max(1)
            } else {
                1
            }
        };
        let (nx, ny) = if periodic && finite {
            (((width / cell).floor() as i64).max(1), side(span_y))
        } else {
            (side(span_x), side(span_y))
        };
        let cell_x = if periodic && finite {
            width / nx as f64
        } else {
            cell
        };
        let mut grid = Grid {
            cell,
            cell_x,
            nx,
            ny,
            x0: if finite { x0 } else { 0.0 },
            y0: if finite { y_lo } else { 0.0 },
            periodic,
            grains: vec![Vec::new(); (nx * ny) as usize],
            walls: vec![Vec::new(); (nx * ny) as usize],
        };
        for (k, g) in grains.iter().enumerate() {
            let at = grid.index(grid.ix(g.placed.x), grid.iy(g.placed.y));
            grid.grains[at].push(k);
        }
        for (k, w) in walls.iter().enumerate() {
            let at = grid.index(grid.ix(w.x), grid.iy(w.y));
            grid.walls[at].push(k);
        }
        grid
    }

    fn ix(&self, x: f64) -> i64 {
        let i = ((x - self.x0) / self.cell_x).floor() as i64;
        if self.periodic {
            i.rem_euclid(self.nx)
        } else {
            i.clamp(0, self.nx - 1)
        }
    }

    fn iy(&self, y: f64) -> i64 {
        (((y - self.y0) / self.cell).floor() as i64).clamp(0, self.ny - 1)
    }

    fn index(&self, ix: i64, iy: i64) -> usize {
        (iy * self.nx + ix) as usize
    }

    /// The grains after grain `after` and the wall disks in the 3 × 3 cells around `p`, each in
    /// ascending order (a periodic row narrower than 3 cells is visited once).
    fn near(&self, p: &Placed, after: usize) -> (Vec<usize>, Vec<usize>) {
        let (cx, cy) = (self.ix(p.x), self.iy(p.y));
        let mut columns: Vec<i64> = (-1..=1)
            .map(|d| cx + d)
            .filter_map(|x| {
                if self.periodic {
                    Some(x.rem_euclid(self.nx))
                } else {
                    (0..self.nx).contains(&x).then_some(x)
                }
            })
            .collect();
        columns.sort_unstable();
        columns.dedup();
        let (mut grains, mut walls) = (Vec::new(), Vec::new());
        for y in (cy - 1..=cy + 1).filter(|y| (0..self.ny).contains(y)) {
            for &x in &columns {
                let at = self.index(x, y);
                grains.extend(self.grains[at].iter().copied().filter(|&b| b > after));
                walls.extend(self.walls[at].iter().copied());
            }
        }
        grains.sort_unstable();
        walls.sort_unstable();
        (grains, walls)
    }
}

/// The initial overlap exerting the largest Hertz force: Δ^{3/2} √R_eff, the force over k_n′.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub(crate) struct InitialOverlap {
    /// The largest Δ^{3/2} √R_eff of the initial overlaps.
    pub force_over_kn: f64,
}

impl InitialOverlap {
    fn note(&mut self, overlap: f64, a: &Placed, b: &Placed) {
        if overlap > 0.0 {
            let reff = a.radius * b.radius / (a.radius + b.radius);
            self.force_over_kn = self.force_over_kn.max(overlap.powf(1.5) * reff.sqrt());
        }
    }
}

/// Refuse a `shearcell sim` run longer than [`limits::MAX_STEPS`] or sampled more often than
/// [`limits::MAX_SAMPLES`] times.
pub(crate) fn check_run_length(c: &Checker<'_>, spec: &SceneSpec, dt: f64) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_grid_finds_what_the_pairwise_loop_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut refused = 0;
        for round in 0..300 {
            let width = rng.gen_range(3.0..30.0);
            let periodic = round % 2 == 0;
            let disk = |rng: &mut rand_chacha::ChaCha8Rng| Placed {
                x: rng.gen_range(0.0..width),
                y: rng.gen_range(0.0..120.0),
                radius: rng.gen_range(0.05..1.2),
            };
            let grains: Vec<GrainPlan> = (0..rng.gen_range(1..60))
                .map(|_| GrainPlan {
                    placed: disk(&mut rng),
                    mass: 1.0,
                    velocity: [0.0; 3],
                })
                .collect();
            let walls: Vec<Placed> = (0..rng.gen_range(0..20)).map(|_| disk(&mut rng)).collect();
            let grid = Grid::new(&grains, &walls, width, periodic);
            let every = |a: usize, _: &Placed| {
                ((a + 1..grains.len()).collect(), (0..walls.len()).collect())
            };
            let gridded = first_overlap(&grains, &walls, width, periodic, &|a, p| grid.near(p, a));
            let pairwise = first_overlap(&grains, &walls, width, periodic, &every);
            assert_eq!(gridded, pairwise, "round {round}");
            refused += usize::from(pairwise.refused.is_some());
        }
        assert!(
            (50..250).contains(&refused),
            "both outcomes tested: {refused} refused"
        );
    }
}
