//! The station's interlocks, pure: each reading is checked against the limits of rig.toml and
//! the protocol, and a trip says its cause in words that go into the log. The serial rig acts
//! on a trip (every motion stopped, the run ended with its log finished).

use std::time::{Duration, Instant};

use serde::Deserialize;

/// The interlocks the station enforces on what it receives: rig.toml's `[safety]` table
/// (its values are checked where rig.toml is read, `serial::config`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// The gauge may exceed the protocol's P_max by this much before the stage is stopped,
    /// N/m. Default 30 (10% of the cell's 300 N/m).
    #[serde(default = "default_margin")]
    pub over_pressure_margin_n_per_m: f64,
    /// The gap's soft travel limits [min, max], m (default: none).
    #[serde(default)]
    pub soft_limits_m: Option<[f64; 2]>,
    /// No displacement frame for this long stops all motion, ms; a lost port is reopened
    /// until then. Default 500.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u64,
    /// The displacement sensor's range [min, max], m: a sample outside is counted and reported
    /// as out of range (recorded as measured, never clipped). Default: none (a simulated rig's
    /// sensor follows the boundary through the whole training, centimetres).
    #[serde(default)]
    pub displacement_range_m: Option<[f64; 2]>,
    /// The force gauge's range, N/m (a reading above it is out of range). Default 1000.
    #[serde(default = "default_gauge_range")]
    pub gauge_range_n_per_m: f64,
}

fn default_margin() -> f64 {
    30.0
}
fn default_watchdog_ms() -> u64 {
    500
}
fn default_gauge_range() -> f64 {
    1000.0
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            over_pressure_margin_n_per_m: default_margin(),
            soft_limits_m: None,
            watchdog_ms: default_watchdog_ms(),
            displacement_range_m: None,
            gauge_range_n_per_m: default_gauge_range(),
        }
    }
}

/// The limits in force for a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interlocks {
    /// The gauge above this stops the stage, N/m: P_max plus the margin.
    pub over_pressure_n_per_m: f64,
    /// The protocol's P_max, N/m (for the trip's message).
    pub max_pressure_n_per_m: f64,
    /// The gap's soft travel limits, m.
    pub soft_limits_m: Option<[f64; 2]>,
    /// No displacement frame for this long stops all motion.
    pub watchdog: Duration,
}

impl Interlocks {
    /// The limits of a protocol with this P_max under `safety`.
    pub fn new(safety: &SafetyConfig, max_pressure_n_per_m: f64) -> Interlocks {
        Interlocks {
            over_pressure_n_per_m: max_pressure_n_per_m + safety.over_pressure_margin_n_per_m,
            max_pressure_n_per_m,
            soft_limits_m: safety.soft_limits_m,
            watchdog: Duration::from_millis(safety.watchdog_ms),
        }
    }

    /// A gauge reading: the cause of a trip, if it trips.
    pub fn gauge(&self, pressure_n_per_m: f64) -> Option<String> {
        (pressure_n_per_m > self.over_pressure_n_per_m).then(|| {
            format!(
                "over-pressure: the gauge read {pressure_n_per_m:.3} N/m, above {:.3} N/m (the protocol's P_max {:.3} N/m + rig.toml safety.over_pressure_margin_n_per_m {:.3} N/m)",
                self.over_pressure_n_per_m,
                self.max_pressure_n_per_m,
                self.over_pressure_n_per_m - self.max_pressure_n_per_m
            )
        })
    }

    /// A stage reading (the gap): the cause of a trip, if it trips.
    pub fn gap(&self, gap_m: f64) -> Option<String> {
        let [lo, hi] = self.soft_limits_m?;
        (!(lo..=hi).contains(&gap_m)).then(|| {
            let d = digits_for(gap_m, [lo, hi]);
            format!(
                "soft travel limits: the gap {gap_m:.d$} m is outside [{lo:.d$}, {hi:.d$}] m (rig.toml safety.soft_limits_m)"
            )
        })
    }

    /// The watchdog at `now`, the last displacement frame having come at `last`.
    pub fn watchdog(&self, last: Instant, now: Instant) -> Option<String> {
        let quiet = now.saturating_duration_since(last);
        (quiet > self.watchdog).then(|| {
            format!(
                "watchdog: no displacement frame for {} ms (limit {} ms, rig.toml safety.watchdog_ms)",
                quiet.as_millis(),
                self.watchdog.as_millis()
            )
        })
    }
}

/// The decimals (3 to 9) that tell `a` from `b` in a message: mm where they differ by more,
/// down to the nm where a reading passed its limit by a hair.
fn digits_apart(a: f64, b: f64) -> usize {
    (3..=9)
        .find(|&d| format!("{a:.d$}") != format!("{b:.d$}"))
        .unwrap_or(9)
}

/// The decimals that tell a reading and the two limits of a range apart from each other.
pub(crate) fn digits_for(value: f64, [lo, hi]: [f64; 2]) -> usize {
    digits_apart(value, lo)
        .max(digits_apart(value, hi))
        .max(digits_apart(lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Interlocks {
        Interlocks::new(
            &SafetyConfig {
                soft_limits_m: Some([0.01, 0.2]),
                ..SafetyConfig::default()
            },
            100.0,
        )
    }

    #[test]
    fn over_pressure_trips_above_p_max_plus_margin_only() {
        let l = limits();
        assert_eq!(l.gauge(129.9), None);
        assert!(l
            .gauge(130.1)
            .is_some_and(|c| c.starts_with("over-pressure: the gauge read 130.100 N/m, above 130.000 N/m (the protocol's P_max 100.000 N/m + rig.toml safety.over_pressure_margin_n_per_m 30.000 N/m)")));
    }

    #[test]
    fn soft_limits_trip_outside_and_not_at_the_limits() {
        let l = limits();
        assert_eq!(l.gap(0.01), None);
        assert_eq!(l.gap(0.2), None);
        assert!(l.gap(0.009).is_some());
        assert_eq!(
            l.gap(0.93).as_deref(),
            Some("soft travel limits: the gap 0.930 m is outside [0.010, 0.200] m (rig.toml safety.soft_limits_m)")
        );
        // A hair beyond the limit is told from it.
        assert!(
            l.gap(0.2000004).is_some_and(
                |c| c.contains("the gap 0.2000004 m is outside [0.0100000, 0.2000000] m")
            )
        );
        assert_eq!(
            Interlocks {
                soft_limits_m: None,
                ..l
            }
            .gap(5.0),
            None
        );
    }

    #[test]
    fn the_watchdog_trips_after_its_time() {
        let l = limits();
        let t = Instant::now();
        assert_eq!(l.watchdog(t, t + Duration::from_millis(500)), None);
        assert!(l.watchdog(t, t + Duration::from_millis(501)).is_some());
        // A clock that runs backwards (never on Instant) does not trip it.
        assert_eq!(l.watchdog(t + Duration::from_secs(1), t), None);
    }
}
