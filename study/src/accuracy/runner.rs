//! Running one setting (the paper's protocol on the DEM rig, the head-on collision) or
//! reading what an earlier study measured for it, and what each effect costs per step.

use super::*;

/// Run one setting, or read what an earlier study measured for it (runs/ID.json).
pub(super) fn measure(s: &Setting, runs: &Path, quick: bool) -> Result<Measured> {
    let id = s.id();
    let summary = runs.join(format!("{id}.json"));
    if let Ok(text) = std::fs::read_to_string(&summary) {
        if let Ok(m) = serde_json::from_str::<Measured>(&text) {
            return Ok(m);
        }
    }
    let measured = match shearcell_sim::scene::build::build(s.scene()?, &id) {
        Err(e) => Measured::refused(&id, 0.0, e.to_string()),
        Ok(scene) => run_protocol(&id, scene, &s.protocol(quick)?, runs)?,
    };
    let text = serde_json::to_string_pretty(&measured).map_err(json_error(&summary))?;
    std::fs::write(&summary, text).map_err(write_error(&summary))?;
    Ok(measured)
}

pub(super) fn run_protocol(
    id: &str,
    scene: Scene,
    spec: &ProtocolSpec,
    runs: &Path,
) -> Result<Measured> {
    let protocol = protocol::from_spec(spec.clone(), "study").map_err(daq_error(id))?;
    let path = runs.join(format!("{id}.mcap"));
    let mut rec = Recording::create(&path, scene, protocol, "study", RigStart::Fresh, |_| Ok(()))
        .map_err(daq_error(id))?;
    // The thread's CPU time: what the run costs, whatever else the machine runs (`--jobs`, other
    // work); the engine runs on one thread here.
    let clock = shearcell_daq::clock::Clock::start(1);
    let mut execution = shearcell_daq::run::executor::Execution::default();
    let run = rec.execute(0..rec.protocol.plan.len(), &mut execution);
    let cpu_s = clock.elapsed_s();
    rec.finish().map_err(daq_error(id))?;
    if let Err(e) = run {
        // An unstable run is a result of the study, not its failure.
        return Ok(Measured::refused(id, cpu_s, e.to_string()));
    }
    shearcell_daq::output::commit(&path).map_err(daq_error(id))?;
    let loaded = shearcell_analysis::load_run(&path, None).map_err(|source| StudyError::Load {
        path: path.clone(),
        source: Box::new(source),
    })?;
    let r = loaded.run;
    let shear = r.shear.as_ref();
    Ok(Measured {
        id: id.to_string(),
        cpu_s,
        phi_max: r.phi_at_max.iter().find(|(n, _)| *n == 1).map(|(_, p)| *p),
        mean_dilation_m: shear.map(|s| s.mean_dilation_m),
        dilatancy: shear.map(|s| s.dilatancy()),
        refused: None,
    })
}

/// The restitution of a head-on collision of two unit disks at unit speed, the demo's contact
/// law, dt = `dt_fraction` × the collision time.
pub(super) fn restitution(dt_fraction: f64) -> Result<f64> {
    let text = format!(
        "cell = {{ width = 20.0, height = 20.0 }}\n[grains]\nkind = \"list\"\n\
         disks = [ {{ x = 8.9, y = 10.0, vx = 0.5 }}, {{ x = 10.1, y = 10.0, vx = -0.5 }} ]\n\
         [integration]\ndt_fraction = {dt_fraction}\n"
    );
    let engine = |source| StudyError::Collision {
        dt_fraction,
        source: Box::new(source),
    };
    let scene = Scene::from_toml(&text, "collision").map_err(engine)?;
    let mut w = World::new(&scene).map_err(engine)?;
    let gap = |w: &World| {
        let p = &w.state().particles;
        p.x[1] - p.x[0] - 1.0
    };
    let mut touched = false;
    while !(touched && gap(&w) > 0.0) {
        touched |= gap(&w) <= 0.0;
        w.step().map_err(engine)?;
        if w.time() > 5.0 {
            return Err(StudyError::NeverSeparated { dt_fraction });
        }
    }
    let p = &w.state().particles;
    Ok(p.vx[1] - p.vx[0])
}

pub(super) fn spread(values: &[f64]) -> f64 {
    shearcell_analysis::stats::sample_sd(values).unwrap_or(f64::NAN)
}

/// What one effect costs per step on one scene.
#[derive(Debug, Clone, Serialize)]
pub struct EffectRow {
    /// The scene.
    pub scene: String,
    /// The effect.
    pub effect: &'static str,
    /// Whether the scene has it.
    pub present: bool,
    /// ns per particle-step of the scene as it is.
    pub as_is_ns: f64,
    /// With the effect switched (off where present, on where absent).
    pub switched_ns: f64,
    /// (with − without)/without: the median over adjacent pairs of segments.
    pub cost_fraction: f64,
    /// Its quartiles over the pairs: the machine's noise.
    pub cost_fraction_quartiles: [f64; 2],
}

/// The effect costs on the peer scene (settled once and cached under `out`) and on the base
/// scene (settled under its piston): full, the paper-size peer pack; quick, small packs.
pub(super) fn effect_rows(settings: &[Setting], out: &Path, quick: bool) -> Result<Vec<EffectRow>> {
    use shearcell_sim::bench_scene;
    let engine = |scene: &str| {
        let scene = scene.to_string();
        move |source| StudyError::Effects {
            scene: scene.clone(),
            source: Box::new(source),
        }
    };
    let (per_species, steps, segments) = if quick {
        (50, 100, 3)
    } else {
        (2000, 2000, 11)
    };
    let peer_name = format!("peer ({} disks)", 2 * per_species);
    let cache = out.join(format!("peer-settled-{}.snap", 2 * per_species));
    eprintln!("study: effect costs on the {peer_name} scene…");
    let peer =
        bench_scene::settled_world(per_species, 1, Some(&cache)).map_err(engine(&peer_name))?;
    let mut rows = Vec::new();
    let mut push = |scene: &str, costs: Vec<bench_scene::EffectCost>| {
        for c in costs {
            rows.push(EffectRow {
                scene: scene.to_string(),
                effect: c.effect,
                present: c.present,
                as_is_ns: c.as_is_ns,
                switched_ns: c.switched_ns,
                cost_fraction: c.cost_fraction(),
                cost_fraction_quartiles: [c.cost_fraction[0], c.cost_fraction[2]],
            });
        }
    };
    push(
        &peer_name,
        bench_scene::effect_costs(&peer, steps, segments).map_err(engine(&peer_name))?,
    );
    if let Some(base) = settings.iter().find(|s| s.knob == Knob::Dt) {
        let base = Setting {
            dt_fraction: 1.0 / 50.0,
            ..base.clone()
        };
        let name = format!("base ({} disks)", 2 * base.grains);
        eprintln!("study: effect costs on the {name} scene…");
        let scene = Scene::from_spec(base.scene()?).map_err(engine(&name))?;
        let mut world = World::new(&scene).map_err(engine(&name))?;
        world.relax(1e-8, 1.0, 100.0).map_err(engine(&name))?;
        let steps = steps * per_species as u64 / (2 * base.grains as u64).max(1);
        push(
            &name,
            bench_scene::effect_costs(&world, steps.max(100), segments).map_err(engine(&name))?,
        );
    }
    Ok(rows)
}
