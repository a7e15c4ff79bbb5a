//! A training killed after a cycle and run again resumes from its checkpoint (issue 16, item 4):
//! its final snapshot is the uninterrupted training's bit for bit, its log the uninterrupted
//! log message for message, its summary the same but for wall time.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::data;

use shearcell_campaign::checkpoint::Checkpoint;
use shearcell_campaign::layout::Layout;
use shearcell_campaign::schedule::{run_one, Task};
use shearcell_campaign::task::{train_until, Start, StopAfter, TrainingSummary};
use shearcell_campaign::Campaign;
use shearcell_format::read_log;

/// Each message's topic and payload (the payload carries t_s; MCAP log times differ by each
/// run's start).
fn messages(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let log = read_log(path).unwrap();
    assert!(log.truncated.is_none(), "{:?}", log.truncated);
    log.messages
        .into_iter()
        .map(|m| (m.topic, m.data))
        .collect()
}

fn summary(path: &std::path::Path) -> TrainingSummary {
    let mut s: TrainingSummary =
        serde_json::from_slice(&std::fs::read(Layout::summary(path)).unwrap()).unwrap();
    s.wall_time_s = 0.0;
    s
}

#[test]
fn a_training_interrupted_after_cycle_1_resumes_to_the_uninterrupted_result() {
    interrupted_after_cycle_1_then_resumed(false);
}

/// The checkpoints a campaign committed before they were written in postcard (version 1, bincode
/// 1.3) still resume it, to the same result.
#[test]
fn a_checkpoint_written_in_bincode_resumes_the_training_alike() {
    interrupted_after_cycle_1_then_resumed(true);
}

/// `checkpoint` rewritten as the bincode era wrote it: tag, version 1, bincode's default
/// encoding of the same value.
fn rewrite_in_bincode(checkpoint: &std::path::Path) {
    let value = Checkpoint::load(checkpoint).unwrap();
    let mut bytes = b"SCCKPT\0\x01".to_vec();
    bincode::serialize_into(&mut bytes, &value).unwrap();
    assert_ne!(std::fs::read(checkpoint).unwrap(), bytes);
    std::fs::write(checkpoint, bytes).unwrap();
}

fn interrupted_after_cycle_1_then_resumed(legacy_checkpoint: bool) {
    // The small campaign's scene and protocol with n = 1 and 3: 2 training cycles, snapshots
    // after the preparation and after cycle 2.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(
        &file,
        format!(
            "scene = {:?}\nprotocol = {:?}\nrealizations = 1\n[axes]\nn = [1, 3]\n",
            data("dem-rig-small.toml").display().to_string(),
            data("short-protocol.toml").display().to_string()
        ),
    )
    .unwrap();
    let c = Campaign::load(&file).unwrap();
    let t = &c.trajectories[0];
    assert_eq!(t.cycles, 2);

    let whole = Layout::new(&dir.path().join("whole"));
    assert_eq!(
        run_one(&c, &whole, Task::Train(0)).unwrap(),
        Some(Start::Fresh)
    );

    let resumed = Layout::new(&dir.path().join("resumed"));
    resumed.create().unwrap();
    let (none, _) = train_until(&c, t, &resumed, Some(StopAfter(1))).unwrap();
    assert!(none.is_none());
    // Killed after cycle 1: a checkpoint, an unfinished log, no final outputs.
    assert!(resumed.checkpoint(t).is_file());
    assert!(!resumed.training_log(t).exists());
    assert!(!resumed.snapshot(t, 2).exists());
    if legacy_checkpoint {
        rewrite_in_bincode(&resumed.checkpoint(t));
    }
    assert_eq!(
        run_one(&c, &resumed, Task::Train(0)).unwrap(),
        Some(Start::Resumed { after_cycles: 1 })
    );
    assert!(
        !resumed.checkpoint(t).exists(),
        "removed once the training is done"
    );

    for k in [0, 2] {
        assert_eq!(
            std::fs::read(whole.snapshot(t, k)).unwrap(),
            std::fs::read(resumed.snapshot(t, k)).unwrap(),
            "snapshot after {k} cycles"
        );
    }
    let (a, b) = (whole.training_log(t), resumed.training_log(t));
    assert_eq!(summary(&a), summary(&b));
    let (ma, mb) = (messages(&a), messages(&b));
    assert!(ma.len() > 100);
    assert_eq!(ma.len(), mb.len());
    assert!(
        ma == mb,
        "the resumed log differs from the uninterrupted one"
    );
    // The metadata is the first attempt's, the campaign record included.
    let log = read_log(&b).unwrap();
    assert_eq!(log.metadata("campaign").unwrap()["role"], "training");
}

#[test]
fn a_checkpoint_whose_log_is_gone_restarts_the_training_from_the_start() {
    let c = Campaign::load(&data("campaign-small/campaign.toml")).unwrap();
    let t = &c.trajectories[0];
    let dir = tempfile::tempdir().unwrap();
    let out = Layout::new(dir.path());
    out.create().unwrap();
    train_until(&c, t, &out, Some(StopAfter(0))).unwrap();
    std::fs::remove_file(shearcell_campaign::layout::partial(&out.training_log(t))).unwrap();
    match run_one(&c, &out, Task::Train(0)).unwrap() {
        Some(Start::Restarted { why }) => assert!(why.contains("missing"), "{why}"),
        other => panic!("expected a restart, got {other:?}"),
    }
    assert!(out.training_log(t).is_file());
}
