//! The serial rig: the cell (or the simulated rig behind a pseudo-terminal) driven over the rig
//! protocol, as a [`Rig`] the protocol executor runs like any other. Its clock is the
//! controller's; every sample is passed on as it arrives, checked by the interlocks first; the
//! stage's force feedback runs in the controller (one command per pressure target), supervised
//! here. Any trip stops every motion (the controller's e-stop) and ends the run with an
//! [`DaqError::Interlock`] naming its cause.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::config::RigConfig;
use super::link::{Inbound, Link, LinkCounters};
use super::payload::{device, reason, sample, DeviceInfo, Event, Message, Op, Reading, Status};
use crate::error::{DaqError, Result};
use crate::run::interlock::{digits_for, Interlocks};
use crate::run::protocol::{Control, Criterion, Protocol};
use crate::run::rig::{GaugeHistory, Rig, Sample, STAGE_BAND};
use shearcell_format::messages::{DisplacementBatch, Pressure, RigState, StagePosition};

/// How often `/rig/state` is recorded with the link's counters, s of the rig's clock.
const STATE_INTERVAL_S: f64 = 1.0;

/// The latencies kept for the report (an hour of displacement frames at 100 per second).
const LATENCIES_KEPT: usize = 360_000;

/// While the drive moves, its speed is commanded again this often, s of the rig's clock: a
/// drive that stops answering is a lost device within this and two command timeouts, as the
/// stage is at its next target (nothing else asks the drive for an answer during a shear).
const DRIVE_CHECK_INTERVAL_S: f64 = 0.1;

/// More than this fraction of the displacement samples outside the sensor's range fails the
/// run (exit status 1): its displacement record, and the analysis of it, cannot be trusted.
pub const OUT_OF_RANGE_LIMIT: f64 = 0.01;

/// The displacement samples and how many of them were outside the sensor's range: shared, so
/// that the caller can judge the run after handing the rig to the executor.
#[derive(Debug, Default)]
pub struct SensorTally {
    range_m: Option<[f64; 2]>,
    samples: AtomicU64,
    outside: AtomicU64,
}

impl SensorTally {
    /// Samples received.
    pub fn samples(&self) -> u64 {
        self.samples.load(Ordering::Relaxed)
    }

    /// Samples outside the sensor's range.
    pub fn outside(&self) -> u64 {
        self.outside.load(Ordering::Relaxed)
    }

    /// The run's verdict on its sensor: `Ok(None)` every sample in range, `Ok(Some(warning))`
    /// some outside but at most [`OUT_OF_RANGE_LIMIT`], an error beyond it.
    pub fn verdict(&self) -> Result<Option<String>> {
        let (outside, samples) = (self.outside(), self.samples());
        let Some([lo, hi]) = self.range_m.filter(|_| outside > 0) else {
            return Ok(None);
        };
        let fraction = outside as f64 / samples.max(1) as f64;
        let counts = format!(
            "{outside} of {samples} displacement samples ({:.2} %) were outside the sensor's range [{lo}, {hi}] m (rig.toml safety.displacement_range_m)",
            100.0 * fraction
        );
        if fraction > OUT_OF_RANGE_LIMIT {
            Err(DaqError::OutOfRange {
                message: format!(
                    "{counts}: more than {} % out of range, the displacement record and its analysis are not to be trusted (the log is whole)",
                    100.0 * OUT_OF_RANGE_LIMIT
                ),
            })
        } else {
            Ok(Some(counts))
        }
    }
}

/// The stage's force feedback as the protocol gives it, on the wire's scale.
#[derive(Debug, Clone, Copy)]
struct Feedback {
    band_un_per_m: i32,
    step_nm: i32,
    speed_nm_per_s: i32,
}

/// How the link did over a run: counters, and the time from a frame's arrival to its record
/// being written.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkReport {
    /// The link's counters.
    pub counters: LinkCounters,
    /// Displacement samples received.
    pub displacement_samples: u64,
    /// Readings out of their device's range.
    pub out_of_range: u64,
    /// Displacement samples out of the sensor's range (of `displacement_samples`).
    pub displacement_out_of_range: u64,
    /// Frame decoded → its record written (and handed to the live view), median, µs.
    pub latency_median_us: f64,
    /// The same, 99th percentile, µs.
    pub latency_p99_us: f64,
    /// The same, largest, µs.
    pub latency_max_us: f64,
    /// The controller's devices and firmware.
    pub devices: Vec<DeviceInfo>,
    /// The sample geometry the controller announced (`describe`; empty from a real one),
    /// as wire field codes and SI values.
    pub announced_sample: Vec<(u8, f64)>,
}

/// The cell over serial ports.
pub struct SerialRig {
    link: Link,
    config: RigConfig,
    interlocks: Interlocks,
    feedback: Feedback,
    displacement_hz: f64,
    command_timeout: Duration,
    /// Each port's controller clock at its handshake, µs: the rig's clock starts there.
    clock_origin_us: Vec<u64>,
    t_s: f64,
    gap_m: Option<f64>,
    gauge: GaugeHistory,
    /// The gauge's latest reading, s of the rig's clock: equilibrium is judged on the gauge's
    /// own stream, which on its own port may be behind the others (the sensor's, ahead, would
    /// leave the window without a gauge reading in it).
    gauge_t_s: f64,
    target_n_per_m: f64,
    clamps: u8,
    next_id: u16,
    /// What arrived while a command waited for its response, in order.
    pending: VecDeque<Inbound>,
    last_displacement: Instant,
    next_state_t_s: f64,
    out_of_range: u64,
    sensor: Arc<SensorTally>,
    note: String,
    stopped: bool,
    latencies_us: Vec<u32>,
    devices: Vec<DeviceInfo>,
    announced_sample: Vec<(u8, f64)>,
    /// What the operator should hear of before the run (a sample that disagrees).
    warnings: Vec<String>,
    /// The drive's speed as last commanded, nm/s, and when it is next commanded again.
    drive_nm_per_s: i32,
    next_drive_check_t_s: f64,
}

fn link_error(message: String) -> DaqError {
    DaqError::Link { message }
}

impl SerialRig {
    /// Connect to the cell of `config` for `protocol` (from `protocol_file`): open every port,
    /// do the handshakes, arm the controller's watchdog and the soft limits, and wait for the
    /// first readings of the stage and the gauge. Refuses a protocol the cell cannot run.
    pub fn connect(
        config: RigConfig,
        protocol: &Protocol,
        protocol_file: &str,
    ) -> Result<SerialRig> {
        let spec = &protocol.spec;
        let Control::StageSteps {
            step_m,
            speed_m_per_s,
            pressure_step_n_per_m,
        } = spec.training.control
        else {
            return Err(DaqError::invalid(
                protocol_file,
                "training.control",
                "the cell's compression boundary is a stage: expected kind = \"stage_steps\"",
            ));
        };
        if let Criterion::KineticEnergy { .. } = spec.equilibrium.criterion {
            return Err(DaqError::invalid(
                protocol_file,
                "equilibrium.criterion",
                "the cell cannot measure kinetic energy: expected kind = \"force_stable\"",
            ));
        }
        let interlocks = Interlocks::new(&config.safety, spec.training.max_pressure_n_per_m);
        let gauge_range = config.safety.gauge_range_n_per_m;
        if interlocks.over_pressure_n_per_m > gauge_range {
            return Err(DaqError::invalid(
                protocol_file,
                "training.max_pressure_n_per_m",
                format!(
                    "the over-pressure interlock at P_max + margin = {:.3} N/m could never trip: the gauge reads up to {gauge_range:.3} N/m (rig.toml safety.gauge_range_n_per_m)",
                    interlocks.over_pressure_n_per_m
                ),
            ));
        }
        let link = Link::open(&config)?;
        let ports = link.plans().len();
        let mut rig = SerialRig {
            link,
            interlocks,
            feedback: Feedback {
                band_un_per_m: (STAGE_BAND * pressure_step_n_per_m * 1e6).round() as i32,
                step_nm: (step_m * 1e9).round() as i32,
                speed_nm_per_s: (speed_m_per_s * 1e9).round() as i32,
            },
            displacement_hz: spec.sampling.displacement_hz,
            command_timeout: Duration::from_millis(config.link.command_timeout_ms),
            clock_origin_us: vec![0; ports],
            t_s: 0.0,
            gap_m: None,
            gauge: GaugeHistory::default(),
            gauge_t_s: 0.0,
            target_n_per_m: 0.0,
            clamps: 0,
            next_id: 0,
            pending: VecDeque::new(),
            last_displacement: Instant::now(),
            next_state_t_s: 0.0,
            out_of_range: 0,
            sensor: Arc::new(SensorTally {
                range_m: config.safety.displacement_range_m,
                ..SensorTally::default()
            }),
            note: String::new(),
            stopped: false,
            latencies_us: Vec::new(),
            devices: Vec::new(),
            announced_sample: Vec::new(),
            warnings: Vec::new(),
            drive_nm_per_s: 0,
            next_drive_check_t_s: 0.0,
            config,
        };
        rig.handshakes(ports)?;
        rig.compare_sample()?;
        // rig.toml's limit (10 s) fits the command's u16 ms.
        let watchdog_ms = rig.config.safety.watchdog_ms;
        rig.command(Op::Watchdog {
            timeout_ms: u16::try_from(watchdog_ms).unwrap_or(u16::MAX),
        })?;
        rig.link
            .start_heartbeat(Duration::from_millis((watchdog_ms / 4).max(1)));
        if let Some([lo, hi]) = rig.config.safety.soft_limits_m {
            rig.command(Op::SoftLimits {
                min_nm: (lo * 1e9).round() as i64,
                max_nm: (hi * 1e9).round() as i64,
            })?;
        }
        rig.first_readings()?;
        // A gap already outside the soft limits: the controller holds the stage, and every
        // command would be refused; say why before anything is asked of it.
        if let Some(cause) = rig.gap_m.and_then(|gap| rig.interlocks.gap(gap)) {
            rig.stop_all(&cause)?;
            return Err(DaqError::Interlock { cause });
        }
        Ok(rig)
    }

    /// Ask the controller what it knows of the sample (`describe`, protocol 1.1) and compare it
    /// with rig.toml's `[sample]`: a disagreement is warned of (stderr and `/rig/state`'s note),
    /// not refused: the run's measurements stand whatever the sample, only Φ depends on it.
    fn compare_sample(&mut self) -> Result<()> {
        let (status, results) = self.command_with_results(Op::Describe)?;
        if !status.ok() {
            // A 1.0 controller (the cell's) knows no describe.
            return Ok(());
        }
        let announced = sample::decode(&results).map_err(|e| link_error(e.0))?;
        let disagreements = match self.config.sample {
            Some(ours) => ours.disagreements(&announced),
            None if !announced.is_empty() => {
                self.note = format!(
                    "the controller announces a sample ({}); rig.toml has no [sample], so the analysis has no Φ",
                    announced
                        .iter()
                        .map(|&(code, v)| format!("{} = {v}", sample::name(code)))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                Vec::new()
            }
            None => Vec::new(),
        };
        if !disagreements.is_empty() {
            let warning = format!(
                "the controller's sample disagrees with {} [sample]: {} (Φ is counted from rig.toml's)",
                self.config.source,
                disagreements.join("; ")
            );
            self.note.clone_from(&warning);
            self.warnings.push(warning);
        }
        self.announced_sample = announced;
        Ok(())
    }

    /// What the operator should hear of before the run starts (printed by `shearcell run`).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The displacement samples and how many were out of range, as they are counted; it
    /// outlives the rig, so that the run can be judged after the executor is done with it.
    pub fn sensor_tally(&self) -> Arc<SensorTally> {
        self.sensor.clone()
    }

    /// Wait for every port's handshake.
    fn handshakes(&mut self, ports: usize) -> Result<()> {
        let link = &self.config.link;
        let patience = Duration::from_millis(
            link.handshake_timeout_ms * u64::from(link.handshake_tries) + 1000,
        );
        let deadline = Instant::now() + patience;
        let mut connected = vec![false; ports];
        while connected.iter().any(|c| !c) {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.link.recv(left) {
                Some(Inbound::Connected {
                    port,
                    devices,
                    time_us,
                    ..
                }) => {
                    connected[port] = true;
                    self.clock_origin_us[port] = time_us;
                    self.devices.extend(devices);
                }
                Some(Inbound::Refused { reason, .. }) => return Err(link_error(reason)),
                Some(Inbound::Interrupt) => {
                    return Err(DaqError::Stopped {
                        reason: "ctrl-c during the handshake".to_string(),
                    })
                }
                Some(other) => self.pending.push_back(other),
                None => {
                    return Err(link_error(format!(
                        "no handshake within {} ms",
                        patience.as_millis()
                    )))
                }
            }
        }
        Ok(())
    }

    /// Wait until the stage and the gauge have each reported once (the executor needs the gap).
    fn first_readings(&mut self) -> Result<()> {
        let deadline = Instant::now() + self.interlocks.watchdog;
        let seen = |pending: &VecDeque<Inbound>, d: u8| {
            pending.iter().any(|i| {
                matches!(i, Inbound::Frame { frame, message: Message::Sample(_), .. } if frame.device == d)
            })
        };
        while !(seen(&self.pending, device::STAGE) && seen(&self.pending, device::GAUGE)) {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.link.recv(left) {
                Some(item) => self.pending.push_back(item),
                None => {
                    return Err(link_error(format!(
                        "no reading from the stage and the gauge within {} ms of the handshake",
                        self.interlocks.watchdog.as_millis()
                    )))
                }
            }
        }
        for item in &self.pending {
            if let Inbound::Frame {
                message: Message::Sample(Reading::StageNm(nm)),
                ..
            } = item
            {
                self.gap_m = Some(*nm as f64 * 1e-9);
            }
        }
        self.last_displacement = Instant::now();
        Ok(())
    }

    /// Send a command and wait for its response; resent once with the same id. No answer is
    /// a lost device.
    fn command(&mut self, op: Op) -> Result<Status> {
        self.command_with_results(op).map(|(status, _)| status)
    }

    /// [`Self::command`], with what follows the response's status.
    fn command_with_results(&mut self, op: Op) -> Result<(Status, Vec<u8>)> {
        self.next_id = self.next_id.wrapping_add(1).max(1);
        let id = self.next_id;
        for _ in 0..2 {
            self.link.send(id, op)?;
            let deadline = Instant::now() + self.command_timeout;
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                match self.link.recv(left) {
                    Some(Inbound::Frame {
                        message:
                            Message::Response {
                                id: got,
                                status,
                                results,
                            },
                        ..
                    }) if got == id => return Ok((status, results)),
                    Some(other) => self.pending.push_back(other),
                    None => break,
                }
            }
        }
        Err(DaqError::Interlock {
            cause: format!(
                "lost device: the {} did not answer {} (2 tries of {} ms, rig.toml link.command_timeout_ms)",
                device::name(op.device()),
                op.describe(),
                self.command_timeout.as_millis()
            ),
        })
    }

    /// Send a command that must be carried out; a refusal says why, in the controller's words
    /// where it gives a reason, and with the readings and limits the station knows.
    fn require(&mut self, op: Op) -> Result<()> {
        let (status, results) = self.command_with_results(op)?;
        if status.ok() {
            return Ok(());
        }
        let code = results.first().copied();
        let why = code.map_or_else(|| status.words().to_string(), reason::words);
        let mut cause = format!(
            "the {} refused {}: {why}",
            device::name(op.device()),
            op.describe()
        );
        let travel = code.map_or(status == Status::Interlock, |c| c == reason::SOFT_LIMIT);
        if let (true, Some(limits)) = (travel, self.soft_limits_words()) {
            cause = format!("{cause} ({limits})");
        }
        Err(DaqError::Interlock { cause })
    }

    /// The last gap against the soft travel limits, in words, where both are known.
    fn soft_limits_words(&self) -> Option<String> {
        let [lo, hi] = self.config.safety.soft_limits_m?;
        let gap = self.gap_m?;
        let d = digits_for(gap, [lo, hi]);
        Some(format!(
            "the last gap read {gap:.d$} m, the soft travel limits [{lo:.d$}, {hi:.d$}] m (rig.toml safety.soft_limits_m)"
        ))
    }

    /// How the link did so far.
    pub fn report(&self) -> LinkReport {
        let mut sorted = self.latencies_us.clone();
        sorted.sort_unstable();
        let at = |q: f64| {
            sorted
                .get(((sorted.len() as f64 - 1.0) * q).round().max(0.0) as usize)
                .map_or(f64::NAN, |&v| f64::from(v))
        };
        LinkReport {
            counters: self.link.counters(),
            displacement_samples: self.sensor.samples(),
            out_of_range: self.out_of_range,
            displacement_out_of_range: self.sensor.outside(),
            announced_sample: self.announced_sample.clone(),
            latency_median_us: at(0.5),
            latency_p99_us: at(0.99),
            latency_max_us: at(1.0),
            devices: self.devices.clone(),
        }
    }

    /// One thing from the link: record it, check it. `Err` ends the run.
    fn take(&mut self, item: Inbound, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        match item {
            Inbound::Frame {
                port,
                frame,
                message,
                received,
            } => {
                let t = frame.time_us.saturating_sub(self.clock_origin_us[port]) as f64 * 1e-6;
                self.t_s = self.t_s.max(t);
                self.on_message(t, frame.device, message, received, sink)?;
            }
            Inbound::Lost { port, reason } => {
                self.note = format!("port {} lost: {reason}", self.link.plans()[port].path);
                sink(&Sample::State(self.rig_state()))?;
            }
            Inbound::Connected {
                port, again: true, ..
            } => {
                self.note = format!("port {} reconnected", self.link.plans()[port].path);
                sink(&Sample::State(self.rig_state()))?;
            }
            Inbound::Connected { .. } | Inbound::Refused { .. } => {}
            Inbound::Interrupt => {
                return Err(DaqError::Stopped {
                    reason: "ctrl-c".to_string(),
                })
            }
        }
        Ok(())
    }

    fn on_message(
        &mut self,
        t_s: f64,
        from: u8,
        message: Message,
        received: Instant,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        match message {
            Message::Sample(Reading::DisplacementNm(nm)) => {
                let [lo, hi] = self
                    .config
                    .safety
                    .displacement_range_m
                    .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
                let displacement_m: Vec<f64> = nm.iter().map(|&v| f64::from(v) * 1e-9).collect();
                let outside = displacement_m
                    .iter()
                    .filter(|v| !(lo..=hi).contains(*v))
                    .count();
                self.sensor
                    .samples
                    .fetch_add(displacement_m.len() as u64, Ordering::Relaxed);
                sink(&Sample::Displacement(DisplacementBatch {
                    t_s,
                    sample_rate_hz: self.displacement_hz,
                    displacement_m,
                }))?;
                if self.latencies_us.len() < LATENCIES_KEPT {
                    self.latencies_us
                        .push(received.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
                }
                self.last_displacement = Instant::now();
                if outside > 0 {
                    self.out_of_range += outside as u64;
                    self.sensor
                        .outside
                        .fetch_add(outside as u64, Ordering::Relaxed);
                    self.note = format!(
                        "{outside} displacement samples outside the sensor's range [{lo}, {hi}] m at t = {t_s:.4} s"
                    );
                    sink(&Sample::State(self.rig_state()))?;
                }
            }
            Message::Sample(Reading::GaugeUnPerM(un)) => {
                let p = f64::from(un) * 1e-6;
                self.gauge.push(t_s, p);
                self.gauge_t_s = self.gauge_t_s.max(t_s);
                sink(&Sample::Pressure(Pressure {
                    t_s,
                    pressure_n_per_m: p,
                }))?;
                if p.abs() > self.config.safety.gauge_range_n_per_m {
                    self.out_of_range += 1;
                    self.note = format!("the gauge read {p} N/m, outside its range");
                }
                if let Some(cause) = self.interlocks.gauge(p) {
                    return self.trip(cause);
                }
            }
            Message::Sample(Reading::StageNm(nm)) => {
                let gap = nm as f64 * 1e-9;
                self.gap_m = Some(gap);
                sink(&Sample::Stage(StagePosition {
                    t_s,
                    position_m: gap,
                }))?;
                if let Some(cause) = self.interlocks.gap(gap) {
                    return self.trip(cause);
                }
            }
            Message::Sample(Reading::Clamps(bits)) if bits != self.clamps => {
                self.clamps = bits;
                sink(&Sample::State(self.rig_state()))?;
            }
            // The drive's speed is recorded as commanded, on /shear/drive.
            Message::Sample(Reading::DriveNmPerS(_)) => {}
            Message::Event(event) => {
                let cause = match event {
                    Event::Arrived => return Ok(()),
                    Event::OverRange { device: d } => {
                        self.out_of_range += 1;
                        self.note =
                            format!("the {} reported a value out of range", device::name(d));
                        return sink(&Sample::State(self.rig_state()));
                    }
                    Event::SoftLimit => format!(
                        "soft travel limits: the controller stopped the stage at its limit{}",
                        self.soft_limits_words()
                            .map_or_else(String::new, |w| format!(" ({w})"))
                    ),
                    Event::HardLimit => "hard limit: a limit switch stopped the stage".to_string(),
                    Event::EStop { source: 1 } => {
                        "e-stop: the e-stop button on the cell was pressed".to_string()
                    }
                    Event::EStop { .. } => "e-stop: the controller's e-stop engaged".to_string(),
                    Event::Watchdog => format!(
                        "the controller's watchdog: no frame from the station for {} ms (rig.toml safety.watchdog_ms)",
                        self.interlocks.watchdog.as_millis()
                    ),
                };
                return self.trip(format!("{cause} (reported by the {})", device::name(from)));
            }
            // Late answers (of commands already timed out) and anything else unasked.
            _ => {}
        }
        Ok(())
    }

    /// Stop everything and end the run with `cause`.
    fn trip(&mut self, cause: String) -> Result<()> {
        self.stop_all(&cause)?;
        Err(DaqError::Interlock { cause })
    }
}

impl SerialRig {
    /// While the drive moves, command its speed again every [`DRIVE_CHECK_INTERVAL_S`]: its
    /// answer is the only sign that it still hears the station.
    fn check_drive(&mut self) -> Result<()> {
        if self.drive_nm_per_s == 0 || self.t_s < self.next_drive_check_t_s {
            return Ok(());
        }
        self.next_drive_check_t_s = self.t_s + DRIVE_CHECK_INTERVAL_S;
        self.require(Op::SetSpeed {
            speed_nm_per_s: self.drive_nm_per_s,
        })
    }
}

impl Rig for SerialRig {
    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn gap_m(&self) -> f64 {
        self.gap_m.unwrap_or(0.0)
    }

    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()> {
        let f = self.feedback;
        self.require(Op::HoldForce {
            target_un_per_m: (pressure_n_per_m * 1e6).round() as i32,
            band_un_per_m: f.band_un_per_m,
            step_nm: f.step_nm,
            speed_nm_per_s: f.speed_nm_per_s,
        })?;
        self.target_n_per_m = pressure_n_per_m;
        Ok(())
    }

    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        let bits = (self.clamps & !1) | u8::from(clamped);
        self.require(Op::SetClamps { bits })?;
        self.clamps = bits;
        Ok(())
    }

    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        let speed_nm_per_s = (speed_m_per_s * 1e9).round() as i32;
        self.require(Op::SetSpeed { speed_nm_per_s })?;
        self.drive_nm_per_s = speed_nm_per_s;
        self.next_drive_check_t_s = self.t_s + DRIVE_CHECK_INTERVAL_S;
        Ok(())
    }

    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let end = self.t_s + duration_s.max(0.0);
        while self.t_s < end {
            let item = match self.pending.pop_front() {
                Some(item) => Some(item),
                None => {
                    let quiet = self.last_displacement.elapsed();
                    self.link.recv(
                        self.interlocks.watchdog.saturating_sub(quiet) + Duration::from_millis(1),
                    )
                }
            };
            let taken = item.map_or(Ok(()), |item| self.take(item, sink));
            if let Err(e) = taken.and_then(|()| self.check_drive()) {
                // Whatever ends the run stops the cell first.
                self.stop_all(&e.to_string())?;
                return Err(e);
            }
            if self.link.interrupted() {
                self.stop_all("ctrl-c")?;
                return Err(DaqError::Stopped {
                    reason: "ctrl-c".to_string(),
                });
            }
            if let Some(cause) = self
                .interlocks
                .watchdog(self.last_displacement, Instant::now())
            {
                return self.trip(cause);
            }
            if self.t_s >= self.next_state_t_s {
                self.next_state_t_s = self.t_s + STATE_INTERVAL_S;
                sink(&Sample::State(self.rig_state()))?;
            }
        }
        Ok(())
    }

    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        // Each frame's samples are passed on as they come: nothing is held back. The end of a
        // phase records the link's counters.
        sink(&Sample::State(self.rig_state()))
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        match *criterion {
            Criterion::ForceStable {
                tolerance_n_per_m,
                window_s,
            } => self.gauge.stable(
                self.gauge_t_s,
                self.target_n_per_m,
                tolerance_n_per_m,
                window_s,
            ),
            // Refused when connecting.
            Criterion::KineticEnergy { .. } => false,
        }
    }

    fn packing_fraction(&self) -> Option<f64> {
        self.config
            .sample
            .and_then(|s| s.phi_geometry().phi(self.gap_m?))
    }

    fn rig_state(&self) -> RigState {
        let c = self.link.counters();
        RigState {
            t_s: self.t_s,
            compression_clamped: self.clamps & 1 == 1,
            interlock: String::new(),
            crc_errors: c.crc_errors,
            sequence_gaps: c.sequence_gaps,
            resyncs: c.resyncs,
            reconnects: c.reconnects,
            out_of_range: self.out_of_range,
            note: self.note.clone(),
        }
    }

    fn link_summary(&self) -> Option<String> {
        let r = self.report();
        let c = r.counters;
        Some(format!(
            "link: {} frames, {} displacement samples; {} CRC errors, {} frames missing, {} resyncs, {} reconnections, {} out of range; frame → file {:.0} µs median, {:.0} µs p99, {:.0} µs max",
            c.frames,
            r.displacement_samples,
            c.crc_errors,
            c.sequence_gaps,
            c.resyncs,
            c.reconnects,
            r.out_of_range,
            r.latency_median_us,
            r.latency_p99_us,
            r.latency_max_us
        ))
    }

    fn stop_all(&mut self, _cause: &str) -> Result<()> {
        if self.stopped {
            return Ok(());
        }
        self.stopped = true;
        // Best effort: a link that is gone cannot carry it, and the controller's own watchdog
        // then stops the motion.
        let _ = self.command(Op::EStop);
        Ok(())
    }
}

/// Create the log of a run on the cell at `path`: `run` metadata (backend `serial`, the cell's
/// name), `sample` metadata from rig.toml's `[sample]` (what Φ needs, where given), the `rig`
/// record (rig.toml as read) and the protocol's.
pub fn create_cell_log(
    path: &std::path::Path,
    config: &RigConfig,
    config_text: &str,
    protocol: &crate::simulated::record::ProtocolSource<'_>,
) -> Result<shearcell_format::LogWriter> {
    use shearcell_format::metadata::{RunMeta, SampleMeta, SourceText, RIG};
    crate::simulated::record::create_log_with(path, Some(protocol), |log, run_id, start| {
        log.write_record(&RunMeta {
            id: run_id.to_string(),
            start_unix_nanos: start,
            software_version: env!("CARGO_PKG_VERSION").to_string(),
            rig_backend: "serial".to_string(),
            operator: std::env::var("USER").unwrap_or_default(),
            notes: config.name.clone(),
        })?;
        let sample = config.sample.map_or_else(SampleMeta::default, |geometry| {
            SampleMeta::of_geometry(geometry.phi_geometry(), geometry.friction_coefficient)
        });
        log.write_record(&sample)?;
        let record = SourceText {
            source: config.source.clone(),
            text: config_text.to_string(),
        };
        Ok(log.write_metadata(RIG, &record.to_entries())?)
    })
}
