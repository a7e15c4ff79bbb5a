//! The station's side of the serial links, on tokio: one task per port opens it, does the
//! version handshake, then reads (decoding frames, checking CRC and sequence numbers, counting
//! every fault) and writes what the station queues for it. A port that closes under it (an
//! unplug) is reopened and handshaken again until the station gives up on it. Everything read
//! goes to the station through one bounded channel: a station that falls behind slows the
//! readers down (the serial buffers fill), it never makes them drop a frame.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::mpsc;
use tokio_serial::SerialPortBuilderExt;

use super::config::{PortPlan, RigConfig};
use super::frame::{Decoded, Decoder, Fault, Frame, Kind, Sequences, VERSION};
use super::payload::{device, DeviceInfo, Message, Op};
use crate::error::{DaqError, Result};

/// Frames the readers may hold for the station: 1 s of the 10 kHz stream in frames of 100 with
/// the slow devices beside it.
const INBOUND_CAPACITY: usize = 256;

/// How often a lost port is tried again.
const REOPEN_INTERVAL: Duration = Duration::from_millis(50);

/// The link's counters, cumulative since it opened (recorded on `/rig/state`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Frames whose CRC did not match.
    pub crc_errors: u64,
    /// Frames missing by their sequence numbers.
    pub sequence_gaps: u64,
    /// Times the decoder lost its place (bytes between delimiters that were no frame, other
    /// than CRC failures) or a payload did not decode.
    pub resyncs: u64,
    /// Ports lost and opened again.
    pub reconnects: u64,
    /// Frames received whole.
    pub frames: u64,
}

#[derive(Debug, Default)]
struct Counters {
    crc_errors: AtomicU64,
    sequence_gaps: AtomicU64,
    resyncs: AtomicU64,
    reconnects: AtomicU64,
    frames: AtomicU64,
}

fn bump(counter: &AtomicU64, by: u64) {
    counter.fetch_add(by, Ordering::Relaxed);
}

/// What the port tasks tell the station.
#[derive(Debug)]
pub enum Inbound {
    /// A whole frame and its message, and when it was decoded.
    Frame {
        /// The port's index in the plan.
        port: usize,
        /// The frame.
        frame: Frame,
        /// What it says.
        message: Message,
        /// When the reader had it.
        received: Instant,
    },
    /// A port answered the handshake (again, after a reconnection).
    Connected {
        /// The port.
        port: usize,
        /// Its devices.
        devices: Vec<DeviceInfo>,
        /// The controller's clock at its answer, µs.
        time_us: u64,
        /// Whether this is a reconnection.
        again: bool,
    },
    /// A port could not be opened or refused the handshake: the run cannot start.
    Refused {
        /// The port.
        port: usize,
        /// Why.
        reason: String,
    },
    /// An open port failed (closed, unplugged); its task is reopening it.
    Lost {
        /// The port.
        port: usize,
        /// What the system said.
        reason: String,
    },
    /// Ctrl-C.
    Interrupt,
}

/// The links to the controllers.
pub struct Link {
    runtime: tokio::runtime::Runtime,
    inbound: mpsc::Receiver<Inbound>,
    outbound: Vec<mpsc::Sender<Vec<u8>>>,
    /// Which port carries each device.
    route: BTreeMap<u8, usize>,
    plans: Vec<PortPlan>,
    counters: Arc<Counters>,
    sequence_out: [u16; 256],
    started: Instant,
    interrupted: Arc<AtomicBool>,
}

impl Link {
    /// Open every port of `config` (in the background: [`Link::recv`] says how it went) and
    /// arm ctrl-c, which from now on stops the run instead of the process.
    pub fn open(config: &RigConfig) -> Result<Link> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("serial-link")
            .enable_all()
            .build()
            .map_err(|source| DaqError::Runtime {
                what: "the serial link's tokio runtime",
                source,
            })?;
        let (tx, inbound) = mpsc::channel(INBOUND_CAPACITY);
        let counters = Arc::new(Counters::default());
        let plans = config.ports();
        let mut outbound = Vec::new();
        let mut route = BTreeMap::new();
        for (index, plan) in plans.iter().enumerate() {
            let (out_tx, out_rx) = mpsc::channel(64);
            outbound.push(out_tx);
            for &d in &plan.devices {
                route.insert(d, index);
            }
            let task = PortTask {
                index,
                plan: plan.clone(),
                baud: config.link.baud,
                handshake_timeout: Duration::from_millis(config.link.handshake_timeout_ms),
                handshake_tries: config.link.handshake_tries,
                tx: tx.clone(),
                counters: counters.clone(),
            };
            runtime.spawn(task.run(out_rx));
        }
        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        runtime.spawn(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                flag.store(true, Ordering::SeqCst);
                let _ = tx.send(Inbound::Interrupt).await;
            }
        });
        Ok(Link {
            runtime,
            inbound,
            outbound,
            route,
            plans,
            counters,
            sequence_out: [0; 256],
            started: Instant::now(),
            interrupted,
        })
    }

    /// The ports and their devices.
    pub fn plans(&self) -> &[PortPlan] {
        &self.plans
    }

    /// Whether ctrl-c was pressed.
    pub(crate) fn interrupted(&self) -> bool {
        self.interrupted.load(Ordering::SeqCst)
    }

    /// The next thing the ports report, waiting at most `timeout` (`None`: nothing came).
    pub(crate) fn recv(&mut self, timeout: Duration) -> Option<Inbound> {
        let inbound = &mut self.inbound;
        self.runtime
            .block_on(async { tokio::time::timeout(timeout, inbound.recv()).await })
            .ok()
            .flatten()
    }

    /// Queue a command for its device's port (the station's clock in the frame's timestamp).
    pub fn send(&mut self, id: u16, op: Op) -> Result<()> {
        let d = op.device();
        let ports: Vec<usize> = if d == device::CONTROLLER {
            (0..self.outbound.len()).collect()
        } else {
            self.route.get(&d).copied().into_iter().collect()
        };
        let seq = &mut self.sequence_out[usize::from(d)];
        let frame =
            Message::Command { id, op }.frame(d, *seq, self.started.elapsed().as_micros() as u64);
        *seq = seq.wrapping_add(1);
        let bytes = frame.encode();
        for port in ports {
            let tx = &self.outbound[port];
            // A port task that is reopening its port still takes the bytes; one that has ended
            // (the station is shutting down) cannot.
            if self.runtime.block_on(tx.send(bytes.clone())).is_err() {
                return Err(DaqError::Stopped {
                    reason: format!("port {} is closed", self.plans[port].path),
                });
            }
        }
        Ok(())
    }

    /// Send a heartbeat on every port every `interval`, for the controllers' watchdogs.
    pub(crate) fn start_heartbeat(&self, interval: Duration) {
        let frame = Message::Command {
            id: 0,
            op: Op::Heartbeat,
        }
        .frame(device::CONTROLLER, 0, 0)
        .encode();
        for tx in self.outbound.clone() {
            let frame = frame.clone();
            self.runtime.spawn(async move {
                let mut tick = tokio::time::interval(interval);
                loop {
                    tick.tick().await;
                    if tx.send(frame.clone()).await.is_err() {
                        return;
                    }
                }
            });
        }
    }

    /// The counters now.
    pub fn counters(&self) -> LinkCounters {
        let c = &self.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LinkCounters {
            crc_errors: get(&c.crc_errors),
            sequence_gaps: get(&c.sequence_gaps),
            resyncs: get(&c.resyncs),
            reconnects: get(&c.reconnects),
            frames: get(&c.frames),
        }
    }
}

/// One port's task.
struct PortTask {
    index: usize,
    plan: PortPlan,
    baud: u32,
    handshake_timeout: Duration,
    handshake_tries: u32,
    tx: mpsc::Sender<Inbound>,
    counters: Arc<Counters>,
}

/// Why a port's stream ended.
enum Ended {
    /// The station is gone: the task ends.
    Station,
    /// The port failed.
    Port(String),
}

impl PortTask {
    async fn run(self, mut outbound: mpsc::Receiver<Vec<u8>>) {
        let mut again = false;
        let mut decoder = Decoder::default();
        // Kept across reconnections: the frames a controller sent while its port was away
        // count as missing.
        let mut sequences = Sequences::default();
        loop {
            let connected = match self.connect(&mut decoder).await {
                Ok(c) => c,
                Err(reason) if !again => {
                    let _ = self
                        .tx
                        .send(Inbound::Refused {
                            port: self.index,
                            reason,
                        })
                        .await;
                    return;
                }
                Err(_) => {
                    if self.tx.is_closed() {
                        return;
                    }
                    tokio::time::sleep(REOPEN_INTERVAL).await;
                    continue;
                }
            };
            let (mut port, devices, time_us) = connected;
            if again {
                bump(&self.counters.reconnects, 1);
            }
            // Commands queued while the port was away were for a controller that never got
            // them; the station has timed them out.
            while outbound.try_recv().is_ok() {}
            let news = Inbound::Connected {
                port: self.index,
                devices,
                time_us,
                again,
            };
            if self.tx.send(news).await.is_err() {
                return;
            }
            match self
                .stream(&mut port, &mut outbound, &mut decoder, &mut sequences)
                .await
            {
                Ended::Station => return,
                Ended::Port(reason) => {
                    let lost = Inbound::Lost {
                        port: self.index,
                        reason,
                    };
                    if self.tx.send(lost).await.is_err() {
                        return;
                    }
                }
            }
            again = true;
            decoder = Decoder::default();
        }
    }

    /// Open the port and do the handshake: the devices and the controller's clock.
    async fn connect(
        &self,
        decoder: &mut Decoder,
    ) -> std::result::Result<(tokio_serial::SerialStream, Vec<DeviceInfo>, u64), String> {
        let path = &self.plan.path;
        let mut port = tokio_serial::new(path, self.baud)
            .open_native_async()
            .map_err(|e| format!("{path}: cannot open: {e}"))?;
        let hello = Message::Hello {
            version: VERSION,
            devices: self.plan.devices.clone(),
        }
        .frame(device::CONTROLLER, 0, 0)
        .encode();
        let mut buf = vec![0u8; 4096];
        let mut decoded = Vec::new();
        for _ in 0..self.handshake_tries {
            port.write_all(&hello)
                .await
                .map_err(|e| format!("{path}: cannot write: {e}"))?;
            let deadline = tokio::time::Instant::now() + self.handshake_timeout;
            loop {
                let n = match tokio::time::timeout_at(deadline, port.read(&mut buf)).await {
                    Err(_) => break,
                    Ok(Ok(0)) => return Err(format!("{path}: closed during the handshake")),
                    Ok(Ok(n)) => n,
                    Ok(Err(e)) => return Err(format!("{path}: cannot read: {e}")),
                };
                decoder.push(&buf[..n], &mut decoded);
                for d in decoded.drain(..) {
                    let Decoded::Frame(frame) = d else { continue };
                    if frame.kind != Kind::HelloAck {
                        // Samples of an earlier connection, still on their way.
                        continue;
                    }
                    let Ok(Some(Message::HelloAck { version, devices })) = Message::decode(&frame)
                    else {
                        return Err(format!("{path}: the handshake's answer does not decode"));
                    };
                    if version != VERSION {
                        return Err(format!(
                            "{path}: the controller speaks protocol version {version}; the station speaks {VERSION}"
                        ));
                    }
                    for &d in &self.plan.devices {
                        if !devices.iter().any(|i| i.device == d) {
                            return Err(format!(
                                "{path}: the controller has no {} (device {d})",
                                device::name(d)
                            ));
                        }
                    }
                    return Ok((port, devices, frame.time_us));
                }
            }
        }
        Err(format!(
            "{path}: no answer to the handshake ({} tries of {} ms)",
            self.handshake_tries,
            self.handshake_timeout.as_millis()
        ))
    }

    async fn stream(
        &self,
        port: &mut tokio_serial::SerialStream,
        outbound: &mut mpsc::Receiver<Vec<u8>>,
        decoder: &mut Decoder,
        sequences: &mut Sequences,
    ) -> Ended {
        let mut buf = vec![0u8; 8192];
        let mut decoded = Vec::new();
        loop {
            tokio::select! {
                read = port.read(&mut buf) => {
                    let n = match read {
                        Ok(0) => return Ended::Port("the port closed".to_string()),
                        Ok(n) => n,
                        Err(e) => return Ended::Port(e.to_string()),
                    };
                    decoder.push(&buf[..n], &mut decoded);
                    let received = Instant::now();
                    for d in decoded.drain(..) {
                        if !self.deliver(d, sequences, received).await {
                            return Ended::Station;
                        }
                    }
                }
                bytes = outbound.recv() => match bytes {
                    Some(bytes) => {
                        if let Err(e) = port.write_all(&bytes).await {
                            return Ended::Port(e.to_string());
                        }
                    }
                    None => return Ended::Station,
                },
            }
        }
    }

    /// Count a decoded frame or fault and pass the frame on; false when the station is gone.
    async fn deliver(&self, d: Decoded, sequences: &mut Sequences, received: Instant) -> bool {
        let c = &self.counters;
        let frame = match d {
            Decoded::Frame(frame) => frame,
            Decoded::Fault(Fault::Crc) => {
                bump(&c.crc_errors, 1);
                return true;
            }
            Decoded::Fault(_) => {
                bump(&c.resyncs, 1);
                return true;
            }
        };
        bump(&c.frames, 1);
        let missing = sequences.check(frame.device, frame.sequence);
        bump(&c.sequence_gaps, u64::from(missing));
        let message = match Message::decode(&frame) {
            Ok(Some(m)) => m,
            Ok(None) | Err(_) => {
                bump(&c.resyncs, 1);
                return true;
            }
        };
        self.tx
            .send(Inbound::Frame {
                port: self.index,
                frame,
                message,
                received,
            })
            .await
            .is_ok()
    }
}
