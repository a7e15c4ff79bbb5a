//! `shearcell simrig`: the simulated rig served on a pseudo-terminal, speaking the rig protocol,
//! until stopped.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use shearcell_daq::run::protocol;
use shearcell_daq::serial::simrig;

use crate::exit::{Failure, Outcome};

// Serve the simulated rig on a pseudo-terminal.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The simulated rig's file: a scene, whose `[rig] fidelity` picks analytic or dem (the
    /// default), or `[rig] fidelity = "kinematic"` alone (no pack; scenes/kinematic-rig.toml).
    #[arg(long, value_name = "SCENE.toml")]
    scene: PathBuf,
    /// Where the pseudo-terminal appears (a symlink to it); with --per-device, a folder
    /// where one appears per device (stage, gauge, sensor, clamps, drive).
    #[arg(long, value_name = "PATH")]
    link: PathBuf,
    /// One port per device instead of one multiplexing controller.
    #[arg(long)]
    per_device: bool,
    /// Faults on a schedule of the rig's clock, e.g.
    /// garbage@0.5:64,corrupt@1:2,drop@1.5:3,freeze@2:0.8,hangup@3:0.2,range@4,overpressure@5,mute@6,silent
    #[arg(long, value_name = "SCHEDULE")]
    faults: Option<String>,
    /// Rig time per wall time: 1 real time, 10 ten times faster, 0 as fast as it goes.
    #[arg(long, default_value_t = 1.0)]
    pace: f64,
    /// Stop when the rig's clock reaches this, s (default: when stopped, ctrl-c).
    #[arg(long, value_name = "SECONDS")]
    until: Option<f64>,
}

pub(crate) fn run(args: Args) -> Outcome {
    let faults = simrig::parse_faults(args.faults.as_deref().unwrap_or(""))
        .map_err(|e| Failure::usage(format!("--faults: {e}")))?;
    let pace = args.pace;
    if !(pace.is_finite() && pace >= 0.0) {
        return Err(Failure::usage(format!(
            "--pace {pace}: expected a number ≥ 0"
        )));
    }
    let cell = shearcell_daq::simulated::cell::load(&args.scene)?;
    // Announced to the station (`describe`), which compares it with rig.toml's [sample]; the
    // kinematic rig simulates no pack and announces none.
    let sample = cell
        .scene()
        .map(shearcell_daq::serial::config::SampleConfig::of_scene);
    let rig = shearcell_daq::simulated::for_cell(cell, protocol::Sampling::default(), None)?;
    let stop = Arc::new(AtomicBool::new(false));
    // Ctrl-C (or SIGTERM from a test) ends serving; the link is removed on the way out.
    let _ = stop_on_signals(stop.clone());
    let links = simrig::plan_links(&args.link, args.per_device)?;
    if args.per_device {
        eprintln!(
            "simrig: serving {} on one port per device (pace {pace}); rig.toml:\n{}",
            args.scene.display(),
            simrig::rig_toml_link(&links)
        );
    } else {
        eprintln!(
            "simrig: serving {} on {} (pace {pace}); try: shearcell run --rig serial --port {} --protocol P.toml --out RUN.mcap",
            args.scene.display(),
            args.link.display(),
            args.link.display()
        );
    }
    let summary = simrig::serve_links(
        rig,
        &links,
        simrig::ServeOptions {
            pace,
            faults,
            stop,
            until_s: args.until,
            sample,
        },
    )?;
    eprintln!(
        "simrig: {} handshakes, {} commands ({} e-stop or stop commands), {} motion stops, {} watchdog trips, {} frames, {} received frames dropped (receive queue full), {:.3} s of rig time",
        summary.handshakes,
        summary.commands,
        summary.stop_commands,
        summary.motion_stops,
        summary.watchdog_trips,
        summary.frames,
        summary.received_dropped,
        summary.end_t_s
    );
    Ok(())
}

/// Set `flag` on SIGINT or SIGTERM.
fn stop_on_signals(flag: Arc<AtomicBool>) -> std::io::Result<()> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, flag.clone())?;
    }
    Ok(())
}
