//! `shearcell run`: a protocol on a rig (simulated or serial), recorded, with the live dashboard
//! on request.

use std::path::PathBuf;

use shearcell_daq::run::session;

use crate::exit::{Failure, Outcome};

// Run a protocol on a rig and record it.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Which rig: the simulated one (in process) or the cell over serial ports.
    #[arg(long, value_enum)]
    rig: RigKind,
    /// The simulated rig's file: a scene, whose `[rig] fidelity` picks analytic or dem (the
    /// default), or `[rig] fidelity = "kinematic"` alone (no pack; scenes/kinematic-rig.toml).
    #[arg(long, value_name = "SCENE.toml")]
    scene: Option<PathBuf>,
    /// The serial rig's ports, interlocks and sample (docs/rig-protocol.md).
    #[arg(long, value_name = "rig.toml")]
    config: Option<PathBuf>,
    /// The serial rig on one port (a multiplexing controller, or `shearcell simrig`'s
    /// link), with rig.toml's defaults or overriding its ports.
    #[arg(long, value_name = "PATH")]
    port: Option<String>,
    /// The protocol.
    #[arg(long, value_name = "P.toml")]
    protocol: PathBuf,
    /// The log to write (an existing one is refused without --force).
    #[arg(long, value_name = "RUN.mcap")]
    out: PathBuf,
    /// Replace an existing --out log.
    #[arg(long)]
    force: bool,
    /// Show the live dashboard while the run records (q closes it, e is the e-stop).
    #[arg(long)]
    dashboard: bool,
}

/// Rigs of `run`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum RigKind {
    /// The simulated rig, in process.
    Sim,
    /// The physical cell over serial ports.
    Serial,
}

impl Args {
    /// The rig, or which arguments do not go together.
    fn rig_choice(&self) -> Result<session::RigChoice<'_>, Failure> {
        let usage = |m: &str| Err(Failure::usage(m));
        match self.rig {
            RigKind::Sim => match &self.scene {
                _ if self.config.is_some() || self.port.is_some() => {
                    usage("--config and --port are for --rig serial")
                }
                Some(scene) => Ok(session::RigChoice::Sim { scene }),
                None => usage("--rig sim needs --scene SCENE.toml"),
            },
            RigKind::Serial => match (&self.scene, &self.config, &self.port) {
                (Some(_), _, _) => usage(
                    "--scene is for --rig sim; the serial rig's scene is served by `shearcell simrig`",
                ),
                (None, None, None) => usage("--rig serial needs --config rig.toml or --port PATH"),
                (None, config, port) => Ok(session::RigChoice::Serial {
                    config: config.as_deref(),
                    port: port.as_deref(),
                }),
            },
        }
    }
}

pub(crate) fn run(args: Args) -> Outcome {
    let choice = args.rig_choice()?;
    if args.dashboard {
        shearcell_replay::require_terminal()
            .map_err(|e| Failure::usage(format!("--dashboard: {e}; nothing was started")))?;
    }
    let mut session = session::Session::open(choice, &args.protocol, &args.out, args.force)?;
    for warning in &session.info.warnings {
        eprintln!("warning: {warning}");
    }
    let live = args.dashboard.then(|| {
        let info = &session.info;
        let (tap, live) = shearcell_replay::live::Live::start(shearcell_replay::live::LiveMeta {
            source: info.out.display().to_string(),
            cycles: Some(info.cycles),
            shear_duration_s: Some(info.shear_duration_s),
            phi: info.phi,
        });
        session.set_tap(tap);
        live
    });
    let finished = session.run();
    // The dashboard says the run is over and waits for q.
    if let Some(live) = live {
        live.wait()
            .map_err(|e| Failure::runtime(format!("dashboard: {e}")))?;
    }
    if let Some(line) = &finished.link_summary {
        eprintln!("{line}");
    }
    let report = finished.report()?;
    for warning in &report.warnings {
        eprintln!("warning: {warning}");
    }
    say!("{}", report.line);
    Ok(())
}
