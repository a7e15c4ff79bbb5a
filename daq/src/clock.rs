//! A clock for what a computation costs on a shared machine: the calling thread's CPU time
//! (Linux's per-thread scheduler statistics), which other processes do not inflate, or the
//! wall clock where that is missing or the engine runs on several threads.

use std::time::Instant;

/// CPU time of the calling thread, s, and the clock's name; the wall clock where Linux's
/// per-thread scheduler statistics are missing.
pub struct Clock {
    wall: Instant,
    thread_cpu: Option<f64>,
}

fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

impl Clock {
    /// A clock for an engine of `threads` force-loop threads: the thread's CPU clock counts one
    /// thread only, so more than one are timed on the wall clock.
    pub fn start(threads: usize) -> Clock {
        Clock {
            wall: Instant::now(),
            thread_cpu: if threads > 1 { None } else { thread_cpu_s() },
        }
    }

    /// Seconds since `start`, on the thread's CPU clock if it has one.
    pub fn elapsed_s(&self) -> f64 {
        match (self.thread_cpu, thread_cpu_s()) {
            (Some(a), Some(b)) => b - a,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }

    /// The clock [`Clock::start`] picks for `threads`: `thread-cpu` or `wall`.
    pub fn name(threads: usize) -> &'static str {
        if threads <= 1 && thread_cpu_s().is_some() {
            "thread-cpu"
        } else {
            "wall"
        }
    }
}
