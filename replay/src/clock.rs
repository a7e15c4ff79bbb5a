//! The replay clock: the log's time advancing at `speed` × a time source's, paused, sought. The
//! source is a trait so that tests drive it by hand.

use std::time::{Duration, Instant};

/// Monotonic time since some origin.
pub trait TimeSource {
    /// Now.
    fn now(&self) -> Duration;
}

/// The wall clock.
#[derive(Debug, Clone, Copy)]
pub struct WallClock(Instant);

impl Default for WallClock {
    fn default() -> Self {
        WallClock(Instant::now())
    }
}

impl TimeSource for WallClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
}

/// Log time as a function of the source's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    speed: f64,
    paused: bool,
    /// At source time `anchor_source`, the log was at `anchor_log_s`.
    anchor_source: Duration,
    anchor_log_s: f64,
}

impl Clock {
    /// A clock at log time `start_s`, running at `speed`.
    pub fn new(source: &dyn TimeSource, start_s: f64, speed: f64) -> Clock {
        Clock {
            speed,
            paused: false,
            anchor_source: source.now(),
            anchor_log_s: start_s,
        }
    }

    /// The log time now.
    pub fn position(&self, source: &dyn TimeSource) -> f64 {
        if self.paused {
            self.anchor_log_s
        } else {
            let elapsed = source.now().saturating_sub(self.anchor_source);
            self.anchor_log_s + elapsed.as_secs_f64() * self.speed
        }
    }

    fn re_anchor(&mut self, source: &dyn TimeSource) {
        self.anchor_log_s = self.position(source);
        self.anchor_source = source.now();
    }

    /// Pause or resume.
    pub fn set_paused(&mut self, source: &dyn TimeSource, paused: bool) {
        self.re_anchor(source);
        self.paused = paused;
    }

    /// Whether paused.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Play at `speed` × real time from now on.
    pub fn set_speed(&mut self, source: &dyn TimeSource, speed: f64) {
        self.re_anchor(source);
        self.speed = speed;
    }

    /// The speed.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Jump to log time `t_s`.
    pub fn seek(&mut self, source: &dyn TimeSource, t_s: f64) {
        self.anchor_source = source.now();
        self.anchor_log_s = t_s;
    }
}
