//! Snapshots: a run restored from a snapshot continues bit-identically to the uninterrupted run,
//! tangential history, neighbour list and walls included.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use shearcell_sim::{Snapshot, World};

#[test]
fn restored_run_continues_bit_identically() {
    restored_run_continues_bit_identically_from(false);
}

/// The snapshots a campaign committed before they were written in postcard (version 4,
/// bincode 1.3) still continue their runs bit for bit.
#[test]
fn a_snapshot_written_in_bincode_continues_bit_identically() {
    restored_run_continues_bit_identically_from(true);
}

fn restored_run_continues_bit_identically_from(legacy_file: bool) {
    let extra = "[[effect]]\nkind = \"piston\"\nmass = 20.0\npressure = 1.0\n[[effect]]\nkind = \"damping\"\nrate = 0.5";
    let toml = common::pile_toml(40, 10.0, 25.0, 0.5, extra);
    let mut uninterrupted = common::world(&toml);
    uninterrupted.run_steps(8000).unwrap();

    let mut first = common::world(&toml);
    first.run_steps(3000).unwrap();
    assert!(first.tangential_history_len() > 0);
    let dir = tempfile_dir();
    let path = dir.join("branch.snap");
    first.snapshot().save(&path).unwrap();
    if legacy_file {
        // As the bincode era wrote it: tag, version 4, bincode's default encoding.
        let mut bytes = b"SCSNAP\0\x04".to_vec();
        bincode::serialize_into(&mut bytes, &first.snapshot()).unwrap();
        std::fs::write(&path, bytes).unwrap();
    }
    drop(first);
    let mut restored = World::restore(Snapshot::load(&path).unwrap()).unwrap();
    restored.run_steps(5000).unwrap();

    let (a, b) = (uninterrupted.snapshot(), restored.snapshot());
    assert_eq!(a.state.time.to_bits(), b.state.time.to_bits());
    let p = (&a.state.particles, &b.state.particles);
    for (name, u, v) in [
        ("x", &p.0.x, &p.1.x),
        ("y", &p.0.y, &p.1.y),
        ("vx", &p.0.vx, &p.1.vx),
        ("omega", &p.0.omega, &p.1.omega),
    ] {
        assert!(
            u.iter()
                .zip(v.iter())
                .all(|(s, t)| s.to_bits() == t.to_bits()),
            "{name} differs after restore"
        );
    }
    assert!(a
        .list
        .history
        .iter()
        .zip(&b.list.history)
        .all(|(s, t)| s.to_bits() == t.to_bits()));
    let piston = |s: &Snapshot| {
        s.state
            .bodies
            .iter()
            .map(|b| (b.y.to_bits(), b.vy.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(piston(&a), piston(&b));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_corrupt_snapshot_is_refused_with_its_path() {
    let dir = tempfile_dir();
    let path = dir.join("bad.snap");
    std::fs::write(&path, b"SCSNAP\0\x04garbage").unwrap();
    let err = Snapshot::load(&path).unwrap_err().to_string();
    assert!(err.contains("bad.snap") && err.contains("corrupt"), "{err}");
    std::fs::write(&path, b"SCSNAP\0\x05garbage").unwrap();
    let err = Snapshot::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("bad.snap") && err.contains("corrupt snapshot (version 5)"),
        "{err}"
    );
    // Version 3 (before the load window of `dt_from_load` was kept) is another version.
    std::fs::write(&path, b"SCSNAP\0\x03garbage").unwrap();
    let err = Snapshot::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("format version 3; this shearcell reads versions 4 (bincode) and 5"),
        "{err}"
    );
    std::fs::write(&path, b"not a snapshot").unwrap();
    let err = Snapshot::load(&path).unwrap_err().to_string();
    assert!(err.contains("not a shearcell snapshot"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "shearcell-snap-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
