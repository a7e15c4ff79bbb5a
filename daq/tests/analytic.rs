//! The analytic rig against its own model's closed forms, over the paper's protocol: the training
//! compaction X_n, open hysteresis loops, and the shear dilation D_n.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use shearcell_daq::run::executor::execute;
use shearcell_daq::run::protocol::{self, PhaseKind};
use shearcell_daq::simulated::analytic::{
    AnalyticRig, BULK_MODULUS, C_TRAINING, D_SHEAR, PHI_LOOSE,
};
use shearcell_format::messages::{StagePosition, STAGE_POSITION};
use shearcell_format::{read_log, LogOptions, LogWriter};

#[test]
fn the_analytic_pack_trains_as_one_over_n_with_open_loops_and_dilates_under_shear() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cell =
        shearcell_daq::simulated::cell::load(&root.join("scenes/analytic-rig.toml")).unwrap();
    let scene = cell.scene().unwrap().clone();
    let u = scene.spec.units;
    let protocol = protocol::load(&root.join("protocols/paper-sim.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("analytic.mcap");
    let mut log = LogWriter::create(&path, LogOptions::default()).unwrap();
    let mut rig = AnalyticRig::new(scene, protocol.spec.sampling);
    let run = execute(&protocol, &mut rig, &mut log).unwrap();
    log.finish().unwrap();
    assert_eq!(run.unsettled_steps, 0);

    // Φ holding P_max in cycle n: Φ_p (1 + P_max/K) with Φ_p = Φ_loose + ln(1 + c)/C after c ≈ n
    // loadings (plus the preparation's 0.001), so X_n = (1 + P_max/K) ln((n + 2)/(n + 1)) / C. The
    // steps end when the boundary is at rest, within 0.2% of the target pressure: that bounds
    // the error of each X_n well inside 2%.
    let p_max = 100.0;
    let at_max: Vec<f64> = (1..=9)
        .map(|c| {
            run.step_records
                .iter()
                .rfind(|r| r.kind == PhaseKind::Compress && r.cycle == c)
                .unwrap()
                .packing_fraction
                .unwrap()
        })
        .collect();
    for n in 1..at_max.len() {
        let x = at_max[n] - at_max[n - 1];
        let expect =
            (1.0 + p_max / BULK_MODULUS) * ((n as f64 + 2.0) / (n as f64 + 1.0)).ln() / C_TRAINING;
        assert!(
            (x / expect - 1.0).abs() < 0.02,
            "X_{n} = {x}, expected {expect}"
        );
    }
    // Open loops: in each cycle, Φ at half P_max is higher on the way down than on the way up.
    for c in 1..=9 {
        let at_half = |kind| {
            run.step_records
                .iter()
                .find(|r| r.kind == kind && r.cycle == c && (r.target_n_per_m - 49.05).abs() < 1.0)
                .unwrap()
                .packing_fraction
                .unwrap()
        };
        assert!(
            at_half(PhaseKind::Decompress) > at_half(PhaseKind::Compress),
            "cycle {c}"
        );
    }

    // Shear: ⟨δ⟩ / L_y(0) = D_n = Φ_p (1 + D_γ̇) / Φ_loose − 1 once the transient is over (strain
    // 0.03, the window starts at 0.2); the fluctuation averages out over the window to < 1e-5.
    let before = run
        .step_records
        .iter()
        .rfind(|r| r.kind == PhaseKind::CompressToWorking)
        .unwrap();
    let p_w = u.pressure_from_n_per_m(protocol.spec.shear.working_pressure_n_per_m);
    let phi_p = before.packing_fraction.unwrap() / (1.0 + p_w / BULK_MODULUS);
    let v = protocol.spec.shear.rate_per_s * run.shear_gap_m / u.velocity_m_per_s(1.0);
    let d_rate = D_SHEAR * (v / 0.1).sqrt() * 1.5 / (1.0 + 0.5);
    let expect = phi_p * (1.0 + d_rate) / PHI_LOOSE - 1.0;
    let [w0, w1] = protocol.spec.shear.averaging_window_s;
    let gaps: Vec<f64> = read_log(&path)
        .unwrap()
        .topic(STAGE_POSITION)
        .map(|m| serde_json::from_slice::<StagePosition>(&m.data).unwrap())
        .filter(|s| (run.shear_start_t_s + w0..=run.shear_start_t_s + w1).contains(&s.t_s))
        .map(|s| s.position_m)
        .collect();
    let mean_delta = gaps.iter().sum::<f64>() / gaps.len() as f64 - run.shear_gap_m;
    let d = mean_delta / run.shear_gap_m;
    assert!(expect > 0.0);
    assert!(
        (d / expect - 1.0).abs() < 0.01,
        "D = {d}, expected {expect}"
    );
}
