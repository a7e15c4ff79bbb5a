//! Campaigns: a measurement branching from its snapshot is the uninterrupted protocol's shear,
//! sample for sample; the manifest lists every task with its summary and every log says which
//! task it is; bad campaign files name the file, the field and what was expected.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::data;

use std::path::{Path, PathBuf};

use shearcell_daq::campaign::layout::Layout;
use shearcell_daq::campaign::schedule::{run_all, Progress};
use shearcell_daq::campaign::Campaign;
use shearcell_daq::log::{read_log, Log};
use shearcell_daq::run::executor::execute;
use shearcell_daq::schema::{ProtocolPhase, StagePosition, PROTOCOL_PHASE, STAGE_POSITION};
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::record::{create_run_log, ProtocolSource};
use shearcell_daq::DaqError;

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
    let mut rig = DemRig::new(
        scene,
        protocol.spec.sampling,
        protocol.spec.training.control,
    )
    .unwrap();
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
    assert!(summary.dilatancy.unwrap().is_finite());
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
        shearcell_daq::campaign::slurm::write_scripts(&c, &out, bin, &["--qos=low".to_string()])
            .unwrap();
    let train = std::fs::read_to_string(s.submit.with_file_name("train.sbatch")).unwrap();
    assert!(
        train.contains("#SBATCH --partition=short\n#SBATCH --qos=low\n"),
        "{train}"
    );
    let err = shearcell_daq::campaign::slurm::write_scripts(&c, &out, bin, &["--a\nrm x".into()])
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
