//! The simulated rig: the cell in process, at the fidelity its file's `[rig]` table asks for
//! ([`cell`]): [`kinematic`] (no physics: commands echoed, synthetic signals), [`analytic`] (a
//! phenomenological pack) or [`dem`] (the engine); what checks a protocol against the scene it
//! runs on, how a simulation is recorded ([`record`]) and `shearcell sim`'s free run
//! ([`scene_run`]).

pub mod analytic;
pub mod cell;
pub mod dem;
pub mod kinematic;
pub mod record;
pub mod recording;
pub mod scene_run;

use crate::error::Result;
use crate::run::rig::Rig;
pub use cell::{Fidelity, SimulatedCell};

/// How far a protocol's P_max may exceed the scene's `[integration] max_pressure` (relative):
/// the two are written in different units (N/m and m g/d), so a rounded conversion must pass.
pub const PRESSURE_AGREEMENT: f64 = 0.01;

/// Refuse a protocol whose P_max the DEM rig of a scene was not made for: the scene's dt is a
/// fraction of the collision time at its largest expected force, which comes from its
/// `[integration] max_pressure`; a protocol that presses harder would run beyond that dt's
/// accuracy (and, far enough, its stability). P_max is given in both files (the protocol in N/m,
/// the scene in m g/d), so they are compared here, when the rig is built. A scene that gives
/// `max_expected_force` instead has chosen its force itself and is taken at its word.
pub fn check_protocol_pressure(
    scene: &shearcell_sim::SceneSpec,
    protocol: &crate::run::protocol::Protocol,
    protocol_file: &str,
) -> Result<()> {
    let integration = &scene.integration;
    if integration.max_expected_force.is_some() {
        return Ok(());
    }
    let p_max_n_per_m = protocol.spec.training.max_pressure_n_per_m;
    let p_max = scene.units.pressure_from_n_per_m(p_max_n_per_m);
    let message = match integration.max_pressure {
        Some(p) if p_max <= p * (1.0 + PRESSURE_AGREEMENT) => return Ok(()),
        Some(p) => format!(
            "P_max = {p_max_n_per_m} N/m is {p_max:.4} m g/d on this scene's units, above the scene's \
             [integration] max_pressure = {p} m g/d that its dt is chosen for; raise the scene's to at least {p_max:.4}"
        ),
        None => format!(
            "P_max = {p_max_n_per_m} N/m ({p_max:.4} m g/d on this scene's units), but the scene gives no \
             [integration] max_pressure to choose its dt for; set it to {p_max:.4}"
        ),
    };
    Err(crate::DaqError::invalid(
        protocol_file,
        "training.max_pressure_n_per_m",
        message,
    ))
}

/// Refuse a protocol the DEM rig of `scene` was not made for: one that presses harder than the
/// scene's dt is chosen for ([`check_protocol_pressure`]), or one it could not finish in a
/// bounded number of steps (its longest run in rig time, [`crate::run::protocol::Bounds`], over the
/// smallest dt the scene's runs can take, in seconds: [`shearcell_sim::Scene::smallest_dt`]).
pub fn check_protocol_fits(
    scene: &shearcell_sim::Scene,
    protocol: &crate::run::protocol::Protocol,
    protocol_file: &str,
) -> Result<()> {
    use shearcell_sim::scene::limits;
    check_protocol_pressure(&scene.spec, protocol, protocol_file)?;
    // The shear's wall step at the initial gap (the gap only narrows in training) and the
    // scene's dt; the rig checks it again at the shear's start, on the gap and dt it has then.
    let u = &scene.spec.units;
    let speed_m_per_s = protocol.spec.shear.rate_per_s * u.length_m(scene.spec.cell.height);
    dem::check_wall_step(
        speed_m_per_s,
        u,
        scene.config.dt(),
        protocol_file,
        &scene.source,
    )?;
    // With dt from the load, dt may tighten during the run: count at the smallest it can take.
    let dt_s = scene.spec.units.t_s(scene.smallest_dt());
    let steps = protocol.bounds.rig_time_s / dt_s;
    if limits::at_most(steps, limits::MAX_STEPS) {
        return Ok(());
    }
    Err(crate::DaqError::invalid(
        protocol_file,
        "equilibrium.timeout_s",
        format!(
            "on {} (dt = {dt_s:.3e} s) the longest run, {:.3e} s of rig time, is {steps:.3e} steps; at most {:e} are accepted",
            scene.source,
            protocol.bounds.rig_time_s,
            limits::MAX_STEPS
        ),
    ))
}

/// The simulated rig of a cell at its fidelity, sampling at `sampling`. `control` is
/// the protocol's training control (the DEM rig's boundary must match it); without one (the
/// simulated controller of `shearcell simrig`, which is told its feedback by command) the
/// control follows the scene's top wall.
pub fn for_cell(
    cell: SimulatedCell,
    sampling: crate::run::protocol::Sampling,
    control: Option<crate::run::protocol::Control>,
) -> Result<Box<dyn Rig + Send>> {
    use crate::run::protocol::Control;
    Ok(match cell {
        SimulatedCell::Kinematic => Box::new(kinematic::KinematicRig::new(sampling)),
        SimulatedCell::Scene {
            fidelity: Fidelity::Analytic,
            scene,
            ..
        } => Box::new(analytic::AnalyticRig::new(*scene, sampling)),
        SimulatedCell::Scene { scene, .. } => {
            let scene = *scene;
            let control = control.unwrap_or_else(|| {
                let stage = scene
                    .state
                    .body(shearcell_sim::WallRole::Top)
                    .is_some_and(|b| {
                        matches!(b.motion, shearcell_sim::state::BodyMotion::Stage { .. })
                    });
                if stage {
                    // Replaced by the station's feedback command before anything moves.
                    Control::StageSteps {
                        step_m: 1e-6,
                        speed_m_per_s: 1e-4,
                        pressure_step_n_per_m: 1.0,
                    }
                } else {
                    Control::PressureSteps { step_n_per_m: 1.0 }
                }
            });
            Box::new(dem::DemRig::new(scene, sampling, control)?)
        }
    })
}
