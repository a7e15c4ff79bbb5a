//! `shearcell campaign` end to end: a campaign killed with SIGKILL and started again finishes
//! with every run exactly once, finished runs untouched; the Slurm scripts, run task by task as
//! Slurm would, give the same results as a local run; every shipped campaign validates; the
//! convergence study reads two sizes' campaign folders and extrapolates, and refuses folders it
//! cannot use with exit status 2.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{bin, scratch, shearcell, text, workspace};

/// The small test campaign with `realizations`, written into `dir` (scene and protocol by
/// absolute path).
fn small_campaign(dir: &Path, realizations: u32) -> PathBuf {
    let text = std::fs::read_to_string(workspace("tests/data/campaign-small/campaign.toml"))
        .unwrap()
        .replace(
            "\"../dem-rig-small.toml\"",
            &format!("{:?}", workspace("tests/data/dem-rig-small.toml")),
        )
        .replace(
            "\"../short-protocol.toml\"",
            &format!("{:?}", workspace("tests/data/short-protocol.toml")),
        )
        .replace(
            "realizations = 1",
            &format!("realizations = {realizations}"),
        );
    let path = dir.join("campaign.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn files(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn a_killed_campaign_restarted_finishes_with_every_run_once() {
    let dir = scratch("campaign-kill");
    let file = small_campaign(&dir, 3);
    let out = dir.join("out");
    let mut child = bin()
        .args(["campaign", file.to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--jobs", "2", "--quiet"])
        .spawn()
        .unwrap();
    // Kill it once the first measurement is finished: trainings and measurements are under way.
    let deadline = Instant::now() + Duration::from_secs(60);
    while !files(&out.join("runs"))
        .iter()
        .any(|f| f.ends_with(".mcap"))
    {
        assert!(Instant::now() < deadline, "no measurement finished in 60 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let finished_before: Vec<(String, std::time::SystemTime)> = files(&out.join("runs"))
        .into_iter()
        .filter(|f| f.ends_with(".mcap"))
        .map(|f| {
            let t = std::fs::metadata(out.join("runs").join(&f))
                .unwrap()
                .modified()
                .unwrap();
            (f, t)
        })
        .collect();
    let all_done_at_kill = finished_before.len() == 12;

    let again = shearcell(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(again.status.success(), "{}", text(&again.stderr));

    // Every run once, nothing half-written, finished runs not redone.
    let runs = files(&out.join("runs"));
    let logs: Vec<&String> = runs.iter().filter(|f| f.ends_with(".mcap")).collect();
    assert_eq!(logs.len(), 12, "{runs:?}");
    assert!(runs.iter().all(|f| !f.ends_with(".partial")), "{runs:?}");
    for sub in ["training", "snapshots"] {
        assert!(files(&out.join(sub))
            .iter()
            .all(|f| !f.ends_with(".partial")));
    }
    for (f, t) in &finished_before {
        let now = std::fs::metadata(out.join("runs").join(f))
            .unwrap()
            .modified()
            .unwrap();
        assert_eq!(&now, t, "{f} was redone");
    }
    let m = manifest(&out);
    let ids: BTreeSet<&str> = m["measurements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            assert!(e["summary"].is_object(), "{e}");
            e["id"].as_str().unwrap()
        })
        .collect();
    assert_eq!(ids.len(), 12);
    for id in ids {
        assert!(runs.contains(&format!("{id}.mcap")), "{id}");
        // Each log reads back whole.
        let export = shearcell(&[
            "export",
            out.join("runs")
                .join(format!("{id}.mcap"))
                .to_str()
                .unwrap(),
            "--topic",
            "/protocol/phase",
        ]);
        assert!(export.status.success(), "{}", text(&export.stderr));
        assert!(text(&export.stderr).is_empty(), "{}", text(&export.stderr));
    }
    if all_done_at_kill {
        eprintln!("note: the campaign had finished before it was killed");
    }
}

/// Summaries without the wall-clock times, for comparing runs.
fn results(m: &serde_json::Value) -> serde_json::Value {
    let mut m = m.clone();
    for list in ["trajectories", "measurements"] {
        for e in m[list].as_array_mut().unwrap() {
            e["summary"].as_object_mut().unwrap().remove("wall_time_s");
        }
    }
    serde_json::json!([m["trajectories"], m["measurements"]])
}

#[test]
fn the_slurm_scripts_run_task_by_task_give_the_local_results() {
    let dir = scratch("campaign-slurm");
    let file = small_campaign(&dir, 1);
    let local = dir.join("local");
    let out = shearcell(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        local.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));

    let cluster = dir.join("cluster");
    let out = shearcell(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        cluster.to_str().unwrap(),
        "--slurm",
        "--sbatch-option=--time=00:10:00",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("2 training tasks, then 4 measurement tasks"));
    let slurm = cluster.join("slurm");
    let submit = std::fs::read_to_string(slurm.join("submit.sh")).unwrap();
    assert!(submit.contains("--array=0-1 "), "{submit}");
    // Each trajectory's two measurements wait for its own training task only.
    for (k, offset) in [(0, 0), (1, 2)] {
        assert!(
            submit.contains(&format!(
                "--export=ALL,OFFSET={offset} --dependency=afterok:${{train_0}}_{k} --kill-on-invalid-dep=yes --array=0-1 "
            )),
            "{submit}"
        );
    }
    let train = std::fs::read_to_string(slurm.join("train.sbatch")).unwrap();
    assert!(train.contains("#SBATCH --time=00:10:00"), "{train}");
    // Nothing is run by writing the scripts.
    assert!(files(&cluster.join("runs")).is_empty());

    // Run the array tasks as Slurm would: each its own process, measurements after trainings.
    let task = |script: &str, k: usize| {
        let status = std::process::Command::new("bash")
            .arg(slurm.join(script))
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("OFFSET", "0")
            .status()
            .unwrap();
        assert!(status.success(), "{script} task {k}");
    };
    // A measurement before its training fails with a clear message and leaves nothing behind.
    let early = shearcell(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        cluster.to_str().unwrap(),
        "--task",
        "measure:0",
    ]);
    assert_eq!(early.status.code(), Some(2));
    assert!(text(&early.stderr).contains("the training of r000-mu0.3 has not run"));
    for k in 0..2 {
        task("train.sbatch", k);
    }
    // The collect job before the measurements ran (as after they failed): it writes the
    // manifest, runs nothing, and fails naming what is not done.
    let early = std::process::Command::new("bash")
        .arg(slurm.join("collect.sbatch"))
        .output()
        .unwrap();
    assert_eq!(early.status.code(), Some(1), "{}", text(&early.stderr));
    assert!(
        text(&early.stderr)
            .contains("4 of 6 tasks are not done: measure:0, measure:1, measure:2, measure:3"),
        "{}",
        text(&early.stderr)
    );
    assert!(files(&cluster.join("runs")).is_empty());
    assert_eq!(
        manifest(&cluster)["measurements"].as_array().unwrap().len(),
        4
    );
    for k in 0..4 {
        task("measure.sbatch", k);
    }
    task("collect.sbatch", 0);
    assert_eq!(results(&manifest(&cluster)), results(&manifest(&local)));
    // Out-of-range tasks are refused.
    let bad = shearcell(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        cluster.to_str().unwrap(),
        "--task",
        "measure:4",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        text(&bad.stderr).contains("measure:0 to measure:3"),
        "{}",
        text(&bad.stderr)
    );
}

#[test]
fn every_shipped_campaign_validates() {
    for name in [
        "campaigns/demo/campaign.toml",
        "campaigns/paper/campaign.toml",
        "campaigns/reproduction/campaign.toml",
        "campaigns/convergence/disks-200.toml",
        "campaigns/convergence/disks-400.toml",
        "campaigns/convergence/disks-800.toml",
        "campaigns/paper-mu0.1/campaign.toml",
    ] {
        let out = shearcell(&["check", workspace(name).to_str().unwrap()]);
        assert!(out.status.success(), "{name}: {}", text(&out.stderr));
        assert!(text(&out.stdout).contains("ok — campaign"), "{name}");
    }
}

/// A one-μ campaign on the small test scene at `disks` (60 or 120: the cell widened with √2),
/// 2 realizations, n = 1 … 5 (4 cycles, the fewest the convergence study reports), in `dir`.
fn sized_campaign(dir: &Path, disks: u32) -> PathBuf {
    let mut scene = std::fs::read_to_string(workspace("tests/data/dem-rig-small.toml")).unwrap();
    if disks == 120 {
        scene = scene
            .replace("width = 10.0", "width = 14.14")
            .replace("height = 16.0", "height = 22.6")
            .replace("count = 30", "count = 60");
    }
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let campaign = format!(
        "name = \"size {disks}\"\nscene = \"scene.toml\"\nprotocol = {:?}\nrealizations = 2\n\n\
         [axes]\nn = [1, 2, 3, 4, 5]\nfriction = [0.5]\n",
        workspace("tests/data/short-protocol.toml")
    );
    let path = dir.join("campaign.toml");
    std::fs::write(&path, campaign).unwrap();
    path
}

#[test]
fn the_convergence_study_reads_each_size_and_extrapolates() {
    let dir = scratch("convergence-study");
    let mut args = Vec::new();
    for disks in [60, 120] {
        let campaign = sized_campaign(&dir.join(format!("c{disks}")), disks);
        let out = dir.join(format!("runs{disks}"));
        let run = shearcell(&[
            "campaign",
            campaign.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
        ]);
        assert!(run.status.success(), "{}", text(&run.stderr));
        args.push(format!("{disks}={}", out.display()));
    }
    let report = dir.join("report");
    let mut study = vec!["study", "convergence"];
    study.extend(args.iter().map(String::as_str));
    study.extend(["--out", report.to_str().unwrap(), "--resamples", "50"]);
    let out = shearcell(&study);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(report.join("convergence.md")).unwrap();
    assert!(
        md.contains("| 60 | 4 | 2 |") && md.contains("| 120 | 4 | 2 |"),
        "{md}"
    );
    assert!(
        md.contains("Extrapolated to the paper's 4000 disks"),
        "{md}"
    );
    let csv = std::fs::read_to_string(report.join("convergence.csv")).unwrap();
    // 2 sizes × 1 number of cycles × 4 quantities, and 4 extrapolations with their slopes.
    assert_eq!(csv.lines().count(), 1 + 8 + 8, "{csv}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("convergence.json")).unwrap())
            .unwrap();
    assert_eq!(json["sizes"], serde_json::json!([60, 120]));
    assert_eq!(text(&out.stdout), md);

    // A folder without logs, a size named twice, a malformed argument: exit status 2, each
    // saying what was wrong.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let no_logs = format!("60={}", empty.display());
    let bad_out = dir.join("bad");
    for (bad, says) in [
        (vec![no_logs.as_str()], "no .mcap log"),
        (
            vec![args[0].as_str(), args[0].as_str()],
            "two campaigns of 60 disks",
        ),
        (vec!["sixty=dir"], "DISKS"),
    ] {
        let mut a = vec!["study", "convergence"];
        a.extend(bad);
        a.extend(["--out", bad_out.to_str().unwrap()]);
        let out = shearcell(&a);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {}", text(&out.stderr));
        assert!(
            text(&out.stderr).contains(says),
            "{a:?}: {}",
            text(&out.stderr)
        );
    }
}
