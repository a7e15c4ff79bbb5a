//! `shearcell replay`: the dashboard over a recorded log in the terminal, played on its own clock
//! at a chosen speed. A log still being written (or cut short) is followed: it is read again every
//! second and the new records join the timeline. The terminal is restored however the loop ends.

use std::path::Path;
use std::time::Duration;

use crossterm::event::{self, Event, KeyCode, KeyEventKind};
use ratatui::DefaultTerminal;

use crate::clock::{Clock, TimeSource, WallClock};
use crate::dashboard::{draw, View};
use crate::error::Result;
use crate::player::Player;
use crate::timeline::Timeline;

/// Seek step of the arrow keys, s.
const SEEK_S: f64 = 10.0;

fn load(path: &Path) -> Result<Timeline> {
    let log = shearcell_format::read_log(path)?;
    Timeline::from_log(&log, &path.display().to_string())
}

/// What a key does to the playback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Leave.
    Quit,
    /// Pause or resume.
    TogglePause,
    /// Move by this many seconds.
    Seek(f64),
    /// Multiply the speed.
    Speed(f64),
    /// To the next (true) or previous phase.
    Phase(bool),
    /// To the next (true) or previous training cycle.
    Cycle(bool),
    /// Paused: one step of [`STEP_S`] forward.
    Step,
    /// A digit of a cycle number to jump to.
    Digit(u32),
    /// Jump to the cycle typed.
    GoToCycle,
}

/// What one step moves while paused, s.
pub const STEP_S: f64 = 0.1;

/// The action of a key, if it has one.
pub fn action(key: KeyCode) -> Option<Action> {
    Some(match key {
        KeyCode::Char('q') | KeyCode::Esc => Action::Quit,
        KeyCode::Char(' ') => Action::TogglePause,
        KeyCode::Right => Action::Seek(SEEK_S),
        KeyCode::Left => Action::Seek(-SEEK_S),
        KeyCode::Char('+') | KeyCode::Char('=') => Action::Speed(2.0),
        KeyCode::Char('-') => Action::Speed(0.5),
        KeyCode::Char('n') => Action::Phase(true),
        KeyCode::Char('p') => Action::Phase(false),
        KeyCode::Char('c') => Action::Cycle(true),
        KeyCode::Char('C') => Action::Cycle(false),
        KeyCode::Char('s') => Action::Step,
        KeyCode::Char(c @ '0'..='9') => Action::Digit(c.to_digit(10)?),
        KeyCode::Enter => Action::GoToCycle,
        _ => return None,
    })
}

/// Apply an action (`typed`: the cycle number typed so far); returns false to quit.
pub fn perform(
    a: Action,
    player: &mut Player,
    clock: &mut Clock,
    source: &dyn TimeSource,
    typed: &mut Option<u32>,
) -> bool {
    let now = clock.position(source);
    match a {
        Action::Step => {
            clock.set_paused(source, true);
            clock.seek(source, (now + STEP_S).min(player.timeline.end_s));
        }
        Action::Digit(d) => {
            *typed = Some(typed.unwrap_or(0).saturating_mul(10).saturating_add(d));
            return true;
        }
        Action::GoToCycle => {
            if let Some(t) = typed.and_then(|n| player.cycle_start(n)) {
                clock.seek(source, t);
            }
        }
        Action::Quit => return false,
        Action::TogglePause => clock.set_paused(source, !clock.paused()),
        Action::Seek(d) => clock.seek(source, (now + d).clamp(0.0, player.timeline.end_s)),
        Action::Speed(f) => clock.set_speed(source, (clock.speed() * f).clamp(1.0 / 64.0, 4096.0)),
        Action::Phase(forward) => {
            if let Some(t) = player.phase_boundary(forward) {
                clock.seek(source, t);
            }
        }
        Action::Cycle(forward) => {
            let current = player.state.phase.as_ref().map_or(0, |p| p.1);
            let target = if forward {
                current + 1
            } else {
                current.saturating_sub(1).max(1)
            };
            if let Some(t) = player.cycle_start(target) {
                clock.seek(source, t);
            }
        }
    }
    *typed = None;
    true
}

/// Play `path` at `speed` in the terminal until the user quits.
pub fn replay(path: &Path, speed: f64) -> Result<()> {
    crate::require_terminal()?;
    let timeline = load(path)?;
    let mut terminal = ratatui::try_init()?;
    let result = run(&mut terminal, path, timeline, speed);
    ratatui::restore();
    result
}

fn run(terminal: &mut DefaultTerminal, path: &Path, timeline: Timeline, speed: f64) -> Result<()> {
    let source = WallClock::default();
    let mut clock = Clock::new(&source, 0.0, speed);
    let mut player = Player::new(timeline);
    let colour = std::env::var_os("NO_COLOR").is_none();
    let mut last_reload = source.now();
    let mut typed = None;
    loop {
        // Follow a log that is still growing.
        if player.timeline.truncated.is_some()
            && source.now().saturating_sub(last_reload) > Duration::from_secs(1)
        {
            last_reload = source.now();
            if let Ok(t) = load(path) {
                if t.records.len() > player.timeline.records.len() {
                    let at = player.position_s();
                    player = Player::new(t);
                    player.seek(at);
                }
            }
        }
        let t = clock.position(&source).min(player.timeline.end_s);
        player.seek(t);
        let view = View {
            source: &player.timeline.source,
            position_s: player.position_s(),
            end_s: player.timeline.end_s,
            speed: clock.speed(),
            paused: clock.paused(),
            cycles: player.timeline.cycles,
            shear_duration_s: player.timeline.shear_duration_s,
            colour,
            live: false,
            dropped_for_view: 0,
        };
        terminal.draw(|f| draw(f, &player.state, &view))?;
        if event::poll(Duration::from_millis(50))? {
            if let Event::Key(k) = event::read()? {
                if k.kind == KeyEventKind::Press {
                    if let Some(a) = action(k.code) {
                        if !perform(a, &mut player, &mut clock, &source, &mut typed) {
                            return Ok(());
                        }
                    }
                }
            }
        }
    }
}
