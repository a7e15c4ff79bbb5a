//! Campaigns: a measurement branching from its snapshot is the uninterrupted protocol's shear,
//! sample for sample; the manifest lists every task with its summary and every log says which
//! task it is; bad campaign files name the file, the field and what was expected.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::data;

use std::path::{Path, PathBuf};

use shearcell_campaign::layout::Layout;
use shearcell_campaign::schedule::{run_all, Progress};
use shearcell_campaign::Campaign;
use shearcell_daq::run::executor::execute;
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::record::{create_run_log, ProtocolSource};
use shearcell_daq::DaqError;
use shearcell_format::messages::{ProtocolPhase, StagePosition, PROTOCOL_PHASE, STAGE_POSITION};
use shearcell_format::{read_log, Log};

fn stage_samples(log: &Log) -> Vec<StagePosition> {
    log.topic(STAGE_POSITION)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

#[test]
fn a_branched_measurement_is_the_uninterrupted_protocols_shear_sample_for_sample() {
    let c = Campaign::load(&data("campaign-small/campaign.toml")).unwrap();
    assert_eq!(c.trajectories.len(), 2);
    assert_eq!(c.measurements.len(), 4);
    let dir = tempfile::tempdir().unwrap();
    let out = Layout::new(dir.path());
    let seen = std::sync::Mutex::new(Vec::new());
    let manifest = run_all(&c, &out, 2, &|p: Progress| seen.lock().unwrap().push(p)).unwrap();
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen.first().map(|p| (p.done, p.total)), Some((0, 6)));
    assert_eq!(seen.last().map(|p| (p.done, p.total)), Some((6, 6)));
    assert!(manifest.trajectories.iter().all(|t| t.summary.is_some()));
    assert!(manifest.measurements.iter().all(|m| m.summary.is_some()));

    // Measurement n = 2 at μ = 0.5 branches after 1 cycle; run the same protocol uninterrupted.
    let m = c
        .measurements
        .iter()
        .find(|m| m.n == 2 && c.trajectories[m.trajectory].friction == Some(0.5))
        .unwrap();
    let t = &c.trajectories[m.trajectory];
    let protocol = c.measurement_protocol(m).unwrap();
    let whole = dir.path().join("uninterrupted.mcap");
    let scene = c.scene(t).unwrap();
    let mut log = create_run_log(
        &whole,
        &scene,
        "",
        Some(&ProtocolSource {
            source: "test",
            text: "",
        }),
    )
    .unwrap();
    let mut rig = DemRig::for_protocol(scene, &protocol).unwrap();
    execute(&protocol, &mut rig, &mut log).unwrap();
    log.finish().unwrap();

    let whole = read_log(&whole).unwrap();
    let branched = read_log(&out.run_log(m)).unwrap();
    let b = stage_samples(&branched);
    let start = b[0].t_s;
    let w: Vec<StagePosition> = stage_samples(&whole)
        .into_iter()
        .filter(|s| s.t_s > start)
        .collect();
    // Bit for bit: the snapshot continues the trajectory exactly (sim/tests/snapshot.rs).
    assert!(w.len() > 20);
    assert_eq!(&b[1..], &w[..]);
    // The shear starts at the same instant with the same gap.
    let shear_start = |log: &Log| {
        log.topic(PROTOCOL_PHASE)
            .map(|m| serde_json::from_slice::<ProtocolPhase>(&m.data).unwrap())
            .find(|e| e.phase == "shear" && e.event == "start")
            .unwrap()
            .t_s
    };
    assert_eq!(shear_start(&whole), shear_start(&branched));

    // Each log names its task; the summary's L_y(0) is the gap when the shear started.
    let meta = branched.metadata("campaign").unwrap();
    assert_eq!(meta["role"], "measurement");
    assert_eq!(meta["n"], "2");
    assert_eq!(meta["friction_coefficient"], "0.5");
    assert_eq!(meta["trajectory"], t.id);
    // The scene as this run executed it re-reads to the trajectory's scene: its seed, its μ.
    let as_run =
        shearcell_sim::Scene::from_toml(&branched.metadata("scene").unwrap()["text"], "meta")
            .unwrap();
    assert_eq!(as_run.spec.seed, t.seed);
    assert_eq!(as_run.config.law.mu, 0.5);
    assert_eq!(
        as_run.state.particles.x,
        c.scene(t).unwrap().state.particles.x
    );
    let training = read_log(&out.training_log(t)).unwrap();
    assert_eq!(training.metadata("campaign").unwrap()["role"], "training");
    let entry = manifest.measurements.iter().find(|e| e.id == m.id).unwrap();
    let summary = entry.summary.as_ref().unwrap();
    let gap_at_start = w
        .iter()
        .rfind(|s| s.t_s <= shear_start(&whole))
        .unwrap()
        .position_m;
    // Stage samples are 10 ms apart; the gap moves by far less than 1% in that time at rest.
    assert!((summary.shear_gap_m - gap_at_start).abs() < 1e-3 * gap_at_start);
    let phi_before = summary.packing_fraction_before_shear.unwrap();
    assert!(
        phi_before > 0.5 && phi_before < 0.95,
        "Φ_n(P_w) = {phi_before}"
    );
}

/// Write a campaign file into `dir` whose scene and protocol are the test data's, with `body`
/// after the header.
fn campaign_file(dir: &Path, scene: &Path, body: &str) -> PathBuf {
    let path = dir.join("c.toml");
    std::fs::write(
        &path,
        format!(
            "scene = {:?}\nprotocol = {:?}\n{body}",
            scene.display().to_string(),
            data("short-protocol.toml").display().to_string()
        ),
    )
    .unwrap();
    path
}

#[test]
fn bad_campaign_files_name_the_file_the_field_and_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let small = data("dem-rig-small.toml");
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    let cases: [(PathBuf, &str, &str, &str); 8] = [
        (
            small.clone(),
            "realisations = 2\n[axes]\nn = [1]\n",
            "realisations",
            "unknown field `realisations`",
        ),
        (
            small.clone(),
            "realizations = 1\n[axes]\nn = [0, 2]\n",
            "axes.n",
            "expected n from 1",
        ),
        (
            small.clone(),
            "realizations = 1\n[axes]\nn = [1]\nfriction = [0.5, 0.5]\n",
            "axes.friction",
            "listed twice",
        ),
        (
            small.clone(),
            "realizations = 1\n[axes]\nn = [1]\nfriction = [0.0]\n",
            "axes.friction",
            "rotation",
        ),
        (
            small.clone(),
            "realizations = 1\n[axes]\nn = [1]\nworking_pressure_n_per_m = [-1.0]\n",
            "axes.working_pressure_n_per_m",
            "expected finite numbers > 0",
        ),
        (
            scenes.join("two-disk-collision.toml"),
            "realizations = 1\n[axes]\nn = [1]\nfriction = [0.5]\n",
            "axes.friction",
            "declares no friction effect",
        ),
        (
            scenes.join("kinematic-rig.toml"),
            "realizations = 1\n[axes]\nn = [1]\n",
            "scene",
            "expected rig.fidelity = \"dem\"",
        ),
        (
            dir.path().join("missing.toml"),
            "realizations = 1\n[axes]\nn = [1]\n",
            "scene",
            "cannot read",
        ),
    ];
    for (scene, body, field, expected) in cases {
        let path = campaign_file(dir.path(), &scene, body);
        match Campaign::load(&path) {
            Err(DaqError::Invalid {
                file,
                field: f,
                message,
            }) => {
                assert_eq!(file, path.display().to_string(), "{body}");
                assert_eq!(f, field, "{body}: {message}");
                assert!(message.contains(expected), "{body}: {message}");
            }
            other => panic!("{body}: expected an invalid-campaign error, got {other:?}"),
        }
    }
}

/// Two whole campaigns on one folder race (one died with "No such file or directory"): the
/// folder is locked, and the second is refused naming the first. Slurm's tasks share it.
#[test]
fn a_campaign_folder_is_locked_and_says_who_holds_it() {
    let dir = std::env::temp_dir().join(format!("shearcell-lock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let layout = Layout::new(&dir);
    let whole = layout.lock(true).unwrap();
    let err = layout.lock(true).unwrap_err().to_string();
    assert!(
        err.contains("in use by process") && err.contains(&std::process::id().to_string()),
        "{err}"
    );
    assert!(
        layout.lock(false).is_err(),
        "a task waits for a whole campaign"
    );
    drop(whole);
    let task = layout.lock(false).unwrap();
    let other_task = layout.lock(false).unwrap();
    assert!(
        layout.lock(true).is_err(),
        "a whole campaign waits for its tasks"
    );
    drop((task, other_task));
    assert!(layout.lock(true).is_ok(), "released when dropped");
    let _ = std::fs::remove_dir_all(dir);
}

/// The campaign file's `[slurm] sbatch_options` reach every script; an option that would break
/// out of its `#SBATCH` line is refused, from the file and from the command line.
#[test]
fn sbatch_options_from_the_campaign_file_are_checked_and_written() {
    let dir = tempfile::tempdir().unwrap();
    let scene = data("dem-rig-small.toml");
    let body =
        "realizations = 1\n[axes]\nn = [1]\n[slurm]\nsbatch_options = [\"--partition=short\"]\n";
    let path = campaign_file(dir.path(), &scene, body);
    let c = Campaign::load(&path).unwrap();
    let out = Layout::new(&dir.path().join("out"));
    let bin = std::path::Path::new("/usr/bin/true");
    let s =
        shearcell_campaign::slurm::write_scripts(&c, &out, bin, &["--qos=low".to_string()], None)
            .unwrap();
    let train = std::fs::read_to_string(s.submit.with_file_name("train.sbatch")).unwrap();
    assert!(
        train.contains("#SBATCH --partition=short\n#SBATCH --qos=low\n"),
        "{train}"
    );
    let err = shearcell_campaign::slurm::write_scripts(&c, &out, bin, &["--a\nrm x".into()], None)
        .unwrap_err();
    assert!(err.to_string().contains("a line break is refused"), "{err}");
    let bad = body.replace("--partition=short", "partition short");
    match Campaign::load(&campaign_file(dir.path(), &scene, &bad)) {
        Err(DaqError::Invalid { field, message, .. }) => {
            assert_eq!(field, "slurm.sbatch_options");
            assert!(message.contains("expected an sbatch option"), "{message}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// `shearcell bench campaign`'s projection: a training is the preparation plus its steps (counted
/// from the plan) at the measured settling time and CPU rate, a measurement the compression to
/// P_w plus the whole shear at the measured rate, the campaign trainings × the one plus
/// measurements × the other. Timings are not asserted, only the arithmetic over the counts.
#[test]
fn the_cost_projection_is_trainings_times_a_training_plus_measurements_times_a_measurement() {
    use shearcell_campaign::bench::{self, BenchOptions};
    use shearcell_campaign::cost::{self, CostFile, TaskLimits};
    let c = Campaign::load(&data("campaign-small/campaign.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = BenchOptions {
        training_steps: 1,
        time_units: 1000.0,
        shear_fraction: 0.1,
    };
    let units = bench::measure(&c, options, dir.path(), &|_| {}).unwrap();
    assert_eq!(units.training_steps_measured, 1);
    assert!(
        units.training_cpu_s_per_time_unit > 0.0 && units.measurement_cpu_s_per_time_unit > 0.0
    );
    let (prep, step, ctw) = (
        units.preparation_time_units.unwrap(),
        units.training_time_units_per_step.unwrap(),
        units.compress_to_working_time_units.unwrap(),
    );
    let p = cost::project(&c, &units, "test").unwrap();
    // Two trajectories of 1 cycle (10 m g/d in steps of 5: up 2, down 2) and 4 measurements.
    assert_eq!((p.trainings, p.cycles_per_training), (2, 1));
    assert_eq!(p.steps_per_training, 4);
    assert_eq!(p.measurements, 4);
    let training = prep * units.preparation_cpu_s_per_time_unit
        + 4.0 * step * units.training_cpu_s_per_time_unit;
    approx::assert_relative_eq!(p.training_cpu_s, training, max_relative = 1e-12);
    // The shear runs 0.32 s = 10.02 time units of √(d/g) = 31.9 ms (d = 1 cm).
    let shear_time_units = 0.32 / c.scene_spec.units.time_s();
    approx::assert_relative_eq!(p.shear_time_units, shear_time_units, max_relative = 1e-12);
    approx::assert_relative_eq!(
        units.shear_time_units_measured,
        0.1 * shear_time_units,
        max_relative = 0.01
    );
    let measurement = (ctw + shear_time_units) * units.measurement_cpu_s_per_time_unit;
    approx::assert_relative_eq!(p.measurement_cpu_s, measurement, max_relative = 1e-12);
    approx::assert_relative_eq!(
        p.total_cpu_hours,
        (2.0 * training + 4.0 * measurement) / 3600.0,
        max_relative = 1e-12
    );
    assert!(p.total_cpu_hours_at_timeouts >= p.total_cpu_hours);

    // A budget too short for the preparation: nothing settles, the timeout (20 time units of
    // the protocol's 0.64 s) stands in for every step, so the projection is the bound.
    let short = BenchOptions {
        time_units: 2.0,
        ..options
    };
    let cut = bench::measure(&c, short, dir.path(), &|_| {}).unwrap();
    assert_eq!(cut.preparation_time_units, None);
    assert_eq!(cut.training_steps_measured, 0);
    assert_eq!(cut.compress_to_working_time_units, None);
    let q = cost::project(&c, &cut, "test").unwrap();
    approx::assert_relative_eq!(
        q.training_cpu_s,
        q.training_cpu_s_at_timeouts,
        max_relative = 1e-12
    );

    // The cost file round-trips, and the Slurm scripts' limits are 2× its projection.
    let file = dir.path().join("cost.toml");
    CostFile::new(&c, units.clone())
        .unwrap()
        .save(&file)
        .unwrap();
    assert_eq!(CostFile::load(&file).unwrap().units, units);
    let limits = TaskLimits::from_cost(&c, &file).unwrap();
    let minutes = |s: f64| ((2.0 * s / 60.0).ceil() as u64).max(1);
    assert_eq!(limits.training_minutes, minutes(training));
    assert_eq!(limits.measurement_minutes, minutes(measurement));

    // A cost measured on another scene size is refused, naming the field.
    let mut other = units;
    other.particles += 1;
    match cost::project(&c, &other, "other.toml") {
        Err(DaqError::Invalid { file, field, .. }) => {
            assert_eq!(
                (file.as_str(), field.as_str()),
                ("other.toml", "units.particles")
            );
        }
        r => panic!("expected a refusal, got {r:?}"),
    }
}

/// The scripts' `--time` and `--mem` come from the cost file; an sbatch option of the user's
/// wins (never two); without a cost file the scripts say so and the caller is warned.
#[test]
fn slurm_limits_come_from_the_cost_file_unless_the_user_set_them() {
    use shearcell_campaign::cost::{CostFile, UnitCosts};
    use shearcell_campaign::slurm::write_scripts;
    let c = Campaign::load(&data("campaign-small/campaign.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let particles = c.scene(&c.trajectories[0]).unwrap().state.particles.len();
    // A training of 20 time units × 5 s + 4 steps × 10 time units × 3 s = 220 s: --time
    // 2 × 220 s = 8 min.
    let units = UnitCosts {
        particles,
        clock: "thread-cpu".to_string(),
        preparation_cpu_s_per_time_unit: 5.0,
        preparation_time_units: Some(20.0),
        training_cpu_s_per_time_unit: 3.0,
        training_steps_measured: 1,
        training_time_units_per_step: Some(10.0),
        compress_to_working_time_units: Some(10.0),
        shear_time_units_measured: 1.0,
        measurement_cpu_s_per_time_unit: 1.0,
        peak_rss_bytes: 300 << 20,
    };
    let cost = dir.path().join("cost.toml");
    CostFile::new(&c, units).unwrap().save(&cost).unwrap();
    let bin = Path::new("/usr/bin/true");
    let script = |out: &str, name: &str| {
        std::fs::read_to_string(dir.path().join(out).join("slurm").join(name)).unwrap()
    };
    let s = write_scripts(
        &c,
        &Layout::new(&dir.path().join("a")),
        bin,
        &[],
        Some(&cost),
    )
    .unwrap();
    assert!(s.warnings.is_empty());
    let train = script("a", "train.sbatch");
    assert!(train.contains("#SBATCH --time=00:08:00\n"), "{train}");
    assert!(train.contains("#SBATCH --mem=600M\n"), "{train}");
    // A measurement: (10 + 10.02 time units) × 1 s, × 2: 1 minute.
    let measure = script("a", "measure.sbatch");
    assert!(measure.contains("#SBATCH --time=00:01:00\n"), "{measure}");
    assert!(!script("a", "collect.sbatch").contains("--time"));

    let mine = ["-t 30".to_string()];
    write_scripts(
        &c,
        &Layout::new(&dir.path().join("b")),
        bin,
        &mine,
        Some(&cost),
    )
    .unwrap();
    let train = script("b", "train.sbatch");
    assert_eq!(
        train.matches("#SBATCH -t").count() + train.matches("#SBATCH --time").count(),
        1
    );
    assert!(train.contains("#SBATCH -t 30\n") && train.contains("#SBATCH --mem=600M\n"));

    let s = write_scripts(&c, &Layout::new(&dir.path().join("c")), bin, &[], None).unwrap();
    assert!(s.limits.is_none());
    assert!(
        s.warnings.iter().any(|w| w.contains("no cost file")),
        "{:?}",
        s.warnings
    );
    let train = script("c", "train.sbatch");
    assert!(
        train.contains("# No cost file") && !train.contains("#SBATCH --time"),
        "{train}"
    );
}

/// The small campaign with `prune_snapshots`, its scene and protocol by absolute path.
fn pruning_campaign(dir: &Path) -> Campaign {
    let file = dir.join("pruned.toml");
    std::fs::write(
        &file,
        format!(
            "scene = {:?}\nprotocol = {:?}\nrealizations = 1\nprune_snapshots = true\n\
             [axes]\nn = [1, 2]\nfriction = [0.3, 0.5]\n",
            data("dem-rig-small.toml").display().to_string(),
            data("short-protocol.toml").display().to_string()
        ),
    )
    .unwrap();
    Campaign::load(&file).unwrap()
}

fn messages(path: &Path) -> Vec<(String, Vec<u8>)> {
    read_log(path)
        .unwrap()
        .messages
        .into_iter()
        .map(|m| (m.topic, m.data))
        .collect()
}

#[test]
fn pruned_snapshots_leave_a_finished_campaign_of_logs_that_a_rerun_keeps_and_a_lost_run_retrains() {
    let dir = tempfile::tempdir().unwrap();
    let c = pruning_campaign(dir.path());
    let out = Layout::new(&dir.path().join("out"));
    run_all(&c, &out, 2, &|_| ()).unwrap();
    // Every snapshot was removed once its measurements were done; nothing else was.
    let snapshots: Vec<_> = std::fs::read_dir(dir.path().join("out/snapshots"))
        .unwrap()
        .collect();
    assert!(snapshots.is_empty(), "{snapshots:?}");
    for m in &c.measurements {
        assert!(out.run_log(m).is_file());
    }

    // A rerun finds everything done: no task runs again.
    let seen = std::sync::Mutex::new(Vec::new());
    let manifest = run_all(&c, &out, 1, &|p: Progress| seen.lock().unwrap().push(p)).unwrap();
    let last = seen.into_inner().unwrap().pop().unwrap();
    assert_eq!((last.skipped, last.total), (6, 6));
    assert!(manifest.trajectories.iter().all(|t| t.summary.is_some()));

    // A measurement lost after its snapshot was pruned: its trajectory trains again and the
    // measurement comes back message for message; the other trajectory is untouched.
    let lost = &c.measurements[0];
    let before = messages(&out.run_log(lost));
    let other = c
        .trajectories
        .iter()
        .find(|t| **t != c.trajectories[lost.trajectory])
        .unwrap();
    let other_log_time = std::fs::metadata(out.training_log(other))
        .unwrap()
        .modified()
        .unwrap();
    std::fs::remove_file(out.run_log(lost)).unwrap();
    run_all(&c, &out, 1, &|_| ()).unwrap();
    assert!(messages(&out.run_log(lost)) == before);
    assert_eq!(
        std::fs::read_dir(dir.path().join("out/snapshots"))
            .unwrap()
            .count(),
        0,
        "the retrained trajectory's snapshots are pruned too"
    );
    assert_eq!(
        std::fs::metadata(out.training_log(other))
            .unwrap()
            .modified()
            .unwrap(),
        other_log_time
    );
}

/// A campaign whose scene or protocol changed since its folder was begun is refused, naming the
/// file and the first changed line (issue 35: a changed seed and damping had been run into a
/// finished folder, "done in 0.0 s", every log the old run's); more realizations are welcome.
#[test]
fn a_campaign_folder_refuses_a_changed_scene_or_protocol_and_takes_more_realizations() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    let protocol = dir.path().join("protocol.toml");
    let scene_text = std::fs::read_to_string(data("dem-rig-small.toml")).unwrap();
    let protocol_text = std::fs::read_to_string(data("short-protocol.toml")).unwrap();
    std::fs::write(&scene, &scene_text).unwrap();
    std::fs::write(&protocol, &protocol_text).unwrap();
    let file = dir.path().join("c.toml");
    let write_campaign = |realizations: u32| {
        std::fs::write(
            &file,
            format!(
                "scene = \"scene.toml\"\nprotocol = \"protocol.toml\"\n\
                 realizations = {realizations}\n[axes]\nn = [1]\n"
            ),
        )
        .unwrap();
        Campaign::load(&file).unwrap()
    };
    let out = Layout::new(&dir.path().join("out"));
    run_all(&write_campaign(1), &out, 1, &|_| ()).unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.path().join("out/inputs/scene.toml")).unwrap(),
        scene_text
    );

    let changed = scene_text.replacen("seed = ", "seed = 1", 1);
    assert_ne!(changed, scene_text);
    std::fs::write(&scene, &changed).unwrap();
    let e = run_all(&write_campaign(1), &out, 1, &|_| ()).unwrap_err();
    let text = e.to_string();
    assert!(e.is_bad_input(), "{e:?}");
    assert!(
        text.contains("scene.toml") && text.contains("line ") && text.contains("new --out folder"),
        "{text}"
    );
    std::fs::write(&scene, &scene_text).unwrap();

    std::fs::write(
        &protocol,
        protocol_text.replacen("cycles", "# a note\ncycles", 1),
    )
    .unwrap();
    let e = run_all(&write_campaign(1), &out, 1, &|_| ()).unwrap_err();
    assert!(e.to_string().contains("protocol.toml"), "{e}");
    std::fs::write(&protocol, &protocol_text).unwrap();

    // Two realizations: the first is found done, the second runs.
    let c = write_campaign(2);
    run_all(&c, &out, 1, &|_| ()).unwrap();
    assert!(c.measurements.iter().all(|m| out.run_log(m).is_file()));
}
