//! The serial frames: round trips through COBS and the CRC; every corruption detected; the stream
//! resyncs after garbage and bursts; sequence gaps counted; and random input, in pieces of any
//! size, never panics the decoder or grows its buffer (a bounded-time fuzz run; the cargo-fuzz
//! target in daq/fuzz runs the same property for as long as one likes).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearcell_daq::serial::frame::{
    cobs_decode, cobs_encode, crc32, Decoded, Decoder, Fault, Frame, Kind, Sequences, MAX_FRAME,
};

fn frame(seq: u16, payload: Vec<u8>) -> Frame {
    Frame {
        kind: Kind::Sample,
        device: 3,
        sequence: seq,
        time_us: 1_234_567_890_123,
        payload,
    }
}

fn decode_all(bytes: &[u8]) -> Vec<Decoded> {
    let mut d = Decoder::default();
    let mut out = Vec::new();
    d.push(bytes, &mut out);
    out
}

#[test]
fn crc32_is_the_ieee_check_value() {
    // The standard check value of CRC-32/ISO-HDLC (zlib's crc32).
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

#[test]
fn frames_round_trip_whatever_their_payload() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // Zeros, 0xFF runs, the 254-byte COBS group boundary, the maximum size.
    let mut payloads = vec![
        vec![],
        vec![0; 10],
        vec![0xFF; 600],
        (0..=255).collect::<Vec<u8>>(),
        vec![7; 254],
        vec![7; 253],
        vec![0; MAX_FRAME - 17],
    ];
    for _ in 0..200 {
        let n = rng.gen_range(0..MAX_FRAME - 17);
        payloads.push((0..n).map(|_| rng.gen()).collect());
    }
    for (k, p) in payloads.into_iter().enumerate() {
        let f = frame(k as u16, p);
        let wire = f.encode();
        assert_eq!(wire.iter().filter(|&&b| b == 0).count(), 1, "one delimiter");
        assert_eq!(decode_all(&wire), vec![Decoded::Frame(f)]);
    }
    // COBS alone.
    for data in [vec![], vec![0], vec![1, 0, 2], vec![0xAB; 255]] {
        let mut enc = Vec::new();
        cobs_encode(&data, &mut enc);
        assert!(!enc.contains(&0));
        assert_eq!(cobs_decode(&enc), Some(data));
    }
}

#[test]
fn every_single_bit_flip_is_caught_and_the_next_frame_still_arrives() {
    let f = frame(9, (0..40).collect());
    let wire = f.encode();
    let next = frame(10, vec![1, 2, 3]);
    for byte in 0..wire.len() - 1 {
        for bit in 0..8 {
            let mut bad = wire.clone();
            bad[byte] ^= 1 << bit;
            let mut stream = bad.clone();
            stream.extend(next.encode());
            let out = decode_all(&stream);
            // Never the corrupted frame; always the next one, whole.
            assert!(
                !out.contains(&Decoded::Frame(f.clone())),
                "byte {byte} bit {bit}"
            );
            assert_eq!(
                out.last(),
                Some(&Decoded::Frame(next.clone())),
                "byte {byte} bit {bit}"
            );
            assert!(out[..out.len() - 1]
                .iter()
                .all(|d| matches!(d, Decoded::Fault(_))));
        }
    }
}

#[test]
fn garbage_bursts_resync_and_sequence_gaps_are_counted() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut stream = Vec::new();
    let mut sent = Vec::new();
    for seq in 0..100u16 {
        if seq % 10 == 5 {
            // A burst of garbage (zeros included) between frames.
            stream.extend((0..rng.gen_range(1..300)).map(|_| rng.gen::<u8>()));
            stream.push(0);
        }
        if seq % 17 == 3 {
            continue; // a dropped frame
        }
        let f = frame(seq, vec![seq as u8; 8]);
        stream.extend(f.encode());
        sent.push(f);
    }
    let mut d = Decoder::default();
    let mut out = Vec::new();
    // In pieces of random size, as a serial port delivers.
    let mut at = 0;
    while at < stream.len() {
        let n = rng.gen_range(1..64).min(stream.len() - at);
        d.push(&stream[at..at + n], &mut out);
        at += n;
    }
    let frames: Vec<Frame> = out
        .iter()
        .filter_map(|o| match o {
            Decoded::Frame(f) => Some(f.clone()),
            Decoded::Fault(_) => None,
        })
        .collect();
    // Garbage may by chance end in a valid frame only with a 2^-32 CRC collision.
    assert_eq!(frames, sent);
    let mut seqs = Sequences::default();
    for f in &frames {
        seqs.check(f.device, f.sequence);
    }
    let dropped = (0..100u16).filter(|s| s % 17 == 3).count() as u64;
    assert_eq!(seqs.missing, dropped);
    assert_eq!(seqs.gaps, dropped);
    // The sequence wraps without a gap.
    let mut w = Sequences::default();
    assert_eq!(w.check(1, u16::MAX), 0);
    assert_eq!(w.check(1, 0), 0);
    assert_eq!(w.check(1, 2), 1);
}

#[test]
fn overlong_and_short_blocks_are_faults_not_frames() {
    let mut long = vec![1u8; 5000];
    long.push(0);
    assert_eq!(decode_all(&long), vec![Decoded::Fault(Fault::Long)]);
    assert_eq!(
        decode_all(&[3, 1, 2, 0]),
        vec![Decoded::Fault(Fault::Short(2))]
    );
    let mut other_version = frame(1, vec![]).encode();
    // Re-encode with version 2 and a matching CRC.
    let mut raw = cobs_decode(&other_version[..other_version.len() - 1]).unwrap();
    raw[0] = 2;
    let n = raw.len();
    let crc = crc32(&raw[..n - 4]).to_le_bytes();
    raw[n - 4..].copy_from_slice(&crc);
    other_version.clear();
    cobs_encode(&raw, &mut other_version);
    other_version.push(0);
    assert_eq!(
        decode_all(&other_version),
        vec![Decoded::Fault(Fault::Version(2))]
    );
}

#[test]
fn random_input_never_panics_the_decoder_nor_grows_it() {
    // A bounded-time fuzz run: 2 s of random streams (random bytes, bytes biased to 0 and 0xFF,
    // mangled valid frames), fed in random pieces.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
    let mut frames = 0usize;
    let mut rounds = 0usize;
    while std::time::Instant::now() < deadline {
        rounds += 1;
        let mut bytes: Vec<u8> = match rounds % 3 {
            0 => (0..rng.gen_range(0..4096)).map(|_| rng.gen()).collect(),
            1 => (0..rng.gen_range(0..4096))
                .map(|_| match rng.gen_range(0..4) {
                    0 => 0,
                    1 => 0xFF,
                    _ => rng.gen(),
                })
                .collect(),
            _ => {
                let mut v = frame(
                    rng.gen(),
                    (0..rng.gen_range(0..300)).map(|_| rng.gen()).collect(),
                )
                .encode();
                for _ in 0..rng.gen_range(0..4) {
                    let i = rng.gen_range(0..v.len());
                    v[i] = rng.gen();
                }
                v
            }
        };
        bytes.push(0);
        let mut d = Decoder::default();
        let mut out = Vec::new();
        let mut at = 0;
        while at < bytes.len() {
            let n = rng.gen_range(1..512).min(bytes.len() - at);
            d.push(&bytes[at..at + n], &mut out);
            assert!(d.buffered() <= MAX_FRAME + MAX_FRAME / 254 + 2);
            at += n;
        }
        frames += out
            .iter()
            .filter(|o| matches!(o, Decoded::Frame(_)))
            .count();
        let _ = cobs_decode(&bytes);
        let _ = Frame::parse(&bytes);
    }
    assert!(rounds > 100, "{rounds} rounds");
    // Only unmangled frames can decode (the 1-in-4 of the third kind left intact, mostly).
    assert!(frames <= rounds);
}

#[test]
fn random_payloads_never_panic_and_what_decodes_encodes_back_the_same() {
    // A bounded-time fuzz run of the payload decoder: frames of every kind and device with
    // random payloads (short ones, where the valid lengths are). A payload that decodes must be
    // the encoding of what it decoded to: no two payloads mean the same message.
    use shearcell_daq::serial::payload::Message;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let kinds = [
        Kind::Sample,
        Kind::Command,
        Kind::Response,
        Kind::Hello,
        Kind::HelloAck,
        Kind::Event,
    ];
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(1);
    let (mut rounds, mut decoded) = (0usize, 0usize);
    while std::time::Instant::now() < deadline {
        rounds += 1;
        let len = if rng.gen_bool(0.8) {
            rng.gen_range(0..24)
        } else {
            rng.gen_range(0..900)
        };
        let f = Frame {
            kind: kinds[rng.gen_range(0..kinds.len())],
            device: rng.gen_range(0..8),
            sequence: rng.gen(),
            time_us: rng.gen(),
            payload: (0..len).map(|_| rng.gen_range(0..8)).collect(),
        };
        if let Ok(Some(m)) = Message::decode(&f) {
            decoded += 1;
            assert_eq!(m.frame(f.device, f.sequence, f.time_us), f, "{m:?}");
        }
    }
    assert!(
        rounds > 1000 && decoded > 100,
        "{rounds} rounds, {decoded} decoded"
    );
}
