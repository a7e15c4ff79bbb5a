//! The simulated rig behind a pseudo-terminal (`shearcell simrig`): the controllers' firmware
//! emulated over a simulated [`Rig`], speaking the rig protocol on the master side of a pty
//! whose slave is reached through a symlink, so the station cannot tell it from the cell. The
//! rig's clock is the controller's; it runs paced to the wall clock (or faster, or unpaced).
//! Faults are injected on a schedule of the rig's clock, for demonstrations and tests.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use serialport::{SerialPort, TTYPort};

use super::config::{PortPlan, SampleConfig};
use super::frame::{Decoded, Decoder, Frame, Kind, VERSION};
use super::payload::{device, reason, sample, DeviceInfo, Event, Message, Op, Reading, Status};
use crate::error::{DaqError, Result};
use crate::run::rig::{Rig, Sample};

/// The rig's clock advances in chunks of this, s (one displacement frame).
const CHUNK_S: f64 = 0.01;

/// Firmware version the simulated devices report.
const FIRMWARE: u16 = 1;

/// Frames from the station that a link's reader holds for the controller. The controller takes
/// them all at every turn of its loop (each 10 ms chunk of the rig's clock), and the station
/// sends a heartbeat every quarter of the watchdog time and a few commands a phase: 64 frames are
/// seconds of its traffic, so the queue fills only while the controller is held up (a `freeze`)
/// or the station floods. Then a frame is dropped and counted
/// ([`ServeSummary::received_dropped`]), as a controller's receive buffer overruns: the station
/// sends a command twice before it gives up on it, and its watchdog and sequence numbers cover the
/// rest. Blocking instead would stop reading the pty and then stall the station's writes, which a
/// serial line without flow control never does.
const RECEIVE_QUEUE: usize = 64;

/// One fault, at a time of the rig's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledFault {
    /// When, s of the rig's clock.
    pub at_s: f64,
    /// What.
    pub fault: Fault,
}

/// The faults `--faults` can inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// This many random bytes on the line.
    Garbage(usize),
    /// One byte flipped in each of the next this many frames.
    Corrupt(usize),
    /// The next this many displacement frames are not sent.
    Drop(usize),
    /// Nothing sent (and the rig stopped) for this long, s of wall time.
    Freeze(f64),
    /// The port closes (an unplug) and comes back after this long, s of wall time.
    Hangup(f64),
    /// One displacement sample far outside the sensor's range, and the event.
    Range,
    /// One gauge reading of 2000 N/m.
    OverPressure,
    /// From now on, commands are carried out but never answered (a controller whose replies
    /// are lost), while the samples stream on.
    Mute,
    /// The handshake is never answered (at any time: the controller is mute from the start).
    Silent,
    /// The e-stop button on the cell is pressed: every motion stopped, the event sent.
    Button,
}

/// Parse a fault schedule: `KIND@T[:ARG],…` with T in s of the rig's clock, e.g.
/// `garbage@0.5:64,drop@1:3,freeze@2:0.8,hangup@3:0.2,range@4,overpressure@5,mute@6,silent`.
pub fn parse_faults(spec: &str) -> std::result::Result<Vec<ScheduledFault>, String> {
    let mut faults = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if item == "silent" {
            faults.push(ScheduledFault {
                at_s: 0.0,
                fault: Fault::Silent,
            });
            continue;
        }
        let (kind, rest) = item
            .split_once('@')
            .ok_or_else(|| format!("'{item}': expected KIND@T[:ARG] (or silent)"))?;
        let (at, arg) = match rest.split_once(':') {
            Some((at, arg)) => (at, Some(arg)),
            None => (rest, None),
        };
        let at_s: f64 = at
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| format!("'{item}': the time '{at}' is not a number of seconds ≥ 0"))?;
        let count = |default: usize| match arg {
            None => Ok(default),
            Some(a) => a
                .parse::<usize>()
                .map_err(|_| format!("'{item}': '{a}' is not a count")),
        };
        let seconds = || match arg {
            None => Err(format!("'{item}': give the duration, {kind}@{at}:SECONDS")),
            Some(a) => a
                .parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s >= 0.0)
                .ok_or_else(|| format!("'{item}': '{a}' is not a number of seconds ≥ 0")),
        };
        let fault = match kind {
            "garbage" => Fault::Garbage(count(64)?),
            "corrupt" => Fault::Corrupt(count(1)?),
            "drop" => Fault::Drop(count(1)?),
            "freeze" => Fault::Freeze(seconds()?),
            "hangup" => Fault::Hangup(seconds()?),
            "range" => Fault::Range,
            "overpressure" => Fault::OverPressure,
            "mute" => Fault::Mute,
            "button" => Fault::Button,
            _ => {
                return Err(format!(
                    "'{item}': unknown fault '{kind}'; expected garbage, corrupt, drop, freeze, hangup, range, overpressure, mute, button or silent"
                ))
            }
        };
        faults.push(ScheduledFault { at_s, fault });
    }
    faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    Ok(faults)
}

/// How to serve.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Rig time per wall time: 1 real time, 10 ten times faster, 0 as fast as it goes.
    pub pace: f64,
    /// The fault schedule.
    pub faults: Vec<ScheduledFault>,
    /// Set to stop serving.
    pub stop: Arc<AtomicBool>,
    /// Stop once the rig's clock reaches this, s (default: serve until stopped).
    pub until_s: Option<f64>,
    /// The sample the simulated rig holds, announced in answer to `describe` (protocol 1.1):
    /// the scene's ([`SampleConfig::of_scene`]); `None` announces none.
    pub sample: Option<SampleConfig>,
}

/// What a serving did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ServeSummary {
    /// Frames written.
    pub frames: u64,
    /// Frames from the station dropped because the controller's receive queue was full
    /// ([`RECEIVE_QUEUE`] frames a link).
    pub received_dropped: u64,
    /// Handshakes answered.
    pub handshakes: u64,
    /// Commands carried out or refused.
    pub commands: u64,
    /// Times every motion was stopped (e-stop commands, the watchdog, the soft limits).
    pub motion_stops: u64,
    /// E-stop and stage stop commands carried out (each id once, whatever the links it came on).
    pub stop_commands: u64,
    /// Times the controller's watchdog tripped (the station went quiet).
    pub watchdog_trips: u64,
    /// The rig's clock at the end, s.
    pub end_t_s: f64,
}

/// A pseudo-terminal: the master the controller speaks on, the slave kept open (so that a
/// station closing its side is not a hang-up), and a thread reading what the station sends.
struct Pty {
    master: TTYPort,
    _slave: TTYPort,
    frames: mpsc::Receiver<Frame>,
    /// Cleared when the pty is dropped: its reader thread ends.
    wanted: Arc<AtomicBool>,
}

impl Drop for Pty {
    fn drop(&mut self) {
        self.wanted.store(false, Ordering::SeqCst);
    }
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DaqError + '_ {
    move |source| DaqError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Hand a frame from the station to the controller; a full queue drops it and counts it in
/// `dropped`. False once the controller is gone.
fn forward(tx: &mpsc::SyncSender<Frame>, frame: Frame, dropped: &AtomicU64) -> bool {
    match tx.try_send(frame) {
        Ok(()) => true,
        Err(mpsc::TrySendError::Full(_)) => {
            dropped.fetch_add(1, Ordering::Relaxed);
            true
        }
        Err(mpsc::TrySendError::Disconnected(_)) => false,
    }
}

impl Pty {
    /// A new pty, reachable at `link` (a symlink replaced atomically); frames the controller has
    /// no room for are counted in `dropped`.
    fn open(link: &Path, dropped: Arc<AtomicU64>) -> Result<Pty> {
        let serial = |e: serialport::Error| DaqError::Link {
            message: format!("cannot create a pseudo-terminal: {e}"),
        };
        let (mut master, slave) = TTYPort::pair().map_err(serial)?;
        master.set_timeout(Duration::from_secs(1)).map_err(serial)?;
        let name = slave.name().ok_or_else(|| DaqError::Link {
            message: "the pseudo-terminal has no name".to_string(),
        })?;
        let tmp = PathBuf::from(format!("{}.new", link.display()));
        // Only a link (one a killed simrig left, say) is ever replaced: a file or a device at
        // `link` or at its `.new` is somebody's, and stays.
        for path in [link, tmp.as_path()] {
            if std::fs::symlink_metadata(path).is_ok_and(|m| !m.file_type().is_symlink()) {
                return Err(DaqError::Refused {
                    path: path.display().to_string(),
                    message: "exists and is not a symbolic link; the simulated rig replaces \
                              only a link, so give --link a new path"
                        .to_string(),
                });
            }
        }
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&name, &tmp).map_err(io_error(&tmp))?;
        std::fs::rename(&tmp, link).map_err(io_error(link))?;
        let mut reader = master.try_clone_native().map_err(serial)?;
        let (tx, frames) = mpsc::sync_channel(RECEIVE_QUEUE);
        let wanted = Arc::new(AtomicBool::new(true));
        let still = wanted.clone();
        std::thread::Builder::new()
            .name("simrig-reader".to_string())
            .spawn(move || {
                let mut decoder = Decoder::default();
                let mut decoded = Vec::new();
                let mut buf = [0u8; 1024];
                while still.load(Ordering::SeqCst) {
                    match reader.read(&mut buf) {
                        Ok(0) => return,
                        Ok(n) => decoder.push(&buf[..n], &mut decoded),
                        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                        // No station on the other side yet (or any more): keep listening.
                        Err(_) => std::thread::sleep(Duration::from_millis(20)),
                    }
                    for d in decoded.drain(..) {
                        if let Decoded::Frame(f) = d {
                            if !forward(&tx, f, &dropped) {
                                return;
                            }
                        }
                    }
                }
            })
            .map_err(|source| DaqError::Runtime {
                what: "the simulated rig's reader thread",
                source,
            })?;
        Ok(Pty {
            master,
            _slave: slave,
            frames,
            wanted,
        })
    }
}

/// The emulated controllers.
struct Controller {
    rig: Box<dyn Rig + Send>,
    /// The links served and the devices on each.
    links: Vec<PortPlan>,
    /// Each link's pty (`None` while unplugged).
    ptys: Vec<Option<Pty>>,
    /// The link of the frame being answered.
    reply_to: usize,
    options: ServeOptions,
    next_fault: usize,
    /// Each link's sequence numbers per device: a controller split over several links numbers
    /// its frames on each, as the station checks them on each.
    sequence: Vec<[u16; 256]>,
    /// Answering the handshake and streaming (after a hello on every link, until the watchdog
    /// trips).
    connected: bool,
    /// The links a hello came on: the rig's clock starts when all have, so that every link's
    /// handshake carries the same time (the station starts each port's clock there).
    greeted: Vec<bool>,
    /// Why every motion is held stopped (a [`reason`] code), if it is.
    stopped_by: Option<u8>,
    /// Each device's last command id and its answer: a resend (or a controller command that
    /// came on every link) is answered again, not carried out again.
    executed: std::collections::HashMap<u8, (u16, Status, Vec<u8>)>,
    clamps: u8,
    drive_nm_per_s: i32,
    watchdog: Option<Duration>,
    last_heard: Instant,
    soft_limits_m: Option<[f64; 2]>,
    corrupt: usize,
    drop: usize,
    range: bool,
    overpressure: bool,
    muted: bool,
    silent: bool,
    next_slow_t_s: [f64; 2],
    rng: rand_chacha::ChaCha8Rng,
    summary: ServeSummary,
    /// The wall clock and the rig's clock when pacing was last anchored.
    anchor: (Instant, f64),
    /// When an unplugged port comes back.
    reopen_at: Option<Instant>,
    /// Frames from the station the links' readers had no room for.
    received_dropped: Arc<AtomicU64>,
}

/// Serve `rig` on one link carrying every device (a multiplexing controller).
pub fn serve(rig: Box<dyn Rig + Send>, link: &Path, options: ServeOptions) -> Result<ServeSummary> {
    let plan = PortPlan {
        path: link.display().to_string(),
        devices: device::ALL.to_vec(),
    };
    serve_links(rig, &[plan], options)
}

/// Serve `rig` on these links (one per device, or any split) until `options.stop` is set (or
/// `until_s`), then remove the links.
pub fn serve_links(
    rig: Box<dyn Rig + Send>,
    links: &[PortPlan],
    options: ServeOptions,
) -> Result<ServeSummary> {
    let silent = options.faults.iter().any(|f| f.fault == Fault::Silent);
    let t0 = rig.time_s();
    let received_dropped = Arc::new(AtomicU64::new(0));
    let ptys = links
        .iter()
        .map(|l| Pty::open(Path::new(&l.path), received_dropped.clone()).map(Some))
        .collect::<Result<Vec<_>>>()?;
    let mut c = Controller {
        rig,
        links: links.to_vec(),
        ptys,
        reply_to: 0,
        options,
        next_fault: 0,
        sequence: vec![[0; 256]; links.len()],
        connected: false,
        greeted: vec![false; links.len()],
        stopped_by: None,
        executed: std::collections::HashMap::new(),
        clamps: 0,
        drive_nm_per_s: 0,
        watchdog: None,
        last_heard: Instant::now(),
        soft_limits_m: None,
        corrupt: 0,
        drop: 0,
        range: false,
        overpressure: false,
        muted: false,
        silent,
        next_slow_t_s: [t0, t0],
        rng: rand_chacha::ChaCha8Rng::seed_from_u64(7),
        summary: ServeSummary::default(),
        anchor: (Instant::now(), t0),
        reopen_at: None,
        received_dropped,
    };
    let result = c.run();
    for l in links {
        let _ = std::fs::remove_file(&l.path);
    }
    c.summary.end_t_s = c.rig.time_s();
    c.summary.received_dropped = c.received_dropped.load(Ordering::Relaxed);
    result.map(|()| c.summary)
}

impl Controller {
    fn run(&mut self) -> Result<()> {
        while !self.options.stop.load(Ordering::SeqCst) {
            if self
                .options
                .until_s
                .is_some_and(|until| self.rig.time_s() >= until)
            {
                return Ok(());
            }
            if self.reopen_at.is_some_and(|t| Instant::now() >= t) {
                self.reopen_at = None;
                for (pty, plan) in self.ptys.iter_mut().zip(&self.links) {
                    *pty = Some(Pty::open(
                        Path::new(&plan.path),
                        self.received_dropped.clone(),
                    )?);
                }
                // The station has not been heard while the port was away.
                self.last_heard = Instant::now();
            }
            self.listen()?;
            if !self.connected {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            if let Some(timeout) = self.watchdog {
                if self.last_heard.elapsed() > timeout {
                    // The station is gone: stop, say so, and wait for the next hello.
                    self.stop_motion(reason::WATCHDOG)?;
                    self.summary.watchdog_trips += 1;
                    self.send(device::CONTROLLER, &Message::Event(Event::Watchdog));
                    self.watchdog = None;
                    self.connected = false;
                    self.greeted.fill(false);
                    continue;
                }
            }
            self.inject()?;
            self.step()?;
            self.pace();
        }
        Ok(())
    }

    /// Handle everything the station sent.
    fn listen(&mut self) -> Result<()> {
        for link in 0..self.ptys.len() {
            while let Some(Ok(frame)) = self.ptys[link].as_ref().map(|p| p.frames.try_recv()) {
                self.last_heard = Instant::now();
                self.reply_to = link;
                match frame.kind {
                    Kind::Hello if !self.silent => self.hello(&frame),
                    Kind::Command => self.command(&frame)?,
                    _ => {}
                }
            }
        }
        Ok(())
    }

    fn hello(&mut self, frame: &Frame) {
        let Ok(Some(Message::Hello { devices, .. })) = Message::decode(frame) else {
            return;
        };
        let ack = Message::HelloAck {
            version: VERSION,
            devices: devices
                .iter()
                .filter(|d| self.links[self.reply_to].devices.contains(d))
                .map(|&d| DeviceInfo {
                    device: d,
                    firmware: FIRMWARE,
                    capabilities: 0,
                })
                .collect(),
        };
        self.send(device::CONTROLLER, &ack);
        self.summary.handshakes += 1;
        if !self.connected {
            // A new station: its command ids start again.
            self.executed.clear();
            if let Some(g) = self.greeted.get_mut(self.reply_to) {
                *g = true;
            }
            if self.greeted.iter().all(|&g| g) {
                self.connected = true;
                self.anchor = (Instant::now(), self.rig.time_s());
            }
        }
    }

    fn command(&mut self, frame: &Frame) -> Result<()> {
        let id = match frame.payload.get(..2) {
            Some(b) => u16::from_le_bytes([b[0], b[1]]),
            None => return Ok(()),
        };
        let (status, results) = match self.executed.get(&frame.device) {
            Some((last, status, results)) if *last == id => (*status, results.clone()),
            _ => {
                let answer = match Message::decode(frame) {
                    Ok(Some(Message::Command {
                        op: Op::Heartbeat, ..
                    })) => return Ok(()),
                    Ok(Some(Message::Command { op, .. })) => self.execute(op)?,
                    Ok(_) => (Status::UnknownOpcode, Vec::new()),
                    Err(_) => (Status::OutOfRange, vec![reason::ARGUMENT]),
                };
                self.summary.commands += 1;
                self.executed
                    .insert(frame.device, (id, answer.0, answer.1.clone()));
                answer
            }
        };
        if !self.muted {
            self.send(
                frame.device,
                &Message::Response {
                    id,
                    status,
                    results,
                },
            );
        }
        Ok(())
    }

    /// Carry out a command: its status and results (a refusal's reason, describe's sample).
    fn execute(&mut self, op: Op) -> Result<(Status, Vec<u8>)> {
        let moves = match op {
            Op::HoldForce { .. } | Op::MoveTo { .. } | Op::Step { .. } => true,
            Op::SetSpeed { speed_nm_per_s } => speed_nm_per_s != 0,
            Op::SetClamps { bits } => bits & 1 == 0 && self.clamps & 1 == 1,
            _ => false,
        };
        if let (Some(why), true) = (self.stopped_by, moves) {
            return Ok((Status::Interlock, vec![why]));
        }
        Ok((
            match op {
                Op::HoldForce {
                    target_un_per_m,
                    band_un_per_m,
                    step_nm,
                    speed_nm_per_s,
                } => {
                    let set = self
                        .rig
                        .configure_stage(
                            f64::from(step_nm) * 1e-9,
                            f64::from(band_un_per_m) * 1e-6,
                            f64::from(speed_nm_per_s) * 1e-9,
                        )
                        .and_then(|()| {
                            self.rig
                                .set_pressure_target(f64::from(target_un_per_m) * 1e-6)
                        });
                    if set.is_err() {
                        return Ok((Status::OutOfRange, vec![reason::ARGUMENT]));
                    }
                    Status::Done
                }
                // The simulated stage moves under force feedback only.
                Op::MoveTo { .. } | Op::Step { .. } => Status::UnknownOpcode,
                Op::Stop => {
                    self.summary.stop_commands += 1;
                    self.rig.set_clamp(true)?;
                    Status::Done
                }
                Op::SoftLimits { min_nm, max_nm } => {
                    self.soft_limits_m = Some([min_nm as f64 * 1e-9, max_nm as f64 * 1e-9]);
                    Status::Done
                }
                Op::SetClamps { bits } => {
                    self.rig.set_clamp(bits & 1 == 1)?;
                    self.clamps = bits;
                    self.send_reading(device::CLAMPS, Reading::Clamps(bits));
                    Status::Done
                }
                Op::SetSpeed { speed_nm_per_s } => {
                    self.rig.set_shear_speed(f64::from(speed_nm_per_s) * 1e-9)?;
                    self.drive_nm_per_s = speed_nm_per_s;
                    self.send_reading(device::DRIVE, Reading::DriveNmPerS(speed_nm_per_s));
                    Status::Done
                }
                Op::EStop => {
                    self.summary.stop_commands += 1;
                    self.stop_motion(reason::ESTOP_COMMAND)?;
                    self.send(
                        device::CONTROLLER,
                        &Message::Event(Event::EStop { source: 0 }),
                    );
                    Status::Done
                }
                Op::Release => {
                    self.stopped_by = None;
                    self.rig.set_clamp(self.clamps & 1 == 1)?;
                    Status::Done
                }
                Op::Watchdog { timeout_ms } => {
                    self.watchdog =
                        (timeout_ms > 0).then(|| Duration::from_millis(timeout_ms.into()));
                    Status::Done
                }
                Op::Heartbeat => Status::Done,
                Op::Describe => {
                    let fields = self.options.sample.map(|s| s.fields()).unwrap_or_default();
                    return Ok((Status::Done, sample::encode(&fields)));
                }
            },
            Vec::new(),
        ))
    }

    /// Stop every motion, because of `why` (a [`reason`] code): the drive to 0, the stage
    /// held where it is, until the station's release.
    fn stop_motion(&mut self, why: u8) -> Result<()> {
        self.stopped_by = Some(why);
        self.summary.motion_stops += 1;
        self.rig.set_shear_speed(0.0)?;
        self.drive_nm_per_s = 0;
        self.rig.set_clamp(true)
    }

    /// The faults due now.
    fn inject(&mut self) -> Result<()> {
        let now = self.rig.time_s();
        while let Some(f) = self.options.faults.get(self.next_fault).copied() {
            if f.at_s > now {
                break;
            }
            self.next_fault += 1;
            match f.fault {
                Fault::Garbage(n) => {
                    let bytes: Vec<u8> = (0..n).map(|_| self.rng.gen()).collect();
                    for link in 0..self.links.len() {
                        self.write(link, &bytes);
                    }
                }
                Fault::Corrupt(n) => self.corrupt += n,
                Fault::Drop(n) => self.drop += n,
                Fault::Freeze(s) => {
                    std::thread::sleep(Duration::from_secs_f64(s));
                    self.anchor = (Instant::now(), self.rig.time_s());
                }
                Fault::Hangup(s) => {
                    // The devices run on; what they send meanwhile is lost.
                    for pty in &mut self.ptys {
                        *pty = None;
                    }
                    self.reopen_at = Some(Instant::now() + Duration::from_secs_f64(s));
                }
                Fault::Range => self.range = true,
                Fault::OverPressure => self.overpressure = true,
                Fault::Mute => self.muted = true,
                Fault::Button => {
                    self.stop_motion(reason::ESTOP_BUTTON)?;
                    self.send(
                        device::CONTROLLER,
                        &Message::Event(Event::EStop { source: 1 }),
                    );
                }
                Fault::Silent => {}
            }
        }
        Ok(())
    }

    /// Advance the rig by one chunk and send what it measured.
    fn step(&mut self) -> Result<()> {
        let mut samples = Vec::new();
        self.rig.advance(CHUNK_S, &mut |s| {
            samples.push(s.clone());
            Ok(())
        })?;
        for s in samples {
            match s {
                Sample::Displacement(batch) => {
                    let t_us = (batch.t_s * 1e6).round() as u64;
                    let mut nm: Vec<i32> = batch
                        .displacement_m
                        .iter()
                        .map(|m| {
                            (m * 1e9)
                                .round()
                                .clamp(f64::from(i32::MIN), f64::from(i32::MAX))
                                as i32
                        })
                        .collect();
                    if std::mem::take(&mut self.range) {
                        nm[0] = i32::MAX;
                        self.send(
                            device::CONTROLLER,
                            &Message::Event(Event::OverRange {
                                device: device::SENSOR,
                            }),
                        );
                    }
                    if self.drop > 0 {
                        self.drop -= 1;
                        for seq in &mut self.sequence {
                            let s = &mut seq[usize::from(device::SENSOR)];
                            *s = s.wrapping_add(1);
                        }
                        continue;
                    }
                    self.send_at(
                        device::SENSOR,
                        &Message::Sample(Reading::DisplacementNm(nm)),
                        t_us,
                    );
                }
                Sample::Pressure(p) => {
                    let n_per_m = if std::mem::take(&mut self.overpressure) {
                        2000.0
                    } else {
                        p.pressure_n_per_m
                    };
                    let un = (n_per_m * 1e6)
                        .round()
                        .clamp(f64::from(i32::MIN), f64::from(i32::MAX))
                        as i32;
                    let t_us = (p.t_s * 1e6).round() as u64;
                    self.send_at(
                        device::GAUGE,
                        &Message::Sample(Reading::GaugeUnPerM(un)),
                        t_us,
                    );
                }
                Sample::Stage(s) => {
                    let t_us = (s.t_s * 1e6).round() as u64;
                    let nm = (s.position_m * 1e9).round() as i64;
                    self.send_at(device::STAGE, &Message::Sample(Reading::StageNm(nm)), t_us);
                    if let Some([lo, hi]) = self.soft_limits_m {
                        if !(lo..=hi).contains(&s.position_m) && self.stopped_by.is_none() {
                            self.stop_motion(reason::SOFT_LIMIT)?;
                            self.send(device::STAGE, &Message::Event(Event::SoftLimit));
                        }
                    }
                }
                // The cell has no engine diagnostics and no particle positions.
                Sample::Diagnostics(_) | Sample::Particles(_) | Sample::State(_) => {}
            }
        }
        // Clamps at 1 Hz, the drive at 10 Hz, besides their changes.
        let now = self.rig.time_s();
        if now >= self.next_slow_t_s[0] {
            self.next_slow_t_s[0] = now + 1.0;
            self.send_reading(device::CLAMPS, Reading::Clamps(self.clamps));
        }
        if now >= self.next_slow_t_s[1] {
            self.next_slow_t_s[1] = now + 0.1;
            self.send_reading(device::DRIVE, Reading::DriveNmPerS(self.drive_nm_per_s));
        }
        Ok(())
    }

    /// Sleep until the wall clock catches up with the rig's, at the pace asked for.
    fn pace(&self) {
        if self.options.pace <= 0.0 {
            return;
        }
        let (wall, rig) = self.anchor;
        let due = wall
            + Duration::from_secs_f64(((self.rig.time_s() - rig) / self.options.pace).max(0.0));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }

    fn send_reading(&mut self, d: u8, reading: Reading) {
        self.send(d, &Message::Sample(reading));
    }

    fn send(&mut self, d: u8, message: &Message) {
        let t_us = (self.rig.time_s() * 1e6).round() as u64;
        self.send_at(d, message, t_us);
    }

    fn send_at(&mut self, d: u8, message: &Message, time_us: u64) {
        let corrupt = self.corrupt > 0;
        self.corrupt = self.corrupt.saturating_sub(1);
        // A device's frames go on its link; the controller's answers go back where the
        // question came from, its events everywhere.
        let links: Vec<usize> = match (d, message) {
            (device::CONTROLLER, Message::Event(_)) => (0..self.links.len()).collect(),
            (device::CONTROLLER, _) => vec![self.reply_to],
            _ => (0..self.links.len())
                .filter(|&i| self.links[i].devices.contains(&d))
                .collect(),
        };
        for link in links {
            let Some(seq) = self.sequence.get_mut(link) else {
                continue;
            };
            let seq = &mut seq[usize::from(d)];
            let frame = message.frame(d, *seq, time_us);
            *seq = seq.wrapping_add(1);
            let mut bytes = frame.encode();
            if corrupt {
                let i = bytes.len() / 2;
                bytes[i] ^= 0x10;
            }
            self.write(link, &bytes);
        }
        self.summary.frames += 1;
    }

    /// Write to the station; a station that does not read (none there, or gone) loses the
    /// bytes after the port's timeout, as on a real line.
    fn write(&mut self, link: usize, bytes: &[u8]) {
        if let Some(Some(pty)) = self.ptys.get_mut(link) {
            let _ = pty.master.write_all(bytes);
        }
    }
}

/// The links `shearcell simrig` serves at `link`: one pseudo-terminal carrying every device, or
/// (`per_device`) a folder of one link per device, named after the device.
pub fn plan_links(link: &Path, per_device: bool) -> Result<Vec<PortPlan>> {
    if !per_device {
        return Ok(vec![PortPlan {
            path: link.display().to_string(),
            devices: device::ALL.to_vec(),
        }]);
    }
    std::fs::create_dir_all(link).map_err(|source| DaqError::Io {
        path: link.display().to_string(),
        source,
    })?;
    Ok(device::ALL
        .iter()
        .map(|&d| PortPlan {
            path: link.join(device::name(d)).display().to_string(),
            devices: vec![d],
        })
        .collect())
}

/// rig.toml's `[link]` table for one link per device, for the user to copy.
pub fn rig_toml_link(links: &[PortPlan]) -> String {
    let ports: Vec<String> = links
        .iter()
        .filter_map(|l| {
            l.devices
                .first()
                .map(|&d| format!("{} = \"{}\"", device::name(d), l.path))
        })
        .collect();
    format!("[link]\nports = {{ {} }}", ports.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_schedules_parse_in_time_order() {
        let f = parse_faults("hangup@3:0.2, garbage@0.5:64,drop@1,silent").unwrap_or_default();
        let kinds: Vec<Fault> = f.iter().map(|f| f.fault).collect();
        assert_eq!(
            kinds,
            vec![
                Fault::Silent,
                Fault::Garbage(64),
                Fault::Drop(1),
                Fault::Hangup(0.2)
            ]
        );
    }

    #[test]
    fn a_full_receive_queue_drops_the_newest_frames_and_counts_them() {
        // Nobody takes the frames (a controller held up): the queue keeps the first
        // RECEIVE_QUEUE, the rest are dropped and counted, and the reader goes on reading.
        let dir = tempfile::tempdir().unwrap();
        let dropped = Arc::new(AtomicU64::new(0));
        let mut pty = Pty::open(&dir.path().join("link"), dropped.clone()).unwrap();
        let frame = |sequence: usize| Frame {
            kind: Kind::Command,
            device: device::CONTROLLER,
            sequence: sequence as u16,
            time_us: 0,
            payload: vec![],
        };
        let extra = 10;
        let burst: Vec<u8> = (0..RECEIVE_QUEUE + extra)
            .flat_map(|k| frame(k).encode())
            .collect();
        pty._slave.write_all(&burst).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while dropped.load(Ordering::Relaxed) < extra as u64 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(dropped.load(Ordering::Relaxed), extra as u64);
        let kept: Vec<u16> = pty.frames.try_iter().map(|f| f.sequence).collect();
        assert_eq!(kept, (0..RECEIVE_QUEUE as u16).collect::<Vec<_>>());
        // With room again, the next frame arrives and nothing more is counted.
        pty._slave
            .write_all(&frame(RECEIVE_QUEUE + extra).encode())
            .unwrap();
        let next = pty.frames.recv_timeout(Duration::from_secs(10)).unwrap();
        assert_eq!(usize::from(next.sequence), RECEIVE_QUEUE + extra);
        assert_eq!(dropped.load(Ordering::Relaxed), extra as u64);
    }

    #[test]
    fn bad_fault_schedules_say_what_is_wrong() {
        for (spec, says) in [
            ("flood@1", "unknown fault 'flood'"),
            ("freeze@1", "give the duration"),
            ("drop@x", "not a number"),
            ("garbage@1:lots", "not a count"),
            ("hangup", "expected KIND@T"),
        ] {
            let e = parse_faults(spec).err().unwrap_or_default();
            assert!(e.contains(says), "{spec}: {e}");
        }
    }
}
