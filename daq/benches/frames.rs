//! Criterion benchmarks of the serial frames: encoding and decoding the displacement sensor's
//! stream (frames of 100 samples, docs/rig-protocol.md) and, as the COBS worst cases, payloads of
//! all zeros and of no zeros at all. The decoder is fed in 64-byte pieces, as a serial port
//! delivers. It chose the `cobs` crate over the hand-written COBS it replaced: on a loaded
//! 2-core machine (per frame of 418 payload bytes) the crate encodes in 0.4 µs where the
//! hand-written code took 0.8–1.0 µs, and decodes in 1.4–1.8 µs against 1.1–3.2 µs (slower only
//! for payloads without a zero, by 0.3 µs). The station reads about 150 frames a second.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shearcell_daq::serial::frame::{Decoded, Decoder, Frame, Kind};

/// Frames per measured stream (fewer under `cargo test`).
const FRAMES: usize = if cfg!(debug_assertions) { 10 } else { 1000 };

fn payloads() -> [(&'static str, Vec<u8>); 3] {
    // 100 displacement samples of 4 bytes plus a count, as the sensor's frames carry them.
    let sensor: Vec<u8> = (0..418u32)
        .map(|k| (k.wrapping_mul(2_654_435_761) >> 24) as u8)
        .collect();
    [
        ("sensor", sensor),
        ("zeros", vec![0; 418]),
        ("no_zeros", vec![0xA5; 418]),
    ]
}

fn frame(sequence: u16, payload: &[u8]) -> Frame {
    Frame {
        kind: Kind::Sample,
        device: 3,
        sequence,
        time_us: 1_000 * u64::from(sequence),
        payload: payload.to_vec(),
    }
}

fn frames(c: &mut Criterion) {
    let mut group = c.benchmark_group("frames");
    for (name, payload) in payloads() {
        let frames: Vec<Frame> = (0..FRAMES).map(|k| frame(k as u16, &payload)).collect();
        let wire: Vec<u8> = frames.iter().flat_map(Frame::encode).collect();
        group.throughput(Throughput::Elements(FRAMES as u64));
        group.bench_with_input(BenchmarkId::new("encode", name), &frames, |b, frames| {
            b.iter(|| frames.iter().map(|f| f.encode().len()).sum::<usize>())
        });
        group.bench_with_input(BenchmarkId::new("decode", name), &wire, |b, wire| {
            b.iter(|| {
                let mut d = Decoder::default();
                let mut out = Vec::with_capacity(FRAMES);
                for piece in wire.chunks(64) {
                    d.push(piece, &mut out);
                }
                assert!(matches!(out.last(), Some(Decoded::Frame(_))));
                out.len()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frames);
criterion_main!(benches);
