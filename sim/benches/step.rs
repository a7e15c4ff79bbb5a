//! Criterion benchmark of the DEM step on the LAMMPS peer scene (shared/peers/lammps): 4000
//! grains + glued walls, settled dense pack, μ = 0.5, g = 1, dt = 1e-4, skin 0.3; 1 and 2 threads,
//! the scalar contact loop on 1 thread, and the same pack without friction (what an absent
//! effect saves). Under `cargo test` (debug assertions) a 400-grain pack keeps the setup short.
#![expect(clippy::unwrap_used)]
#![allow(missing_docs)]

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use shearcell_sim::bench_scene;
use shearcell_sim::contact::ContactKernel;

const GRAINS_PER_SPECIES: usize = if cfg!(debug_assertions) { 200 } else { 2000 };
const STEPS: u64 = 100;

/// The same cache `shearcell bench step` uses (benches run in the crate's folder).
fn cache() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(bench_scene::default_cache(GRAINS_PER_SPECIES))
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for threads in [1, 2] {
        let mut world =
            bench_scene::settled_world(GRAINS_PER_SPECIES, threads, Some(&cache())).unwrap();
        group.throughput(Throughput::Elements(
            STEPS * world.state().particles.len() as u64,
        ));
        group.bench_function(format!("peer_{threads}_thread"), |b| {
            b.iter(|| world.run_steps(STEPS).unwrap())
        });
    }
    let mut world = bench_scene::settled_world(GRAINS_PER_SPECIES, 1, Some(&cache())).unwrap();
    // The scalar contact loop on the same pack (the default runs SIMD lanes where the CPU can).
    world.set_contact_kernel(ContactKernel::Scalar);
    group.bench_function("peer_scalar_kernel_1_thread", |b| {
        b.iter(|| world.run_steps(STEPS).unwrap())
    });
    world.set_contact_kernel(ContactKernel::fastest());
    let mut frictionless = bench_scene::without_friction(&world).unwrap();
    group.bench_function("peer_frictionless_1_thread", |b| {
        b.iter(|| frictionless.run_steps(STEPS).unwrap())
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = step
}
criterion_main!(benches);
