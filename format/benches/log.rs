//! Criterion benchmarks of the log: writing the 10 kHz displacement stream in batches of 1, 10,
//! 100 and 1000 samples per message, and reading a file back. Before timing, it prints the file
//! size per minute of recording for each batch size (what the batch size is chosen by).
#![expect(clippy::unwrap_used)]
#![allow(missing_docs)]

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shearcell_format::messages::DisplacementBatch;
use shearcell_format::{read_log, LogOptions, LogWriter};

const RATE_HZ: f64 = 10_000.0;
/// Seconds of device time per written file (shorter under `cargo test`).
const SECONDS: usize = if cfg!(debug_assertions) { 1 } else { 10 };

/// A capacitive sensor's signal: a slow dilation oscillation plus noise, quantised to the
/// sensor's 10 nm resolution (deterministic pseudo-noise).
fn signal(k: usize) -> f64 {
    let t = k as f64 / RATE_HZ;
    let noise =
        ((k as u64).wrapping_mul(2862933555777941757) >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
    let metres = 2e-5 * (2.0 * std::f64::consts::PI * 0.5 * t).sin() + 2e-7 * noise;
    (metres / 1e-8).round() * 1e-8
}

fn write_file(path: &std::path::Path, batch: usize) -> u64 {
    let mut w = LogWriter::create(
        path,
        LogOptions {
            flush_interval: Duration::from_secs(1),
            ..LogOptions::default()
        },
    )
    .unwrap();
    let total = SECONDS * RATE_HZ as usize;
    let mut k = 0;
    while k < total {
        let n = batch.min(total - k);
        let message = DisplacementBatch {
            t_s: k as f64 / RATE_HZ,
            sample_rate_hz: RATE_HZ,
            displacement_m: (k..k + n).map(signal).collect(),
        };
        w.log(&message).unwrap();
        k += n;
    }
    w.finish().unwrap();
    std::fs::metadata(path).unwrap().len()
}

fn log(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.mcap");
    for batch in [1, 10, 100, 1000] {
        let bytes = write_file(&path, batch);
        eprintln!(
            "batch {batch:>4}: {:.2} MB per minute of 10 kHz displacement, {:.0} MB per hour",
            bytes as f64 / 1e6 * 60.0 / SECONDS as f64,
            bytes as f64 / 1e6 * 3600.0 / SECONDS as f64
        );
    }
    let samples = (SECONDS * RATE_HZ as usize) as u64;
    let mut group = c.benchmark_group("log");
    group.sample_size(10);
    group.throughput(Throughput::Elements(samples));
    for batch in [1, 100] {
        group.bench_with_input(
            BenchmarkId::new("write_displacement", batch),
            &batch,
            |b, &batch| b.iter(|| write_file(&path, batch)),
        );
    }
    write_file(&path, 100);
    group.bench_function("read_displacement_batch_100", |b| {
        b.iter(|| read_log(&path).unwrap().messages.len())
    });
    group.finish();
}

criterion_group!(benches, log);
criterion_main!(benches);
