//! The fault schedule of `--faults`: what to inject, at which time of the rig's clock.

/// One fault, at a time of the rig's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledFault {
    /// When, s of the rig's clock.
    pub at_s: f64,
    /// What.
    pub fault: Fault,
}

/// The faults `--faults` can inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// This many random bytes on the line.
    Garbage(usize),
    /// One byte flipped in each of the next this many frames.
    Corrupt(usize),
    /// The next this many displacement frames are not sent.
    Drop(usize),
    /// Nothing sent (and the rig stopped) for this long, s of wall time.
    Freeze(f64),
    /// The port closes (an unplug) and comes back after this long, s of wall time.
    Hangup(f64),
    /// One displacement sample far outside the sensor's range, and the event.
    Range,
    /// One gauge reading of 2000 N/m.
    OverPressure,
    /// From now on, commands are carried out but never answered (a controller whose replies
    /// are lost), while the samples stream on.
    Mute,
    /// The handshake is never answered (at any time: the controller is mute from the start).
    Silent,
    /// The e-stop button on the cell is pressed: every motion stopped, the event sent.
    Button,
}

/// Parse a fault schedule: `KIND@T[:ARG],…` with T in s of the rig's clock, e.g.
/// `garbage@0.5:64,drop@1:3,freeze@2:0.8,hangup@3:0.2,range@4,overpressure@5,mute@6,silent`.
pub fn parse_faults(spec: &str) -> std::result::Result<Vec<ScheduledFault>, String> {
    let mut faults = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if item == "silent" {
            faults.push(ScheduledFault {
                at_s: 0.0,
                fault: Fault::Silent,
            });
            continue;
        }
        let (kind, rest) = item
            .split_once('@')
            .ok_or_else(|| format!("'{item}': expected KIND@T[:ARG] (or silent)"))?;
        let (at, arg) = match rest.split_once(':') {
            Some((at, arg)) => (at, Some(arg)),
            None => (rest, None),
        };
        let at_s: f64 = at
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| format!("'{item}': the time '{at}' is not a number of seconds ≥ 0"))?;
        let count = |default: usize| match arg {
            None => Ok(default),
            Some(a) => a
                .parse::<usize>()
                .map_err(|_| format!("'{item}': '{a}' is not a count")),
        };
        let seconds = || match arg {
            None => Err(format!("'{item}': give the duration, {kind}@{at}:SECONDS")),
            Some(a) => a
                .parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s >= 0.0)
                .ok_or_else(|| format!("'{item}': '{a}' is not a number of seconds ≥ 0")),
        };
        let fault = match kind {
            "garbage" => Fault::Garbage(count(64)?),
            "corrupt" => Fault::Corrupt(count(1)?),
            "drop" => Fault::Drop(count(1)?),
            "freeze" => Fault::Freeze(seconds()?),
            "hangup" => Fault::Hangup(seconds()?),
            "range" => Fault::Range,
            "overpressure" => Fault::OverPressure,
            "mute" => Fault::Mute,
            "button" => Fault::Button,
            _ => {
                return Err(format!(
                    "'{item}': unknown fault '{kind}'; expected garbage, corrupt, drop, freeze, hangup, range, overpressure, mute, button or silent"
                ))
            }
        };
        faults.push(ScheduledFault { at_s, fault });
    }
    faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    Ok(faults)
}
