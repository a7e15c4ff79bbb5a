//! A clock for what a computation costs on a shared machine: the calling thread's CPU time (the
//! `cpu-time` crate: the thread's CPU clock of the operating system), which other processes do
//! not inflate, or the wall clock where that is missing or the engine runs on several threads.

use std::time::Instant;

/// CPU time of the calling thread, s, and the clock's name; the wall clock where the thread's
/// CPU clock is missing.
pub struct Clock {
    wall: Instant,
    thread_cpu: Option<f64>,
}

fn thread_cpu_s() -> Option<f64> {
    cpu_time::ThreadTime::try_now()
        .ok()
        .map(|t| t.as_duration().as_secs_f64())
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

#[cfg(test)]
mod tests {
    use super::Clock;

    /// The thread's CPU clock counts this thread's work and not its sleep: 100 ms of spinning
    /// reads at least 10 ms (a loaded CI machine may run other tests' threads for most of the
    /// wall time), and 50 ms of sleep adds at most 10 ms (the wall clock would add 50).
    #[test]
    fn the_thread_clock_counts_work_not_sleep() {
        assert_eq!(
            Clock::name(1),
            "thread-cpu",
            "no thread CPU clock on this machine"
        );
        let clock = Clock::start(1);
        let spin = std::time::Instant::now();
        let mut x = 0u64;
        while spin.elapsed().as_millis() < 100 {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        let worked = clock.elapsed_s();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let slept = clock.elapsed_s() - worked;
        assert!(worked >= 0.01, "100 ms of spinning read {worked} s");
        assert!(slept <= 0.01, "50 ms of sleep read {slept} s");
    }
}
