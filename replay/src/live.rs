//! The live dashboard of a run in progress. The recorder's [`Tap`] hands every message it has
//! written to a bounded channel without ever waiting: when the dashboard lags, messages for the
//! view are dropped and counted, never samples of the recording. The dashboard runs on a thread
//! of its own over that view; q closes it (the recording goes on), e is the e-stop (the run stops
//! at its next message and its log is finished).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use crossterm::event::{self, Event, KeyCode, KeyEventKind};
use shearcell_format::{PhiGeometry, Tap};

use crate::dashboard::{draw, View};
use crate::state::State;

use crate::timeline::decode_record;

/// Messages the view may hold before it drops.
pub const VIEW_CAPACITY: usize = 4096;

/// What the dashboard knows of the run before it starts.
#[derive(Debug, Clone, Default)]
pub struct LiveMeta {
    /// The log being written.
    pub source: String,
    /// Training cycles of the protocol.
    pub cycles: Option<u32>,
    /// Shear duration, s.
    pub shear_duration_s: Option<f64>,
    /// Φ from the gap.
    pub phi: Option<PhiGeometry>,
}

/// The recorder's side of the view: counters shared with the dashboard.
#[derive(Debug, Clone, Default)]
pub struct Shared {
    /// Messages the view dropped.
    pub dropped: Arc<AtomicU64>,
    /// Set by the e-stop key.
    pub estop: Arc<AtomicBool>,
}

/// A tap feeding a bounded view of `capacity` messages, and the view's receiving end.
pub fn feed(capacity: usize, shared: &Shared) -> (Tap, Receiver<(String, Vec<u8>)>) {
    let (tx, rx): (SyncSender<(String, Vec<u8>)>, _) = mpsc::sync_channel(capacity);
    let s = shared.clone();
    let tap: Tap = Box::new(move |topic, data| {
        if s.estop.load(Ordering::Relaxed) {
            return Err("e-stop from the dashboard".to_string());
        }
        match tx.try_send((topic.to_string(), data.to_vec())) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                s.dropped.fetch_add(1, Ordering::Relaxed);
            }
            // The dashboard was closed: the recording goes on.
            Err(TrySendError::Disconnected(_)) => {}
        }
        Ok(())
    });
    (tap, rx)
}

/// A running live dashboard.
pub struct Live {
    /// Counters shared with the recorder.
    pub shared: Shared,
    thread: std::thread::JoinHandle<Result<(), String>>,
}

impl Live {
    /// Start the dashboard on its own thread; give the returned tap to the log writer.
    pub fn start(meta: LiveMeta) -> (Tap, Live) {
        let shared = Shared::default();
        let (tap, rx) = feed(VIEW_CAPACITY, &shared);
        let s = shared.clone();
        let thread = std::thread::spawn(move || {
            // A terminal that cannot be taken ends the dashboard, not the run: the recorder's
            // tap finds the view gone and the run records on.
            let mut terminal = ratatui::try_init().map_err(|e| format!("dashboard: {e}"))?;
            let result = run(&mut terminal, &meta, &rx, &s);
            ratatui::restore();
            result
        });
        (tap, Live { shared, thread })
    }

    /// Wait for the dashboard to be closed (q), after the run has ended.
    pub fn wait(self) -> Result<(), String> {
        self.thread
            .join()
            .map_err(|_| "the dashboard thread panicked".to_string())?
    }
}

fn run(
    terminal: &mut ratatui::DefaultTerminal,
    meta: &LiveMeta,
    rx: &Receiver<(String, Vec<u8>)>,
    shared: &Shared,
) -> Result<(), String> {
    let mut state = State::default();
    let mut finished = false;
    let colour = std::env::var_os("NO_COLOR").is_none();
    loop {
        // Everything that arrived since the last frame.
        loop {
            match rx.try_recv() {
                Ok((topic, data)) => {
                    if let Ok(Some((t, r))) = decode_record(&meta.source, &topic, &data) {
                        state.apply(t, &r, meta.phi.as_ref());
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    finished = true;
                    break;
                }
            }
        }
        let source = if finished {
            format!("{} — run finished, q to close", meta.source)
        } else {
            meta.source.clone()
        };
        let view = View {
            source: &source,
            position_s: state.t_s,
            end_s: state.t_s,
            speed: 1.0,
            paused: false,
            cycles: meta.cycles,
            shear_duration_s: meta.shear_duration_s,
            colour,
            live: true,
            dropped_for_view: shared.dropped.load(Ordering::Relaxed),
        };
        terminal
            .draw(|f| draw(f, &state, &view))
            .map_err(|e| e.to_string())?;
        if event::poll(Duration::from_millis(50)).map_err(|e| e.to_string())? {
            if let Event::Key(k) = event::read().map_err(|e| e.to_string())? {
                if k.kind == KeyEventKind::Press {
                    match k.code {
                        KeyCode::Char('q') | KeyCode::Esc => return Ok(()),
                        KeyCode::Char('e') => shared.estop.store(true, Ordering::Relaxed),
                        _ => {}
                    }
                }
            }
        }
    }
}
