//! The simulated rig behind a pseudo-terminal (`shearcell simrig`): the controllers' firmware
//! emulated over a simulated [`Rig`], speaking the rig protocol on the master side of a pty
//! whose slave is reached through a symlink, so the station cannot tell it from the cell. The
//! rig's clock is the controller's; it runs paced to the wall clock (or faster, or unpaced).
//! Faults are injected on a schedule of the rig's clock, for demonstrations and tests.
//!
//! [`faults`] parses the fault schedule; `pty` is the pseudo-terminal and its reader thread;
//! `controller` emulates the controllers' firmware over the rig.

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

mod controller;
mod faults;
mod pty;

use controller::Controller;
pub use faults::{parse_faults, Fault, ScheduledFault};
use pty::Pty;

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
