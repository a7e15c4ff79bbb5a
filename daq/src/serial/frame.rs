//! Frames of the serial rig protocol (docs/rig-protocol.md): COBS-encoded, delimited by a zero
//! byte, each carrying a version, a kind, a device, a sequence number, the device's timestamp, a
//! payload and a CRC-32. The decoder is sans-I/O: bytes in, frames and faults out; it resyncs on
//! the next delimiter after any garbage, and no input makes it panic or grow without bound.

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

/// COBS-encode `data` (no zero byte in the result).
pub fn cobs_encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0);
    let mut code = 1u8;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
}

/// COBS-decode one encoded block (without its delimiter); None if it is not valid COBS.
pub fn cobs_decode(data: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(data.len());
    let mut i = 0;
    while i < data.len() {
        let code = usize::from(data[i]);
        let end = i + code;
        if code == 0 || end > data.len() {
            return None;
        }
        let block = &data[i + 1..end];
        if block.contains(&0) {
            return None;
        }
        out.extend_from_slice(block);
        i = end;
        // A group shorter than 254 bytes stood for a zero, unless it ends the frame.
        if code < 0xFF && i < data.len() {
            out.push(0);
        }
    }
    Some(out)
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
        let mut out = Vec::with_capacity(raw.len() + raw.len() / 254 + 2);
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
