//! Playback: a [`Timeline`] folded into a dashboard [`State`] up to a position, forwards
//! incrementally, backwards by folding again from the start; seeking by time, by phase and to a
//! training cycle.

use crate::state::State;
use crate::timeline::Timeline;

/// A timeline being played.
#[derive(Debug, Clone)]
pub struct Player {
    /// What is played.
    pub timeline: Timeline,
    /// The state at the position.
    pub state: State,
    next: usize,
    position_s: f64,
}

impl Player {
    /// A player at the start of `timeline`.
    pub fn new(timeline: Timeline) -> Player {
        Player {
            timeline,
            state: State::default(),
            next: 0,
            position_s: 0.0,
        }
    }

    /// The position, s.
    pub fn position_s(&self) -> f64 {
        self.position_s
    }

    /// Move to `t_s` (clamped to the timeline), applying every record up to it.
    pub fn seek(&mut self, t_s: f64) {
        let t = t_s.clamp(0.0, self.timeline.end_s);
        if t < self.position_s {
            self.state = State::default();
            self.next = 0;
        }
        let phi = self.timeline.phi;
        while let Some((rt, r)) = self.timeline.records.get(self.next) {
            if *rt > t {
                break;
            }
            self.state.apply(*rt, r, phi.as_ref());
            self.next += 1;
        }
        self.position_s = t;
    }

    /// The start of the next (`forward`) or previous phase, if there is one.
    pub(crate) fn phase_boundary(&self, forward: bool) -> Option<f64> {
        let starts = self.timeline.phase_starts();
        let now = self.position_s;
        if forward {
            starts.iter().map(|s| s.0).find(|&t| t > now + 1e-9)
        } else {
            starts.iter().map(|s| s.0).rev().find(|&t| t < now - 1e-9)
        }
    }

    /// The start of training cycle `cycle`, if the run has it.
    pub fn cycle_start(&self, cycle: u32) -> Option<f64> {
        self.timeline
            .phase_starts()
            .into_iter()
            .find(|s| s.1 == "compress" && s.2 == cycle)
            .map(|s| s.0)
    }
}
