//! The emulated controllers: the rig protocol's firmware over the simulated rig, with the
//! scheduled faults.

use super::*;

/// The emulated controllers.
pub(super) struct Controller {
    pub(super) rig: Box<dyn Rig + Send>,
    /// The links served and the devices on each.
    pub(super) links: Vec<PortPlan>,
    /// Each link's pty (`None` while unplugged).
    pub(super) ptys: Vec<Option<Pty>>,
    /// The link of the frame being answered.
    pub(super) reply_to: usize,
    pub(super) options: ServeOptions,
    pub(super) next_fault: usize,
    /// Each link's sequence numbers per device: a controller split over several links numbers
    /// its frames on each, as the station checks them on each.
    pub(super) sequence: Vec<[u16; 256]>,
    /// Answering the handshake and streaming (after a hello on every link, until the watchdog
    /// trips).
    pub(super) connected: bool,
    /// The links a hello came on: the rig's clock starts when all have, so that every link's
    /// handshake carries the same time (the station starts each port's clock there).
    pub(super) greeted: Vec<bool>,
    /// Why every motion is held stopped (a [`reason`] code), if it is.
    pub(super) stopped_by: Option<u8>,
    /// Each device's last command id and its answer: a resend (or a controller command that
    /// came on every link) is answered again, not carried out again.
    pub(super) executed: std::collections::HashMap<u8, (u16, Status, Vec<u8>)>,
    pub(super) clamps: u8,
    pub(super) drive_nm_per_s: i32,
    pub(super) watchdog: Option<Duration>,
    pub(super) last_heard: Instant,
    pub(super) soft_limits_m: Option<[f64; 2]>,
    pub(super) corrupt: usize,
    pub(super) drop: usize,
    pub(super) range: bool,
    pub(super) overpressure: bool,
    pub(super) muted: bool,
    pub(super) silent: bool,
    pub(super) next_slow_t_s: [f64; 2],
    pub(super) rng: rand_chacha::ChaCha8Rng,
    pub(super) summary: ServeSummary,
    /// The wall clock and the rig's clock when pacing was last anchored.
    pub(super) anchor: (Instant, f64),
    /// When an unplugged port comes back.
    pub(super) reopen_at: Option<Instant>,
    /// Frames from the station the links' readers had no room for.
    pub(super) received_dropped: Arc<AtomicU64>,
}

impl Controller {
    pub(super) fn run(&mut self) -> Result<()> {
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
    pub(super) fn listen(&mut self) -> Result<()> {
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

    pub(super) fn hello(&mut self, frame: &Frame) {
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

    pub(super) fn command(&mut self, frame: &Frame) -> Result<()> {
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
    pub(super) fn execute(&mut self, op: Op) -> Result<(Status, Vec<u8>)> {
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
    pub(super) fn stop_motion(&mut self, why: u8) -> Result<()> {
        self.stopped_by = Some(why);
        self.summary.motion_stops += 1;
        self.rig.set_shear_speed(0.0)?;
        self.drive_nm_per_s = 0;
        self.rig.set_clamp(true)
    }

    /// The faults due now.
    pub(super) fn inject(&mut self) -> Result<()> {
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
    pub(super) fn step(&mut self) -> Result<()> {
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
    pub(super) fn pace(&self) {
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

    pub(super) fn send_reading(&mut self, d: u8, reading: Reading) {
        self.send(d, &Message::Sample(reading));
    }

    pub(super) fn send(&mut self, d: u8, message: &Message) {
        let t_us = (self.rig.time_s() * 1e6).round() as u64;
        self.send_at(d, message, t_us);
    }

    pub(super) fn send_at(&mut self, d: u8, message: &Message, time_us: u64) {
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
    pub(super) fn write(&mut self, link: usize, bytes: &[u8]) {
        if let Some(Some(pty)) = self.ptys.get_mut(link) {
            let _ = pty.master.write_all(bytes);
        }
    }
}
