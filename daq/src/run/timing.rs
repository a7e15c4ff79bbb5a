//! Where a run's time goes: how long each pressure step held on the rig's clock (from the log's
//! `/protocol/phase` events), how many engine steps that took (from `/sim/diagnostics`' dt, on a
//! simulated rig), and the wall time (from the executor's [`StepRecord`]s, when the run was in
//! this process), summed by pressure and by cycle.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::run::executor::StepRecord;
use crate::Result;
use shearcell_format::messages::{
    decode, PhaseEvent, PhaseKind, ProtocolPhase, SimDiagnostics, PROTOCOL_PHASE, SIM_DIAGNOSTICS,
};
use shearcell_format::Log;

/// One pressure step's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTime {
    /// The phase it belongs to.
    pub kind: PhaseKind,
    /// Its training cycle (0 outside training).
    pub cycle: u32,
    /// The pressure target, N/m.
    pub target_n_per_m: f64,
    /// How long it held, s of the rig's clock (from the phase's start or the step before).
    pub rig_time_s: f64,
    /// Engine steps it took, from the diagnostics' dt over the step (None without diagnostics).
    pub engine_steps: Option<f64>,
    /// Wall time, s (None when only the log is known).
    pub wall_time_s: Option<f64>,
}

/// The steps of a log (read from `source`), from its `/protocol/phase` events; the engine steps
/// from the dt of each `/sim/diagnostics` sample over the interval to the next (dt held until
/// then).
pub fn from_log(log: &Log, source: &str) -> Result<Vec<StepTime>> {
    let events: Vec<ProtocolPhase> = log
        .topic(PROTOCOL_PHASE)
        .map(|m| decode(source, &m.data))
        .collect::<std::result::Result<_, _>>()?;
    let diagnostics: Vec<SimDiagnostics> = log
        .topic(SIM_DIAGNOSTICS)
        .map(|m| decode(source, &m.data))
        .collect::<std::result::Result<_, _>>()?;
    let mut steps = Vec::new();
    let mut since = 0.0;
    for e in &events {
        match e.event {
            PhaseEvent::Start => since = e.t_s,
            PhaseEvent::Step => {
                steps.push(StepTime {
                    kind: e.phase,
                    cycle: e.cycle,
                    target_n_per_m: e.target_pressure_n_per_m,
                    rig_time_s: e.t_s - since,
                    engine_steps: engine_steps(&diagnostics, since, e.t_s),
                    wall_time_s: None,
                });
                since = e.t_s;
            }
            PhaseEvent::End => {}
        }
    }
    Ok(steps)
}

/// Engine steps in [from_s, to_s]: each diagnostics sample's interval to the next over its dt.
fn engine_steps(diagnostics: &[SimDiagnostics], from_s: f64, to_s: f64) -> Option<f64> {
    let mut steps = 0.0;
    let mut any = false;
    for (d, next) in diagnostics.iter().zip(diagnostics.iter().skip(1)) {
        let (a, b) = (d.t_s.max(from_s), next.t_s.min(to_s));
        if b > a && d.dt_s > 0.0 {
            steps += (b - a) / d.dt_s;
            any = true;
        }
    }
    any.then_some(steps)
}

/// The wall times of a run executed here, added to its log's steps (in the same order).
pub fn with_wall_times(mut steps: Vec<StepTime>, records: &[StepRecord]) -> Vec<StepTime> {
    for (s, r) in steps.iter_mut().zip(records) {
        s.wall_time_s = Some(r.wall_time_s);
    }
    steps
}

/// Totals of some steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals {
    /// Steps counted.
    pub steps: usize,
    /// Rig time, s.
    pub rig_time_s: f64,
    /// Engine steps (where known).
    pub engine_steps: f64,
    /// Wall time, s (None where no step's is known).
    pub wall_time_s: Option<f64>,
}

impl Totals {
    fn add(&mut self, s: &StepTime) {
        self.steps += 1;
        self.rig_time_s += s.rig_time_s;
        self.engine_steps += s.engine_steps.unwrap_or(0.0);
        if let Some(w) = s.wall_time_s {
            self.wall_time_s = Some(self.wall_time_s.unwrap_or(0.0) + w);
        }
    }
}

/// Totals over all steps.
pub fn total(steps: &[StepTime]) -> Totals {
    let mut t = Totals::default();
    steps.iter().for_each(|s| t.add(s));
    t
}

/// The table: by pressure target and direction (compressing or not), and by cycle: means per
/// step of the rig time (in `time_unit_s`: a simulated scene's √(d/g), or 1 for seconds), the
/// engine steps and the wall time, and the mean dt (rig time per engine step, same unit).
pub fn table(steps: &[StepTime], time_unit_s: f64) -> String {
    let mut by_pressure: BTreeMap<(u64, bool), Totals> = BTreeMap::new();
    let mut by_cycle: BTreeMap<u32, Totals> = BTreeMap::new();
    for s in steps {
        let compressing = !matches!(s.kind, PhaseKind::Decompress);
        by_pressure
            .entry((s.target_n_per_m.to_bits(), compressing))
            .or_default()
            .add(s);
        by_cycle.entry(s.cycle).or_default().add(s);
    }
    let row = |out: &mut String, label: String, t: &Totals| {
        let n = t.steps.max(1) as f64;
        // The mean dt over these steps (rig time per engine step), in the same time unit.
        let dt = if t.engine_steps > 0.0 {
            format!("{:.4e}", t.rig_time_s / time_unit_s / t.engine_steps)
        } else {
            "-".to_string()
        };
        let wall = t
            .wall_time_s
            .map_or("-".to_string(), |w| format!("{:.3}", w / n));
        let _ = writeln!(
            out,
            "{label:<24} {:>5} {:>12.2} {:>14.0} {dt:>11} {wall:>10}",
            t.steps,
            t.rig_time_s / time_unit_s / n,
            t.engine_steps / n,
        );
    };
    let header = format!(
        "{:<24} {:>5} {:>12} {:>14} {:>11} {:>10}\n",
        "", "steps", "time units", "engine steps", "mean dt", "wall s"
    );
    let mut out = format!("per step, by pressure target (means)\n{header}");
    let mut keys: Vec<_> = by_pressure.keys().copied().collect();
    keys.sort_by(|a, b| {
        f64::from_bits(a.0)
            .total_cmp(&f64::from_bits(b.0))
            .then(b.1.cmp(&a.1))
    });
    for k in keys {
        let arrow = if k.1 { "up" } else { "down" };
        row(
            &mut out,
            format!("{:.4} N/m {arrow}", f64::from_bits(k.0)),
            &by_pressure[&k],
        );
    }
    let _ = write!(out, "per step, by cycle (means)\n{header}");
    for (cycle, t) in &by_cycle {
        row(&mut out, format!("cycle {cycle}"), t);
    }
    let all = total(steps);
    let _ = writeln!(
        out,
        "all {} steps: {:.2} time units, {:.0} engine steps, {} wall",
        all.steps,
        all.rig_time_s / time_unit_s,
        all.engine_steps,
        all.wall_time_s
            .map_or("no".to_string(), |w| format!("{w:.3} s"))
    );
    out
}
