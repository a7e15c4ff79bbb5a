//! Fuzz the serial frame and payload decoders: any bytes, in any pieces, decode without a panic
//! and with a bounded buffer. Run: `cargo install cargo-fuzz && cd daq/fuzz && cargo +nightly fuzz run frame_decoder`.
//! The tests run the same property for a bounded time on every build (daq/tests/frames.rs).
#![no_main]

use libfuzzer_sys::fuzz_target;
use shearcell_daq::serial::frame::{cobs_decode, Decoded, Decoder, Frame, MAX_FRAME};
use shearcell_daq::serial::payload::Message;

fuzz_target!(|data: &[u8]| {
    // The first byte picks the piece size, the rest is the stream.
    let Some((&piece, stream)) = data.split_first() else {
        return;
    };
    let piece = usize::from(piece).max(1);
    let mut d = Decoder::default();
    let mut out = Vec::new();
    for chunk in stream.chunks(piece) {
        d.push(chunk, &mut out);
        assert!(d.buffered() <= MAX_FRAME + MAX_FRAME / 254 + 2);
    }
    // Whatever frames come out, their payloads decode or are refused, never panic; and a
    // payload that decodes is the encoding of its message.
    for decoded in out {
        if let Decoded::Frame(f) = decoded {
            if let Ok(Some(m)) = Message::decode(&f) {
                assert_eq!(m.frame(f.device, f.sequence, f.time_us), f);
            }
        }
    }
    let _ = cobs_decode(stream);
    let _ = Frame::parse(stream);
});
