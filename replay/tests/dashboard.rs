//! The replay clock against a mocked time source; the player's seeking; the dashboard drawn with
//! ratatui's TestBackend over fixed recordings (insta snapshots), at full size, tiny and without
//! colour.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::time::Duration;

use ratatui::backend::TestBackend;
use ratatui::Terminal;
use shearcell_daq::run::executor::execute;
use shearcell_daq::run::protocol;
use shearcell_daq::run::rig::Rig;
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::kinematic::KinematicRig;
use shearcell_daq::simulated::record::{create_run_log, ProtocolSource};
use shearcell_format::{read_log, LogWriter};
use shearcell_replay::app::{perform, Action};
use shearcell_replay::clock::{Clock, TimeSource};
use shearcell_replay::dashboard::{draw, View};
use shearcell_replay::player::Player;
use shearcell_replay::timeline::Timeline;
use shearcell_sim::Scene;

/// A time source moved by hand.
#[derive(Default)]
struct Manual(Cell<Duration>);

impl Manual {
    fn advance(&self, s: f64) {
        self.0.set(self.0.get() + Duration::from_secs_f64(s));
    }
}

impl TimeSource for Manual {
    fn now(&self) -> Duration {
        self.0.get()
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn the_clock_runs_at_its_speed_pauses_and_seeks() {
    let src = Manual::default();
    let mut c = Clock::new(&src, 5.0, 2.0);
    src.advance(1.5);
    assert_eq!(c.position(&src), 8.0);
    c.set_paused(&src, true);
    src.advance(10.0);
    assert_eq!(c.position(&src), 8.0);
    c.set_paused(&src, false);
    c.set_speed(&src, 0.5);
    src.advance(2.0);
    assert_eq!(c.position(&src), 9.0);
    c.seek(&src, 1.0);
    assert_eq!(c.position(&src), 1.0);
    src.advance(4.0);
    assert_eq!(c.position(&src), 3.0);
}

/// The repository's short protocol run on `rig` over `scene`, recorded and read back.
fn recording(
    dir: &Path,
    scene: &str,
    rig: impl FnOnce(Scene, &protocol::Protocol) -> Box<dyn Rig>,
) -> Timeline {
    let file = root().join("tests/data/short-protocol.toml");
    let p = protocol::load(&file).unwrap();
    let scene = Scene::load(&root().join(scene)).unwrap();
    let path = dir.join("run.mcap");
    let text = std::fs::read_to_string(&file).unwrap();
    let source = ProtocolSource {
        source: "short-protocol.toml",
        text: &text,
    };
    let mut log = create_run_log(&path, &scene, "", Some(&source)).unwrap();
    let mut rig = rig(scene, &p);
    execute(&p, rig.as_mut(), &mut log).unwrap();
    log.finish().unwrap();
    Timeline::from_log(&read_log(&path).unwrap(), "run.mcap").unwrap()
}

/// The kinematic rig (deterministic, no physics).
fn kinematic_recording(dir: &Path) -> Timeline {
    recording(dir, "tests/data/kinematic-sample.toml", |_, p| {
        Box::new(KinematicRig::new(p.spec.sampling))
    })
}

/// The small DEM pack, with /sim/particles.
fn dem_recording(dir: &Path) -> Timeline {
    recording(dir, "tests/data/dem-rig-small.toml", |scene, p| {
        Box::new(DemRig::for_protocol(scene, p).unwrap())
    })
}

#[test]
fn seeking_back_gives_the_state_a_fresh_pass_gives() {
    let dir = tempfile::tempdir().unwrap();
    let t = kinematic_recording(dir.path());
    let mut a = Player::new(t.clone());
    a.seek(t.end_s);
    a.seek(0.5 * t.end_s);
    let mut b = Player::new(t.clone());
    b.seek(0.5 * t.end_s);
    assert_eq!(a.state.steps, b.state.steps);
    assert_eq!(a.state.phase, b.state.phase);
    assert_eq!(a.state.delta, b.state.delta);
    // Phase and cycle jumps land on the events' times.
    let starts = t.phase_starts();
    assert_eq!(a.cycle_start(1), Some(starts[1].0));
    let mut p = Player::new(t.clone());
    let src = Manual::default();
    let mut clock = Clock::new(&src, 0.0, 1.0);
    let mut typed = None;
    assert!(perform(
        Action::Phase(true),
        &mut p,
        &mut clock,
        &src,
        &mut typed
    ));
    assert_eq!(clock.position(&src), starts[1].0);
    p.seek(clock.position(&src));
    assert!(perform(
        Action::Phase(true),
        &mut p,
        &mut clock,
        &src,
        &mut typed
    ));
    assert_eq!(clock.position(&src), starts[2].0);
    // Typed "1", Enter: to cycle 1's compression.
    perform(Action::Digit(1), &mut p, &mut clock, &src, &mut typed);
    perform(Action::GoToCycle, &mut p, &mut clock, &src, &mut typed);
    assert_eq!(clock.position(&src), starts[1].0);
    assert_eq!(typed, None);
    // A step pauses and moves 0.1 s.
    perform(Action::Step, &mut p, &mut clock, &src, &mut typed);
    assert!(clock.paused());
    src.advance(5.0);
    assert!((clock.position(&src) - (starts[1].0 + 0.1)).abs() < 1e-12);
    assert!(!perform(Action::Quit, &mut p, &mut clock, &src, &mut typed));
}

fn render(t: &Timeline, at: f64, (w, h): (u16, u16), colour: bool) -> Terminal<TestBackend> {
    let mut p = Player::new(t.clone());
    p.seek(at);
    let view = View {
        source: &t.source,
        position_s: p.position_s(),
        end_s: t.end_s,
        speed: 1.0,
        paused: false,
        cycles: t.cycles,
        shear_duration_s: t.shear_duration_s,
        colour,
        live: false,
        dropped_for_view: 0,
    };
    let mut term = Terminal::new(TestBackend::new(w, h)).unwrap();
    term.draw(|f| draw(f, &p.state, &view)).unwrap();
    term
}

#[test]
fn the_dashboard_of_a_kinematic_run_mid_shear() {
    let dir = tempfile::tempdir().unwrap();
    let t = kinematic_recording(dir.path());
    let shear = t
        .phase_starts()
        .into_iter()
        .find(|s| s.1 == "shear")
        .unwrap()
        .0;
    let term = render(&t, shear + 0.2, (120, 40), true);
    let text = format!("{}", term.backend());
    assert!(text.contains("shear: 0.2 s of 0.32 s"), "{text}");
    assert!(text.contains("D so far = "), "{text}");
    insta::assert_snapshot!("kinematic_mid_shear", term.backend());
}

#[test]
fn the_dashboard_of_a_dem_run_shows_its_packing_and_diagnostics() {
    let dir = tempfile::tempdir().unwrap();
    let t = dem_recording(dir.path());
    let term = render(&t, 1.0, (120, 40), true);
    let text = format!("{}", term.backend());
    assert!(text.contains("engine: Φ"), "{text}");
    assert!(!text.contains("no /sim/particles"), "{text}");
    insta::assert_snapshot!("dem_in_training", term.backend());
}

#[test]
fn tiny_and_colourless_terminals_draw_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let t = kinematic_recording(dir.path());
    for size in [(40, 12), (39, 11), (20, 5), (1, 1), (200, 60)] {
        for colour in [true, false] {
            for at in [0.0, 0.5 * t.end_s, t.end_s] {
                render(&t, at, size, colour);
            }
        }
    }
    let tiny = format!("{}", render(&t, t.end_s, (30, 6), false).backend());
    assert!(tiny.contains("shearcell"), "{tiny}");
}

#[test]
fn a_lagging_live_view_drops_its_messages_never_the_recordings() {
    use shearcell_format::messages::StagePosition;
    use shearcell_format::LogOptions;
    use shearcell_replay::live::{feed, Shared};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let mut log = LogWriter::create(&path, LogOptions::default()).unwrap();
    let shared = Shared::default();
    // A view of 8 messages that nobody reads: the slowest dashboard there is.
    let (tap, rx) = feed(8, &shared);
    log.set_tap(tap);
    for k in 0..1000 {
        log.log(&StagePosition {
            t_s: f64::from(k) * 0.01,
            position_m: 0.1,
        })
        .unwrap();
    }
    // The e-stop stops the run at its next message, which is still recorded.
    shared
        .estop
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let stopped = log.log(&StagePosition {
        t_s: 10.0,
        position_m: 0.1,
    });
    assert!(
        matches!(stopped, Err(shearcell_format::LogError::Stopped { .. })),
        "{stopped:?}"
    );
    log.finish().unwrap();
    let back = read_log(&path).unwrap();
    assert!(back.truncated.is_none());
    assert_eq!(back.messages.len(), 1001);
    assert_eq!(rx.try_iter().count(), 8);
    assert_eq!(
        shared.dropped.load(std::sync::atomic::Ordering::Relaxed),
        992
    );
}
