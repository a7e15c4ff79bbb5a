//! Frames of the serial rig protocol (docs/rig-protocol.md): COBS-encoded (by the `cobs` crate),
//! delimited by a zero byte, each carrying a version, a kind, a device, a sequence number, the
//! device's timestamp, a payload and a CRC-32 (by `crc32fast`). The decoder is sans-I/O: bytes
//! in, frames and faults out; it resyncs on the next delimiter after any garbage, and no input
//! makes it panic or grow without bound.

/// Protocol version carried by every frame.
pub const VERSION: u8 = 1;
/// The longest frame accepted, bytes before COBS (header, payload, CRC).
pub const MAX_FRAME: usize = 1024;
/// Header bytes: version, kind, device, sequence (u16), timestamp (u64).
pub const HEADER: usize = 13;
/// CRC bytes.
pub const CRC: usize = 4;

/// What a frame is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A measurement from a device.
    Sample = 1,
    /// A command to a device.
    Command = 2,
    /// A device's answer to a command.
    Response = 3,
    /// The version handshake, station → rig.
    Hello = 4,
    /// The handshake's answer, rig → station.
    HelloAck = 5,
    /// An event the rig reports unasked (a limit switch, a fault).
    Event = 6,
}

impl Kind {
    fn from_u8(v: u8) -> Option<Kind> {
        Some(match v {
            1 => Kind::Sample,
            2 => Kind::Command,
            3 => Kind::Response,
            4 => Kind::Hello,
            5 => Kind::HelloAck,
            6 => Kind::Event,
            _ => return None,
        })
    }
}

/// One frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// What it is.
    pub kind: Kind,
    /// Which device (docs/rig-protocol.md: 0 controller, 1 stage, 2 force gauge, 3 displacement
    /// sensor, 4 clamps, 5 shear drive).
    pub device: u8,
    /// Per device and direction, wrapping.
    pub sequence: u16,
    /// The device's clock, µs since it started.
    pub time_us: u64,
    /// Kind- and device-specific content.
    pub payload: Vec<u8>,
}

/// Why bytes between two delimiters are not a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// The COBS encoding is broken.
    Cobs,
    /// Too short to hold a header and a CRC.
    Short(usize),
    /// Longer than [`MAX_FRAME`]: skipped to the next delimiter.
    Long,
    /// The CRC does not match.
    Crc,
    /// Another protocol version.
    Version(u8),
    /// An unknown kind.
    Kind(u8),
}

/// CRC-32 (IEEE 802.3, reflected, as zlib's), from the maintained `crc32fast`.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// COBS-encode `data` (no zero byte in the result), from the maintained `cobs` crate. A
/// trailing full group (254 bytes without a zero) is not followed by an empty one, as the
/// original COBS paper has it; the decoder takes either form.
pub fn cobs_encode(data: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.resize(start + cobs::max_encoding_length(data.len()), 0);
    // The room is the crate's bound for this length, so the encoding always fits.
    let n = cobs::encode(data, &mut out[start..]);
    out.truncate(start + n);
}

/// COBS-decode one encoded block (without its delimiter); None if it is not valid COBS (a
/// group running past the end, a zero inside, an empty block).
pub fn cobs_decode(data: &[u8]) -> Option<Vec<u8>> {
    // The crate would stop at a zero and call what came before a frame: a block has none.
    if data.contains(&0) {
        return None;
    }
    cobs::decode_vec(data).ok()
}

impl Frame {
    /// The frame on the wire: COBS, then the delimiter.
    pub fn encode(&self) -> Vec<u8> {
        let mut raw = Vec::with_capacity(HEADER + self.payload.len() + CRC);
        raw.push(VERSION);
        raw.push(self.kind as u8);
        raw.push(self.device);
        raw.extend_from_slice(&self.sequence.to_le_bytes());
        raw.extend_from_slice(&self.time_us.to_le_bytes());
        raw.extend_from_slice(&self.payload);
        let crc = crc32(&raw);
        raw.extend_from_slice(&crc.to_le_bytes());
        let mut out = Vec::with_capacity(cobs::max_encoding_length(raw.len()) + 1);
        cobs_encode(&raw, &mut out);
        out.push(0);
        out
    }

    /// Parse the COBS-decoded bytes of one frame.
    pub fn parse(raw: &[u8]) -> Result<Frame, Fault> {
        if raw.len() < HEADER + CRC {
            return Err(Fault::Short(raw.len()));
        }
        let (body, crc) = raw.split_at(raw.len() - CRC);
        let expected = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if crc32(body) != expected {
            return Err(Fault::Crc);
        }
        if body[0] != VERSION {
            return Err(Fault::Version(body[0]));
        }
        let kind = Kind::from_u8(body[1]).ok_or(Fault::Kind(body[1]))?;
        let mut t = [0u8; 8];
        t.copy_from_slice(&body[5..13]);
        Ok(Frame {
            kind,
            device: body[2],
            sequence: u16::from_le_bytes([body[3], body[4]]),
            time_us: u64::from_le_bytes(t),
            payload: body[HEADER..].to_vec(),
        })
    }
}

/// What the decoder makes of the bytes it is given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decoded {
    /// A whole, checked frame.
    Frame(Frame),
    /// Bytes between delimiters that were not a frame (the stream resyncs after them).
    Fault(Fault),
}

/// The receiving side: bytes in any pieces, frames and faults out.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buffer: Vec<u8>,
    /// Skipping an overlong block to the next delimiter.
    skipping: bool,
}

impl Decoder {
    /// Bytes held for the frame in progress (bounded by [`MAX_FRAME`] and its COBS overhead).
    pub fn buffered(&self) -> usize {
        self.buffer.len()
    }

    /// Feed bytes; every frame or fault they complete goes to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Decoded>) {
        // The encoded frame is at most MAX_FRAME + its COBS overhead.
        let limit = MAX_FRAME + MAX_FRAME / 254 + 2;
        for &b in bytes {
            if b == 0 {
                if self.skipping {
                    out.push(Decoded::Fault(Fault::Long));
                } else if !self.buffer.is_empty() {
                    out.push(match cobs_decode(&self.buffer) {
                        Some(raw) if raw.len() > MAX_FRAME => Decoded::Fault(Fault::Long),
                        Some(raw) => match Frame::parse(&raw) {
                            Ok(f) => Decoded::Frame(f),
                            Err(e) => Decoded::Fault(e),
                        },
                        None => Decoded::Fault(Fault::Cobs),
                    });
                }
                self.buffer.clear();
                self.skipping = false;
            } else if !self.skipping {
                self.buffer.push(b);
                if self.buffer.len() > limit {
                    self.buffer.clear();
                    self.skipping = true;
                }
            }
        }
    }
}

/// Per-device sequence checking: each frame's number should follow the last one's.
#[derive(Debug, Clone)]
pub struct Sequences {
    last: [Option<u16>; 256],
    /// Frames missing (the sum of the gaps).
    pub missing: u64,
    /// Gaps seen.
    pub gaps: u64,
}

impl Default for Sequences {
    fn default() -> Self {
        Sequences {
            last: [None; 256],
            missing: 0,
            gaps: 0,
        }
    }
}

impl Sequences {
    /// Check a frame's number; returns how many frames are missing before it (0: none).
    pub fn check(&mut self, device: u8, sequence: u16) -> u16 {
        let slot = &mut self.last[usize::from(device)];
        let missing = match *slot {
            Some(last) => sequence.wrapping_sub(last).wrapping_sub(1),
            None => 0,
        };
        *slot = Some(sequence);
        if missing > 0 {
            self.gaps += 1;
            self.missing += u64::from(missing);
        }
        missing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoded(data: &[u8]) -> Vec<u8> {
        let mut out = vec![0xAA];
        cobs_encode(data, &mut out);
        out.split_off(1)
    }

    #[test]
    fn cobs_is_the_papers_encoding() {
        // The examples of Cheshire and Baker's COBS (as Wikipedia lists them), appended to
        // what `out` held.
        assert_eq!(encoded(&[]), [0x01]);
        assert_eq!(encoded(&[0x00]), [0x01, 0x01]);
        assert_eq!(encoded(&[0x00, 0x00]), [0x01, 0x01, 0x01]);
        assert_eq!(
            encoded(&[0x11, 0x22, 0x00, 0x33]),
            [0x03, 0x11, 0x22, 0x02, 0x33]
        );
        assert_eq!(
            encoded(&[0x11, 0x00, 0x00, 0x00]),
            [0x02, 0x11, 0x01, 0x01, 0x01]
        );
        let run: Vec<u8> = (1..=254).collect();
        let mut want = vec![0xFF];
        want.extend(&run);
        assert_eq!(encoded(&run), want);
        let run: Vec<u8> = (1..=255).collect();
        let mut want = vec![0xFF];
        want.extend(1..=254);
        want.extend([0x02, 0xFF]);
        assert_eq!(encoded(&run), want);
    }

    #[test]
    fn cobs_decodes_a_trailing_empty_group_too() {
        // The hand-written encoder the crate replaced ended a full last group with 0x01:
        // frames so encoded still decode, to the same bytes.
        let run = vec![7u8; 254];
        let mut old = vec![0xFF];
        old.extend(&run);
        old.push(0x01);
        assert_eq!(cobs_decode(&old), Some(run.clone()));
        assert_eq!(cobs_decode(&encoded(&run)), Some(run));
        // Not COBS: empty, a group past the end, a zero inside.
        assert_eq!(cobs_decode(&[]), None);
        assert_eq!(cobs_decode(&[0x05, 1, 2]), None);
        assert_eq!(cobs_decode(&[0x03, 1, 0, 2]), None);
    }
}
