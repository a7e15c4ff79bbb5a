//! The DEM peer benchmark (shared/peers/lammps): 2000 + 2000 disks (d = 1 and 1.4, m = 1) in a
//! periodic cell L_x = 60, a bottom wall of glued particles d ∈ [1, 2] at y = 0 and a frozen top
//! row at y = 161, gravity 1, μ = 0.5, rotation; settled into a static dense pack, then stepped
//! at dt = 1e-4 with skin 0.3, as LAMMPS's `in.bench_dense` does.

use std::path::Path;

use crate::effects::bottom_wall::BottomWall;
use crate::effects::damping::Damping;
use crate::effects::friction::Friction;
use crate::effects::gravity::Gravity;
use crate::effects::lid::Lid;
use crate::effects::periodic_x::PeriodicX;
use crate::effects::rotation::Rotation;
use crate::error::Result;
use crate::scene::spec::{
    CellSpec, EffectSpec, GrainsSpec, IntegrationSpec, RowSpec, RunSpec, SceneSpec, SpeciesSpec,
};
use crate::scene::Scene;
use crate::snapshot::Snapshot;
use crate::world::World;

/// The benchmark's timestep (LAMMPS `in.bench_dense`).
pub const BENCH_DT: f64 = 1e-4;
/// The benchmark's Verlet skin.
pub const BENCH_SKIN: f64 = 0.3;

/// The peer scene with `grains_per_species` of each size (2000 for the real benchmark), with
/// velocity damping `damping` (used only while settling).
pub(crate) fn peer_scene(grains_per_species: usize, damping: Option<f64>) -> SceneSpec {
    let mut effects = vec![
        EffectSpec::Gravity(Gravity {
            accel: 1.0,
            tilt_deg: 0.0,
        }),
        EffectSpec::Friction(Friction { coefficient: 0.5 }),
        EffectSpec::Rotation(Rotation {}),
        EffectSpec::PeriodicX(PeriodicX {}),
        EffectSpec::BottomWall(BottomWall {
            row: RowSpec::default(),
        }),
        EffectSpec::Lid(Lid {
            row: RowSpec::default(),
        }),
    ];
    if let Some(rate) = damping {
        effects.push(EffectSpec::Damping(Damping {
            rate,
            angular_rate: None,
        }));
    }
    // Keep the paper's placement density: the cell height scales with the number of grains
    // (at least 12 d, so that small test packs still fit between the walls).
    let height = (1.0 + 160.0 * grains_per_species as f64 / 2000.0).max(12.0);
    SceneSpec {
        name: format!("lammps-peer-{}", 2 * grains_per_species),
        seed: 12345,
        units: Default::default(),
        cell: CellSpec {
            width: 60.0,
            height,
        },
        grains: GrainsSpec::random(vec![
            SpeciesSpec {
                diameter: 1.0,
                mass: 1.0,
                count: grains_per_species,
            },
            SpeciesSpec {
                diameter: 1.4,
                mass: 1.0,
                count: grains_per_species,
            },
        ]),
        contact: Default::default(),
        effects,
        integration: IntegrationSpec {
            skin: BENCH_SKIN,
            ..Default::default()
        },
        run: RunSpec::default(),
    }
}

/// Where the settled pack of `grains_per_species` is cached, relative to the working directory
/// (the workspace root for `cargo run` and `cargo bench`).
pub fn default_cache(grains_per_species: usize) -> std::path::PathBuf {
    std::path::PathBuf::from(format!(
        "target/bench-cache/peer-settled-{}.snap",
        2 * grains_per_species
    ))
}

/// Settle the peer scene into a static pack: fall and settle under velocity damping at the
/// default dt, then return the world without damping at the benchmark's dt. With `cache`, the
/// settled snapshot is read from there if present and written there otherwise.
pub fn settled_world(
    grains_per_species: usize,
    threads: usize,
    cache: Option<&Path>,
) -> Result<World> {
    let snapshot = match cache.filter(|p| p.exists()).map(Snapshot::load) {
        Some(Ok(s)) => s,
        _ => {
            let scene = Scene::from_spec(peer_scene(grains_per_species, Some(0.5)))?;
            let mut world = World::new(&scene)?;
            world.set_threads(threads)?;
            world.relax(1e-8, 1.0, 200.0)?;
            let bench = Scene::from_spec(peer_scene(grains_per_species, None))?;
            let mut snapshot = world.snapshot();
            snapshot.config.effects = bench.config.effects;
            snapshot.config.timestep.dt = BENCH_DT;
            if let Some(path) = cache {
                if let Some(dir) = path.parent() {
                    let _ = std::fs::create_dir_all(dir);
                }
                snapshot.save(path)?;
            }
            snapshot
        }
    };
    let mut world = World::restore(snapshot)?;
    world.set_threads(threads)?;
    world.recompute_forces()?;
    Ok(world)
}

/// Timing of the step on a world: the median over segments, in ns per particle-step (all disks,
/// grains and wall particles, as LAMMPS counts atom-steps).
#[derive(Debug, Clone)]
pub struct StepTiming {
    /// Disks in the world (grains + wall particles).
    pub particles: usize,
    /// Mobile grains.
    pub grains: usize,
    /// Steps per segment.
    pub steps_per_segment: u64,
    /// ns per particle-step of each segment.
    pub segments_ns_per_particle_step: Vec<f64>,
    /// Median over segments.
    pub ns_per_particle_step: f64,
}

/// Time `segments` runs of `steps` steps each, with the stages timed ([`World::timers`]).
pub fn time_steps(world: &mut World, steps: u64, segments: usize) -> Result<StepTiming> {
    world.time_stages();
    let particles = world.state().particles.len();
    let mut per = Vec::with_capacity(segments);
    for _ in 0..segments.max(1) {
        let started = std::time::Instant::now();
        world.run_steps(steps)?;
        let ns = started.elapsed().as_secs_f64() * 1e9;
        per.push(ns / (steps as f64 * particles as f64));
    }
    let median = quartiles(per.clone())[1];
    Ok(StepTiming {
        particles,
        grains: world.state().particles.n_grains,
        steps_per_segment: steps,
        segments_ns_per_particle_step: per,
        ns_per_particle_step: median,
    })
}

/// The same pack with friction and rotation switched off: for measuring what those effects cost
/// on identical geometry (the frictionless world stores no springs and no spins).
pub fn without_friction(world: &World) -> Result<World> {
    let mut s = world.snapshot();
    s.config.effects.friction = false;
    s.config.effects.rotation = false;
    s.config.law.mu = 0.0;
    let p = &mut s.state.particles;
    p.omega = Vec::new();
    p.torque = Vec::new();
    p.inv_inertia = Vec::new();
    s.list.history = Vec::new();
    let mut w = World::restore(s)?;
    w.recompute_forces()?;
    Ok(w)
}

/// What one effect costs on a pack: its step time with the effect as the scene has it, and
/// with the effect switched (off where the scene has it, on where it does not).
#[derive(Debug, Clone, PartialEq)]
pub struct EffectCost {
    /// The effect.
    pub effect: &'static str,
    /// Whether the scene has it.
    pub present: bool,
    /// ns per particle-step of the pack as it is (median of its segments).
    pub as_is_ns: f64,
    /// ns per particle-step with the effect switched (median of its segments).
    pub switched_ns: f64,
    /// What the effect costs, as a fraction of the step without it, (with − without)/without,
    /// from each pair of adjacent segments: the median and the quartiles over the pairs (the
    /// quartiles say how much of it is the machine's noise).
    pub cost_fraction: [f64; 3],
}

impl EffectCost {
    /// The median cost fraction, (with − without)/without.
    pub fn cost_fraction(&self) -> f64 {
        self.cost_fraction[1]
    }
}

/// The median and the quartiles of `v` (not empty).
fn quartiles(mut v: Vec<f64>) -> [f64; 3] {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    [at(0.25), at(0.5), at(0.75)]
}

/// `world`'s pack with one effect switched: friction (with rotation, which needs it: the
/// springs, spins and torques dropped, μ = 0), rotation alone, gravity, or damping (rate 0.5
/// where the scene has none).
fn switched(world: &World, effect: &str) -> Result<World> {
    if effect == "friction and rotation" {
        return without_friction(world);
    }
    let mut s = world.snapshot();
    let e = &mut s.config.effects;
    match effect {
        "rotation" => {
            e.rotation = false;
            let p = &mut s.state.particles;
            p.omega = Vec::new();
            p.torque = Vec::new();
            p.inv_inertia = Vec::new();
        }
        "gravity" => e.gravity = e.gravity.xor(Some([0.0, -1.0])),
        "damping" => {
            e.damping = e.damping.xor(Some(crate::effects::damping::DampingRates {
                rate: 0.5,
                angular_rate: 0.5,
            }));
        }
        _ => {}
    }
    let mut w = World::restore(s)?;
    w.recompute_forces()?;
    Ok(w)
}

/// What each switchable effect costs on `world`'s pack (friction with rotation, rotation alone,
/// gravity, damping): `segments` runs of `steps` steps of the pack as it is and of the switched
/// pack, alternated, so that a drift of the machine's speed falls on both alike.
///
/// The pack is held still (dt = 0): every stage does its full work, on the same contacts in
/// every segment and in both worlds. Stepping it instead would measure the pack's response
/// too: a pack that loses its weight or its friction opens and closes contacts, and the step's
/// cost follows the contacts, not the effect's own arithmetic. Friction and rotation are only
/// switched off (a frictionless pack has no μ to switch on). Walls, the piston and the periodic
/// boundary are not flags but geometry: their cost is their particles', which the per-particle
/// time counts.
pub fn effect_costs(world: &World, steps: u64, segments: usize) -> Result<Vec<EffectCost>> {
    let e = world.config().effects;
    let candidates = [
        ("friction and rotation", e.friction),
        ("rotation", e.rotation),
        ("gravity", e.gravity.is_some()),
        ("damping", e.damping.is_some()),
    ];
    let mut still = world.snapshot();
    still.config.timestep.dt = 0.0;
    still.config.dt_from_load = None;
    let still = World::restore(still)?;
    let mut out = Vec::new();
    for (effect, present) in candidates {
        if !present && matches!(effect, "friction and rotation" | "rotation") {
            continue;
        }
        let mut as_is = World::restore(still.snapshot())?;
        as_is.recompute_forces()?;
        let mut other = switched(&still, effect)?;
        let (mut a, mut b, mut pairs) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..segments.max(1) {
            let t_as_is = time_steps(&mut as_is, steps, 1)?.ns_per_particle_step;
            let t_other = time_steps(&mut other, steps, 1)?.ns_per_particle_step;
            let (with, without) = if present {
                (t_as_is, t_other)
            } else {
                (t_other, t_as_is)
            };
            a.push(t_as_is);
            b.push(t_other);
            pairs.push(with / without - 1.0);
        }
        out.push(EffectCost {
            effect,
            present,
            as_is_ns: quartiles(a)[1],
            switched_ns: quartiles(b)[1],
            cost_fraction: quartiles(pairs),
        });
    }
    Ok(out)
}

/// One stage's time on one thread and on several, from alternated segments
/// ([`thread_speedup`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StageSpeedup {
    /// `step` (the whole step, by the wall clock) or a stage of [`crate::world::StageTimers`]:
    /// `grains`, `walls`, `neighbours`, `contacts`.
    pub stage: &'static str,
    /// Seconds in the stage over all segments on one thread,
    pub one_thread_s: f64,
    /// and on the threads asked.
    pub threads_s: f64,
    /// One thread's time over the threads' time, from each pair of adjacent segments: the
    /// quartiles and the median over the pairs (NaN where no segment on N threads took
    /// measurable time).
    pub speedup: [f64; 3],
}

/// Each stage's speed-up on `threads` workers over one: `segments` runs of `steps` steps of
/// `world`'s pack on one thread and on `threads`, alternated, so that a drift of the machine's
/// speed falls on both alike. Both worlds start from the same state, and a run is the same bit
/// for bit on any number of threads, so every segment pair does exactly the same work.
pub fn thread_speedup(
    world: &World,
    threads: usize,
    steps: u64,
    segments: usize,
) -> Result<Vec<StageSpeedup>> {
    const STAGES: [&str; 5] = ["step", "grains", "walls", "neighbours", "contacts"];
    let seconds = |w: &World, wall: f64| {
        let t = w.timers();
        [
            wall,
            t.grains.as_secs_f64(),
            t.walls.as_secs_f64(),
            t.neighbors.as_secs_f64(),
            t.contacts.as_secs_f64(),
        ]
    };
    let mut worlds = [
        World::restore(world.snapshot())?,
        World::restore(world.snapshot())?,
    ];
    worlds[0].set_threads(1)?;
    worlds[1].set_threads(threads)?;
    for w in &mut worlds {
        w.time_stages();
    }
    // Per world, per segment, per stage: seconds.
    let mut per: [Vec<[f64; 5]>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..segments.max(1) {
        for (w, times) in worlds.iter_mut().zip(per.iter_mut()) {
            let before = seconds(w, 0.0);
            let started = std::time::Instant::now();
            w.run_steps(steps)?;
            let after = seconds(w, started.elapsed().as_secs_f64());
            times.push(std::array::from_fn(|k| {
                after[k] - if k == 0 { 0.0 } else { before[k] }
            }));
        }
    }
    Ok(STAGES
        .iter()
        .enumerate()
        .map(|(k, &stage)| {
            let [one, many] = [&per[0], &per[1]].map(|t| t.iter().map(|s| s[k]).sum::<f64>());
            // A segment whose stage took no measurable time on N threads gives no ratio.
            let ratios: Vec<f64> = per[0]
                .iter()
                .zip(&per[1])
                .filter(|(_, b)| b[k] > 0.0)
                .map(|(a, b)| a[k] / b[k])
                .collect();
            StageSpeedup {
                stage,
                one_thread_s: one,
                threads_s: many,
                speedup: if ratios.is_empty() {
                    [f64::NAN; 3]
                } else {
                    quartiles(ratios)
                },
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_switchable_effect_is_timed_against_the_same_pack() {
        // The peer scene at 20 + 20 disks: friction, rotation and gravity on, damping off.
        let world = settled_world(20, 1, None).unwrap();
        let costs = effect_costs(&world, 20, 3).unwrap();
        let names: Vec<(&str, bool)> = costs.iter().map(|c| (c.effect, c.present)).collect();
        assert_eq!(
            names,
            [
                ("friction and rotation", true),
                ("rotation", true),
                ("gravity", true),
                ("damping", false)
            ]
        );
        for c in &costs {
            assert!(c.as_is_ns > 0.0 && c.switched_ns > 0.0, "{c:?}");
            assert!(c.cost_fraction().is_finite(), "{c:?}");
        }
    }
}
