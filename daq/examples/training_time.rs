//! Where a training's time goes (issue 16, item 3): time units, engine steps and wall time per
//! pressure step, by pressure and by cycle.
//!
//! ```text
//! cargo run --release -p shearcell-daq --example training_time -- SCENE.toml PROTOCOL.toml \
//!     [--dt-from-load MARGIN] [--out RUN.mcap]
//! cargo run --release -p shearcell-daq --example training_time -- --log RUN.mcap [--time-unit-s S]
//! ```
//! The first runs the protocol on the DEM rig here (optionally with `[integration.dt_from_load]`
//! switched on) and reports wall time too, then Φ after every step; the second reads a recorded
//! log (a campaign's training), which holds no wall time.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use shearcell_daq::run::executor::execute;
use shearcell_daq::run::{protocol, timing};
use shearcell_daq::simulated::dem::DemRig;
use shearcell_format::{read_log, LogOptions, LogWriter};
use shearcell_sim::scene::spec::DtFromLoadSpec;
use shearcell_sim::Scene;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|k| args.get(k + 1))
            .cloned()
    };
    if let Some(log) = flag("--log") {
        let unit: f64 = flag("--time-unit-s").map_or(Ok(1.0), |s| s.parse())?;
        let steps = timing::from_log(&read_log(Path::new(&log))?, &log)?;
        print!("{}", timing::table(&steps, unit));
        return Ok(());
    }
    let (Some(scene_file), Some(protocol_file)) = (args.first(), args.get(1)) else {
        bail!("usage: training_time SCENE PROTOCOL [--dt-from-load MARGIN] [--out RUN.mcap] | --log RUN.mcap [--time-unit-s S]");
    };
    let mut scene = Scene::load(Path::new(scene_file))?;
    if let Some(margin) = flag("--dt-from-load") {
        let mut spec = scene.spec.clone();
        spec.integration.dt_from_load = Some(DtFromLoadSpec {
            margin: margin.parse().context("--dt-from-load")?,
        });
        scene = Scene::from_spec(spec)?;
    }
    let protocol = protocol::load(Path::new(protocol_file))?;
    shearcell_daq::simulated::check_protocol_fits(&scene, &protocol, protocol_file)?;
    let out = flag("--out").map_or_else(
        || std::env::temp_dir().join("training_time.mcap"),
        PathBuf::from,
    );
    let unit = scene.spec.units.time_s();
    let mut log = LogWriter::create(&out, LogOptions::default())?;
    let mut rig = DemRig::for_protocol(scene, &protocol)?;
    let started = std::time::Instant::now();
    let run = execute(&protocol, &mut rig, &mut log)?;
    let wall_s = started.elapsed().as_secs_f64();
    log.finish()?;
    let steps = timing::with_wall_times(
        timing::from_log(&read_log(&out)?, &out.display().to_string())?,
        &run.step_records,
    );
    print!("{}", timing::table(&steps, unit));
    println!(
        "run: {} steps ({} unsettled), {:.2} time units of rig time, {wall_s:.3} s wall",
        run.steps,
        run.unsettled_steps,
        run.end_t_s / unit
    );
    for r in &run.step_records {
        println!(
            "step {:?} cycle {} target {:.4} N/m: Φ = {:.6}, gap {:.6e} m",
            r.kind,
            r.cycle,
            r.target_n_per_m,
            r.packing_fraction.unwrap_or(f64::NAN),
            r.gap_m
        );
    }
    Ok(())
}
