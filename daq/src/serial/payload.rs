//! The payloads of the rig protocol's frames (docs/rig-protocol.md), typed: samples, commands,
//! responses, events and the handshake, each with its encoding and a checked decoding (a
//! payload of the wrong length is an error naming what was expected, never a panic).

use super::frame::{Frame, Kind};

/// The device bytes.
pub mod device {
    /// The controller itself (handshake, e-stop, watchdog).
    pub const CONTROLLER: u8 = 0;
    /// The compression stage.
    pub const STAGE: u8 = 1;
    /// The force gauge of the compression boundary.
    pub const GAUGE: u8 = 2;
    /// The capacitive displacement sensor.
    pub const SENSOR: u8 = 3;
    /// The electromagnetic clamps of both boundaries.
    pub const CLAMPS: u8 = 4;
    /// The stepper shear drive.
    pub const DRIVE: u8 = 5;
    /// Every device a protocol run needs.
    pub const ALL: [u8; 5] = [STAGE, GAUGE, SENSOR, CLAMPS, DRIVE];

    /// The device's name, as rig.toml and messages spell it.
    pub fn name(device: u8) -> &'static str {
        match device {
            CONTROLLER => "controller",
            STAGE => "stage",
            GAUGE => "gauge",
            SENSOR => "sensor",
            CLAMPS => "clamps",
            DRIVE => "drive",
            _ => "unknown device",
        }
    }

    /// The device of a name.
    pub(crate) fn from_name(name: &str) -> Option<u8> {
        ALL.into_iter().find(|&d| self::name(d) == name)
    }
}

/// Why a device refused a command: the optional byte after a refusal's status (protocol 1.1), so
/// that the station can say which interlock holds instead of a bare status.
pub mod reason {
    /// The station's e-stop command holds every motion stopped (until `release`).
    pub const ESTOP_COMMAND: u8 = 1;
    /// The e-stop button on the cell holds every motion stopped.
    pub const ESTOP_BUTTON: u8 = 2;
    /// The stage stopped at its soft travel limits and holds every motion stopped.
    pub const SOFT_LIMIT: u8 = 3;
    /// A hard limit switch holds every motion stopped.
    pub const HARD_LIMIT: u8 = 4;
    /// The controller's watchdog (the station went quiet) holds every motion stopped.
    pub const WATCHDOG: u8 = 5;
    /// An argument is outside what the device can do.
    pub const ARGUMENT: u8 = 6;

    /// The reason in words.
    pub fn words(code: u8) -> String {
        match code {
            ESTOP_COMMAND => "the station's e-stop holds every motion stopped".to_string(),
            ESTOP_BUTTON => "the e-stop button on the cell holds every motion stopped".to_string(),
            SOFT_LIMIT => {
                "the stage stopped at its soft travel limits and holds every motion stopped"
                    .to_string()
            }
            HARD_LIMIT => "a hard limit switch holds every motion stopped".to_string(),
            WATCHDOG => {
                "the controller's watchdog tripped (no frame from the station) and holds every motion stopped"
                    .to_string()
            }
            ARGUMENT => "an argument is outside what the device can do".to_string(),
            other => format!("reason code {other}, which this station does not know"),
        }
    }
}

/// The sample geometry a controller may announce in answer to `describe` (protocol 1.1): a
/// simulated rig knows its pack; a real controller answers none. Field codes are 1-based
/// indices into [`sample::FIELDS`], rig.toml's `[sample]` names.
pub mod sample {
    use super::PayloadError;

    /// The fields, as rig.toml's `[sample]` spells them, in SI units.
    pub const FIELDS: [&str; 4] = [
        "grain_area_m2",
        "free_width_m",
        "gap_offset_m",
        "friction_coefficient",
    ];

    /// `u8 n, n × { u8 field, f64 value }`.
    pub fn encode(fields: &[(u8, f64)]) -> Vec<u8> {
        let mut out = vec![fields.len().min(255) as u8];
        for (code, value) in fields.iter().take(255) {
            out.push(*code);
            out.extend_from_slice(&value.to_le_bytes());
        }
        out
    }

    /// The announced fields (an empty answer announces none); codes this station does not know
    /// are dropped.
    pub fn decode(results: &[u8]) -> Result<Vec<(u8, f64)>, PayloadError> {
        let Some((&n, mut rest)) = results.split_first() else {
            return Ok(Vec::new());
        };
        let mut fields = Vec::new();
        for _ in 0..n {
            let Some((&code, tail)) = rest.split_first() else {
                return Err(PayloadError(
                    "describe: the sample geometry ends short".into(),
                ));
            };
            let Some((value, tail)) = tail.split_first_chunk::<8>() else {
                return Err(PayloadError(
                    "describe: the sample geometry ends short".into(),
                ));
            };
            rest = tail;
            if (1..=FIELDS.len()).contains(&usize::from(code)) {
                fields.push((code, f64::from_le_bytes(*value)));
            }
        }
        if !rest.is_empty() {
            return Err(PayloadError(format!(
                "describe: {} bytes after the sample geometry",
                rest.len()
            )));
        }
        Ok(fields)
    }

    /// The name of a field code.
    pub fn name(code: u8) -> &'static str {
        usize::from(code)
            .checked_sub(1)
            .and_then(|i| FIELDS.get(i))
            .copied()
            .unwrap_or("unknown field")
    }
}

/// A payload that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PayloadError(pub String);

/// One device's measurement, in the units on the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reading {
    /// Stage position, nm.
    StageNm(i64),
    /// Force per length on the compression boundary, µN/m.
    GaugeUnPerM(i32),
    /// Consecutive displacement samples, nm, the first at the frame's time.
    DisplacementNm(Vec<i32>),
    /// Clamp bits: 0 compression boundary, 1 shear boundary.
    Clamps(u8),
    /// Shear belt speed, nm/s.
    DriveNmPerS(i32),
}

/// What a command asks of a device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// Stage: move to a position at a speed.
    MoveTo {
        /// Target, nm.
        position_nm: i64,
        /// Speed, nm/s.
        speed_nm_per_s: u32,
    },
    /// Stage: one quasi-static step.
    Step {
        /// Step, nm (negative closes the gap).
        step_nm: i32,
    },
    /// Stage: stop now (and leave force feedback).
    Stop,
    /// Stage: travel limits the controller enforces itself.
    SoftLimits {
        /// Lower limit, nm.
        min_nm: i64,
        /// Upper limit, nm.
        max_nm: i64,
    },
    /// Stage: force feedback. Whenever the stage is at rest, step by `step_nm` towards the
    /// target while the gauge reads outside `band`, at most one step per step / speed.
    HoldForce {
        /// Gauge target, µN/m.
        target_un_per_m: i32,
        /// Dead band half-width, µN/m.
        band_un_per_m: i32,
        /// Step, nm.
        step_nm: i32,
        /// Step rate as a speed, nm/s.
        speed_nm_per_s: i32,
    },
    /// Clamps: engage (bit set) or release.
    SetClamps {
        /// Bit 0 compression boundary, bit 1 shear boundary.
        bits: u8,
    },
    /// Shear drive: belt speed (0 stops).
    SetSpeed {
        /// nm/s.
        speed_nm_per_s: i32,
    },
    /// Controller: stop every motion and hold it stopped until `Release`.
    EStop,
    /// Controller: leave the e-stop.
    Release,
    /// Controller: stop all motion when no frame comes from the station for this long.
    Watchdog {
        /// ms (0 disarms).
        timeout_ms: u16,
    },
    /// Controller: nothing but a frame from the station, for the controller's watchdog.
    Heartbeat,
    /// Controller: answer with what it knows of the sample (protocol 1.1; a 1.0 controller
    /// answers unknown opcode).
    Describe,
}

impl Op {
    /// The device the command is for.
    pub fn device(&self) -> u8 {
        match self {
            Op::MoveTo { .. }
            | Op::Step { .. }
            | Op::Stop
            | Op::SoftLimits { .. }
            | Op::HoldForce { .. } => device::STAGE,
            Op::SetClamps { .. } => device::CLAMPS,
            Op::SetSpeed { .. } => device::DRIVE,
            Op::EStop | Op::Release | Op::Watchdog { .. } | Op::Heartbeat | Op::Describe => {
                device::CONTROLLER
            }
        }
    }

    fn opcode(&self) -> u8 {
        match self {
            Op::MoveTo { .. } | Op::SetClamps { .. } | Op::SetSpeed { .. } | Op::EStop => 1,
            Op::Step { .. } | Op::Release => 2,
            Op::Stop | Op::Watchdog { .. } => 3,
            Op::SoftLimits { .. } | Op::Heartbeat => 4,
            Op::HoldForce { .. } | Op::Describe => 5,
        }
    }

    /// The command in words and SI units, for messages (`hold_force (target 1.000 N/m, …)`).
    pub fn describe(&self) -> String {
        let um = |nm: f64| nm * 1e-3;
        match *self {
            Op::MoveTo {
                position_nm,
                speed_nm_per_s,
            } => format!(
                "move_to ({:.6} m at {:.3} µm/s)",
                position_nm as f64 * 1e-9,
                um(f64::from(speed_nm_per_s))
            ),
            Op::Step { step_nm } => format!("step ({:.3} µm)", um(f64::from(step_nm))),
            Op::Stop => "stop".to_string(),
            Op::SoftLimits { min_nm, max_nm } => format!(
                "set_soft_limits ([{:.6}, {:.6}] m)",
                min_nm as f64 * 1e-9,
                max_nm as f64 * 1e-9
            ),
            Op::HoldForce {
                target_un_per_m,
                band_un_per_m,
                step_nm,
                speed_nm_per_s,
            } => format!(
                "hold_force (target {:.3} N/m, band ±{:.3} N/m, steps of {:.3} µm at {:.3} µm/s)",
                f64::from(target_un_per_m) * 1e-6,
                f64::from(band_un_per_m) * 1e-6,
                um(f64::from(step_nm)),
                um(f64::from(speed_nm_per_s))
            ),
            Op::SetClamps { bits } => format!(
                "set clamps (compression boundary {}, shear boundary {})",
                if bits & 1 == 1 { "clamped" } else { "released" },
                if bits & 2 == 2 { "clamped" } else { "released" }
            ),
            Op::SetSpeed { speed_nm_per_s } => {
                format!("set_speed ({:.6} m/s)", f64::from(speed_nm_per_s) * 1e-9)
            }
            Op::EStop => "e_stop".to_string(),
            Op::Release => "release".to_string(),
            Op::Watchdog { timeout_ms } => format!("watchdog ({timeout_ms} ms)"),
            Op::Heartbeat => "heartbeat".to_string(),
            Op::Describe => "describe".to_string(),
        }
    }

    fn encode_args(&self, out: &mut Vec<u8>) {
        match *self {
            Op::MoveTo {
                position_nm,
                speed_nm_per_s,
            } => {
                out.extend_from_slice(&position_nm.to_le_bytes());
                out.extend_from_slice(&speed_nm_per_s.to_le_bytes());
            }
            Op::Step { step_nm } => out.extend_from_slice(&step_nm.to_le_bytes()),
            Op::SoftLimits { min_nm, max_nm } => {
                out.extend_from_slice(&min_nm.to_le_bytes());
                out.extend_from_slice(&max_nm.to_le_bytes());
            }
            Op::HoldForce {
                target_un_per_m,
                band_un_per_m,
                step_nm,
                speed_nm_per_s,
            } => {
                for v in [target_un_per_m, band_un_per_m, step_nm, speed_nm_per_s] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            Op::SetClamps { bits } => out.push(bits),
            Op::SetSpeed { speed_nm_per_s } => out.extend_from_slice(&speed_nm_per_s.to_le_bytes()),
            Op::Watchdog { timeout_ms } => out.extend_from_slice(&timeout_ms.to_le_bytes()),
            Op::Stop | Op::EStop | Op::Release | Op::Heartbeat | Op::Describe => {}
        }
    }

    /// The operation of `device`'s `opcode`; `None` when the device has no such opcode.
    fn decode(device: u8, opcode: u8, r: &mut Reader<'_>) -> Result<Option<Op>, PayloadError> {
        use device::*;
        Ok(Some(match (device, opcode) {
            (STAGE, 1) => Op::MoveTo {
                position_nm: r.i64()?,
                speed_nm_per_s: r.u32()?,
            },
            (STAGE, 2) => Op::Step { step_nm: r.i32()? },
            (STAGE, 3) => Op::Stop,
            (STAGE, 4) => Op::SoftLimits {
                min_nm: r.i64()?,
                max_nm: r.i64()?,
            },
            (STAGE, 5) => Op::HoldForce {
                target_un_per_m: r.i32()?,
                band_un_per_m: r.i32()?,
                step_nm: r.i32()?,
                speed_nm_per_s: r.i32()?,
            },
            (CLAMPS, 1) => Op::SetClamps { bits: r.u8()? },
            (DRIVE, 1) => Op::SetSpeed {
                speed_nm_per_s: r.i32()?,
            },
            (CONTROLLER, 1) => Op::EStop,
            (CONTROLLER, 2) => Op::Release,
            (CONTROLLER, 3) => Op::Watchdog {
                timeout_ms: r.u16()?,
            },
            (CONTROLLER, 4) => Op::Heartbeat,
            (CONTROLLER, 5) => Op::Describe,
            _ => return Ok(None),
        }))
    }
}

/// A response's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Done.
    Done = 0,
    /// Accepted and running (an event says when it is done).
    Accepted = 1,
    /// Refused: an argument out of range.
    OutOfRange = 2,
    /// Refused: an interlock (the e-stop) holds.
    Interlock = 3,
    /// Refused: no such opcode on this device.
    UnknownOpcode = 4,
    /// Refused: busy.
    Busy = 5,
}

impl Status {
    fn from_u8(v: u8) -> Result<Status, PayloadError> {
        Ok(match v {
            0 => Status::Done,
            1 => Status::Accepted,
            2 => Status::OutOfRange,
            3 => Status::Interlock,
            4 => Status::UnknownOpcode,
            5 => Status::Busy,
            _ => {
                return Err(PayloadError(format!(
                    "response status {v}, expected 0 to 5"
                )))
            }
        })
    }

    /// Whether the command was carried out (or is being).
    pub fn ok(self) -> bool {
        matches!(self, Status::Done | Status::Accepted)
    }

    /// The status in words, as docs/rig-protocol.md defines it.
    pub fn words(self) -> &'static str {
        match self {
            Status::Done => "done",
            Status::Accepted => "accepted and running",
            Status::OutOfRange => "refused: an argument out of range",
            Status::Interlock => {
                "refused: an interlock (an e-stop or a limit) holds every motion stopped"
            }
            Status::UnknownOpcode => "refused: unknown opcode",
            Status::Busy => "refused: busy",
        }
    }
}

/// Something the controller reports unasked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The stage is at its target.
    Arrived,
    /// The stage reached a soft limit and stopped.
    SoftLimit,
    /// A hard limit switch closed.
    HardLimit,
    /// A device measured outside its range.
    OverRange {
        /// Which device.
        device: u8,
    },
    /// The e-stop engaged.
    EStop {
        /// 0 a command, 1 the button.
        source: u8,
    },
    /// The controller's watchdog stopped all motion.
    Watchdog,
}

/// A device's answer in the handshake.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceInfo {
    /// Which device.
    pub device: u8,
    /// Its firmware version.
    pub firmware: u16,
    /// Capability bits (none defined in version 1).
    pub capabilities: u32,
}

/// A frame's content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Message {
    /// A measurement.
    Sample(Reading),
    /// A command, with the station's id.
    Command {
        /// Echoed by the response; the controller executes an id once.
        id: u16,
        /// What to do.
        op: Op,
    },
    /// The answer to command `id`.
    Response {
        /// The command's id.
        id: u16,
        /// What became of it.
        status: Status,
        /// What follows the status (protocol 1.1, optional): a refusal's [`reason`] byte, or
        /// `describe`'s [`sample`] geometry; empty from a 1.0 controller.
        results: Vec<u8>,
    },
    /// The station's handshake: the protocol version and the devices it expects.
    Hello {
        /// Protocol version.
        version: u8,
        /// Devices expected.
        devices: Vec<u8>,
    },
    /// The controller's answer.
    HelloAck {
        /// Protocol version.
        version: u8,
        /// The devices present.
        devices: Vec<DeviceInfo>,
    },
    /// Unasked news.
    Event(Event),
}

impl Message {
    /// The frame carrying this message from `device`.
    pub fn frame(&self, device: u8, sequence: u16, time_us: u64) -> Frame {
        let mut payload = Vec::new();
        let kind = match self {
            Message::Sample(reading) => {
                match reading {
                    Reading::StageNm(v) => payload.extend_from_slice(&v.to_le_bytes()),
                    Reading::GaugeUnPerM(v) | Reading::DriveNmPerS(v) => {
                        payload.extend_from_slice(&v.to_le_bytes())
                    }
                    Reading::DisplacementNm(values) => {
                        payload.push(values.len().min(255) as u8);
                        for v in values.iter().take(255) {
                            payload.extend_from_slice(&v.to_le_bytes());
                        }
                    }
                    Reading::Clamps(bits) => payload.push(*bits),
                }
                Kind::Sample
            }
            Message::Command { id, op } => {
                payload.extend_from_slice(&id.to_le_bytes());
                payload.push(op.opcode());
                op.encode_args(&mut payload);
                Kind::Command
            }
            Message::Response {
                id,
                status,
                results,
            } => {
                payload.extend_from_slice(&id.to_le_bytes());
                payload.push(*status as u8);
                payload.extend_from_slice(results);
                Kind::Response
            }
            Message::Hello { version, devices } => {
                payload.push(*version);
                payload.push(devices.len() as u8);
                payload.extend_from_slice(devices);
                Kind::Hello
            }
            Message::HelloAck { version, devices } => {
                payload.push(*version);
                payload.push(devices.len() as u8);
                for d in devices {
                    payload.push(d.device);
                    payload.extend_from_slice(&d.firmware.to_le_bytes());
                    payload.extend_from_slice(&d.capabilities.to_le_bytes());
                }
                Kind::HelloAck
            }
            Message::Event(event) => {
                match *event {
                    Event::Arrived => payload.push(1),
                    Event::SoftLimit => payload.push(2),
                    Event::HardLimit => payload.push(3),
                    Event::OverRange { device } => payload.extend_from_slice(&[4, device]),
                    Event::EStop { source } => payload.extend_from_slice(&[5, source]),
                    Event::Watchdog => payload.push(6),
                }
                Kind::Event
            }
        };
        Frame {
            kind,
            device,
            sequence,
            time_us,
            payload,
        }
    }

    /// The message a frame carries. A command for an opcode its device does not have decodes
    /// to `Ok(None)`: the controller answers it with [`Status::UnknownOpcode`].
    pub fn decode(frame: &Frame) -> Result<Option<Message>, PayloadError> {
        let what = format!("{:?} frame from {}", frame.kind, device::name(frame.device));
        let mut r = Reader {
            bytes: &frame.payload,
            what: &what,
        };
        let message = match frame.kind {
            Kind::Sample => Message::Sample(match frame.device {
                device::STAGE => Reading::StageNm(r.i64()?),
                device::GAUGE => Reading::GaugeUnPerM(r.i32()?),
                device::SENSOR => {
                    let k = r.u8()?;
                    Reading::DisplacementNm((0..k).map(|_| r.i32()).collect::<Result<_, _>>()?)
                }
                device::CLAMPS => Reading::Clamps(r.u8()?),
                device::DRIVE => Reading::DriveNmPerS(r.i32()?),
                d => {
                    return Err(PayloadError(format!(
                        "a sample from device {d}, which has none"
                    )))
                }
            }),
            Kind::Command => {
                let id = r.u16()?;
                let opcode = r.u8()?;
                match Op::decode(frame.device, opcode, &mut r)? {
                    Some(op) => Message::Command { id, op },
                    None => return Ok(None),
                }
            }
            Kind::Response => Message::Response {
                id: r.u16()?,
                status: Status::from_u8(r.u8()?)?,
                results: r.rest(),
            },
            Kind::Hello => {
                let version = r.u8()?;
                let n = r.u8()?;
                Message::Hello {
                    version,
                    devices: (0..n).map(|_| r.u8()).collect::<Result<_, _>>()?,
                }
            }
            Kind::HelloAck => {
                let version = r.u8()?;
                let n = r.u8()?;
                let devices = (0..n)
                    .map(|_| {
                        Ok(DeviceInfo {
                            device: r.u8()?,
                            firmware: r.u16()?,
                            capabilities: r.u32()?,
                        })
                    })
                    .collect::<Result<_, PayloadError>>()?;
                Message::HelloAck { version, devices }
            }
            Kind::Event => Message::Event(match r.u8()? {
                1 => Event::Arrived,
                2 => Event::SoftLimit,
                3 => Event::HardLimit,
                4 => Event::OverRange { device: r.u8()? },
                5 => Event::EStop { source: r.u8()? },
                6 => Event::Watchdog,
                code => {
                    return Err(PayloadError(format!(
                        "{what}: event code {code}, expected 1 to 6"
                    )))
                }
            }),
        };
        r.end()?;
        Ok(Some(message))
    }
}

/// Little-endian fields off a payload, each read checked against its length.
struct Reader<'a> {
    bytes: &'a [u8],
    what: &'a str,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], PayloadError> {
        if self.bytes.len() < N {
            return Err(PayloadError(format!(
                "{}: payload ends {} bytes short",
                self.what,
                N - self.bytes.len()
            )));
        }
        let (head, rest) = self.bytes.split_at(N);
        self.bytes = rest;
        let mut out = [0u8; N];
        out.copy_from_slice(head);
        Ok(out)
    }
    fn u8(&mut self) -> Result<u8, PayloadError> {
        Ok(self.take::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, PayloadError> {
        Ok(u16::from_le_bytes(self.take()?))
    }
    fn u32(&mut self) -> Result<u32, PayloadError> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    fn i32(&mut self) -> Result<i32, PayloadError> {
        Ok(i32::from_le_bytes(self.take()?))
    }
    fn i64(&mut self) -> Result<i64, PayloadError> {
        Ok(i64::from_le_bytes(self.take()?))
    }
    /// Whatever is left.
    fn rest(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.bytes).to_vec()
    }
    fn end(&self) -> Result<(), PayloadError> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(PayloadError(format!(
                "{}: {} bytes after the payload",
                self.what,
                self.bytes.len()
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(device: u8, m: Message) {
        let frame = m.frame(device, 7, 123);
        let parsed = Frame::parse(
            &crate::serial::frame::cobs_decode(&frame.encode()[..frame.encode().len() - 1])
                .unwrap_or_default(),
        )
        .map_err(|f| format!("{f:?}"));
        assert_eq!(parsed, Ok(frame.clone()));
        assert_eq!(Message::decode(&frame), Ok(Some(m)));
    }

    #[test]
    fn every_message_round_trips() {
        use device::*;
        round_trip(STAGE, Message::Sample(Reading::StageNm(-12_345_678_901)));
        round_trip(GAUGE, Message::Sample(Reading::GaugeUnPerM(300_000_000)));
        round_trip(
            SENSOR,
            Message::Sample(Reading::DisplacementNm(vec![1, -2, 3])),
        );
        round_trip(CLAMPS, Message::Sample(Reading::Clamps(3)));
        round_trip(DRIVE, Message::Sample(Reading::DriveNmPerS(-5)));
        for op in [
            Op::MoveTo {
                position_nm: -9,
                speed_nm_per_s: 10,
            },
            Op::Step { step_nm: -1000 },
            Op::Stop,
            Op::SoftLimits {
                min_nm: -1,
                max_nm: 2,
            },
            Op::HoldForce {
                target_un_per_m: 1,
                band_un_per_m: 2,
                step_nm: 3,
                speed_nm_per_s: 4,
            },
            Op::SetClamps { bits: 1 },
            Op::SetSpeed { speed_nm_per_s: 77 },
            Op::EStop,
            Op::Release,
            Op::Watchdog { timeout_ms: 500 },
            Op::Heartbeat,
            Op::Describe,
        ] {
            round_trip(op.device(), Message::Command { id: 42, op });
        }
        round_trip(
            STAGE,
            Message::Response {
                id: 3,
                status: Status::Busy,
                results: vec![],
            },
        );
        round_trip(
            STAGE,
            Message::Response {
                id: 4,
                status: Status::Interlock,
                results: vec![reason::SOFT_LIMIT],
            },
        );
        round_trip(
            CONTROLLER,
            Message::Hello {
                version: 1,
                devices: ALL.to_vec(),
            },
        );
        round_trip(
            CONTROLLER,
            Message::HelloAck {
                version: 1,
                devices: vec![DeviceInfo {
                    device: 1,
                    firmware: 2,
                    capabilities: 3,
                }],
            },
        );
        for e in [
            Event::Arrived,
            Event::SoftLimit,
            Event::HardLimit,
            Event::OverRange { device: 2 },
            Event::EStop { source: 1 },
            Event::Watchdog,
        ] {
            round_trip(CONTROLLER, Message::Event(e));
        }
    }

    #[test]
    fn the_sample_geometry_round_trips_and_bad_ones_are_errors() {
        let fields = [(1, 0.46), (2, 0.6), (3, 0.0), (4, 0.5)];
        assert_eq!(
            sample::decode(&sample::encode(&fields)),
            Ok(fields.to_vec())
        );
        assert_eq!(
            sample::decode(&[]),
            Ok(vec![]),
            "a controller that announces none"
        );
        // An unknown field is dropped, a short one is an error.
        assert_eq!(sample::decode(&sample::encode(&[(9, 1.0)])), Ok(vec![]));
        let mut short = sample::encode(&fields);
        short.pop();
        assert!(sample::decode(&short).is_err_and(|e| e.0.contains("short")));
        assert_eq!(sample::name(3), "gap_offset_m");
        assert_eq!(sample::name(0), "unknown field");
    }

    #[test]
    fn commands_and_refusals_read_in_words() {
        let op = Op::HoldForce {
            target_un_per_m: 1_000_000,
            band_un_per_m: 500_000,
            step_nm: 1000,
            speed_nm_per_s: 10_000,
        };
        assert_eq!(
            op.describe(),
            "hold_force (target 1.000 N/m, band ±0.500 N/m, steps of 1.000 µm at 10.000 µm/s)"
        );
        assert!(reason::words(reason::SOFT_LIMIT).contains("soft travel limits"));
        assert!(reason::words(77).contains("77"));
        assert!(Status::Interlock.words().contains("interlock"));
    }

    #[test]
    fn short_long_and_unknown_payloads_are_errors() {
        let mut f = Message::Sample(Reading::StageNm(5)).frame(device::STAGE, 0, 0);
        f.payload.pop();
        assert!(Message::decode(&f).is_err_and(|e| e.0.contains("short")));
        f.payload.extend_from_slice(&[0, 0]);
        assert!(Message::decode(&f).is_err_and(|e| e.0.contains("after the payload")));
        let cmd = Message::Command {
            id: 1,
            op: Op::Stop,
        }
        .frame(device::CLAMPS, 0, 0);
        assert_eq!(Message::decode(&cmd), Ok(None), "clamps have no opcode 3");
        let mut sensor = Message::Sample(Reading::DisplacementNm(vec![1, 2])).frame(3, 0, 0);
        sensor.payload[0] = 3;
        assert!(Message::decode(&sensor).is_err());
    }
}
