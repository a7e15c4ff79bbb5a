//! The log format: round trip, a killed writer, a truncated copy, recovery, export, bad files.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::time::Duration;

use shearcell_format::export::{export, Format};
use shearcell_format::messages::{
    DisplacementBatch, Pressure, SimDiagnostics, StagePosition, PRESSURE, STAGE_POSITION,
};
use shearcell_format::{read_log, recover, LogOptions, LogWriter};

fn options(flush: Duration) -> LogOptions {
    LogOptions {
        start_unix_nanos: 1_700_000_000_000_000_000,
        flush_interval: flush,
        chunk_size: 1 << 20,
    }
}

fn run_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("id".to_string(), "test-run".to_string()),
        ("rig_backend".to_string(), "simulated".to_string()),
    ])
}

/// 200 of each message, t_s = k / 100.
fn write_messages(w: &mut LogWriter) {
    for k in 0..200 {
        let t_s = k as f64 / 100.0;
        w.log(&StagePosition {
            t_s,
            position_m: 0.3 + 1e-6 * k as f64,
        })
        .unwrap();
        w.log(&Pressure {
            t_s,
            pressure_n_per_m: 5.0 * k as f64,
        })
        .unwrap();
        w.log(&DisplacementBatch {
            t_s,
            sample_rate_hz: 10_000.0,
            displacement_m: (0..100).map(|s| (s as f64) * 1e-7).collect(),
        })
        .unwrap();
        w.log(&SimDiagnostics {
            t_s,
            kinetic_energy_j: 1e-3,
            contacts: 700 + k,
            coordination: 3.5,
            max_overlap_m: 1e-5,
            packing_fraction: 0.81,
            dt_s: 6e-6,
        })
        .unwrap();
    }
}

#[test]
fn everything_written_is_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = LogWriter::create(&path, options(Duration::from_secs(1))).unwrap();
    w.write_metadata("run", &run_metadata()).unwrap();
    write_messages(&mut w);
    let summary = w.finish().unwrap();
    assert_eq!(summary.messages, 800);
    let log = read_log(&path).unwrap();
    assert!(log.truncated.is_none(), "{:?}", log.truncated);
    assert_eq!(log.messages.len(), 800);
    assert_eq!(log.metadata("run"), Some(&run_metadata()));
    let positions: Vec<StagePosition> = log
        .topic(STAGE_POSITION)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert_eq!(positions.len(), 200);
    for (k, p) in positions.iter().enumerate() {
        // JSON carries f64 exactly (shortest round-trip representation).
        assert_eq!(
            *p,
            StagePosition {
                t_s: k as f64 / 100.0,
                position_m: 0.3 + 1e-6 * k as f64
            }
        );
    }
    // log_time = run start + t_s.
    let m = log.topic(PRESSURE).nth(150).unwrap();
    assert_eq!(m.log_time_nanos, 1_700_000_000_000_000_000 + 1_500_000_000);
}

#[test]
fn a_killed_writer_leaves_every_flushed_chunk_readable_and_recover_makes_it_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let mut w = LogWriter::create(&path, options(Duration::from_secs(3600))).unwrap();
    w.write_metadata("run", &run_metadata()).unwrap();
    write_messages(&mut w);
    w.flush().unwrap();
    // Messages after the last flush sit in the open chunk: a killed process loses them.
    w.log(&Pressure {
        t_s: 9.0,
        pressure_n_per_m: 1.0,
    })
    .unwrap();
    std::mem::forget(w); // as SIGKILL: no finish, no destructor
    let log = read_log(&path).unwrap();
    assert!(log.truncated.is_some());
    assert_eq!(log.messages.len(), 800, "every flushed message is readable");
    assert_eq!(log.metadata("run"), Some(&run_metadata()));

    let fixed = dir.path().join("fixed.mcap");
    let recovered = recover(&path, &fixed).unwrap();
    assert_eq!(recovered.log.messages.len(), 800);
    let whole = read_log(&fixed).unwrap();
    assert!(whole.truncated.is_none(), "{:?}", whole.truncated);
    assert_eq!(whole.messages, log.messages);
    assert_eq!(whole.metadata, log.metadata);
    // Indexed: the summary is there.
    let bytes = std::fs::read(&fixed).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert!(!summary.chunk_indexes.is_empty());
}

#[test]
fn a_file_cut_anywhere_reads_up_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("whole.mcap");
    // A chunk per message batch: flush interval zero.
    let mut w = LogWriter::create(&path, options(Duration::ZERO)).unwrap();
    write_messages(&mut w);
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut previous = 0;
    for fraction in [0.1, 0.35, 0.5, 0.77, 0.95] {
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..(bytes.len() as f64 * fraction) as usize]).unwrap();
        let log = read_log(&cut).unwrap();
        assert!(log.truncated.is_some(), "cut at {fraction}");
        // One chunk per message here, so a cut loses at most the chunk it falls in.
        assert!(
            log.messages.len() >= previous,
            "cut at {fraction}: {} messages",
            log.messages.len()
        );
        assert!(
            log.messages.len() as f64 >= 800.0 * fraction * 0.8,
            "cut at {fraction}: only {}",
            log.messages.len()
        );
        previous = log.messages.len();
    }
}

#[test]
fn export_writes_csv_and_json_lines() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = LogWriter::create(&path, options(Duration::from_secs(1))).unwrap();
    write_messages(&mut w);
    w.finish().unwrap();
    let log = read_log(&path).unwrap();
    let mut csv = Vec::new();
    assert_eq!(
        export(&log, "run.mcap", PRESSURE, Format::Csv, &mut csv).unwrap(),
        200
    );
    let text = String::from_utf8(csv).unwrap();
    assert_eq!(text.lines().next(), Some("t_s,pressure_n_per_m"));
    assert_eq!(text.lines().nth(2), Some("0.01,5.0"));
    let mut csv = Vec::new();
    assert_eq!(
        export(
            &log,
            "run.mcap",
            "/sensor/displacement",
            Format::Csv,
            &mut csv
        )
        .unwrap(),
        200 * 100
    );
    let mut json = Vec::new();
    export(&log, "run.mcap", PRESSURE, Format::Json, &mut json).unwrap();
    let first: Pressure =
        serde_json::from_str(String::from_utf8(json).unwrap().lines().next().unwrap()).unwrap();
    assert_eq!(
        first,
        Pressure {
            t_s: 0.0,
            pressure_n_per_m: 0.0
        }
    );
    let err = export(&log, "run.mcap", "/nope", Format::Csv, &mut Vec::new())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("run.mcap") && err.contains("/nope") && err.contains(PRESSURE),
        "{err}"
    );
}

#[test]
fn a_file_that_is_not_a_log_is_refused_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, b"just some text").unwrap();
    let err = read_log(&path).unwrap_err().to_string();
    assert!(
        err.contains("notes.txt") && err.contains("not an MCAP log"),
        "{err}"
    );
    let err = read_log(&dir.path().join("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.mcap"), "{err}");
}

#[test]
fn corrupt_bytes_cost_the_chunk_they_fall_in_with_a_report_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = LogWriter::create(&path, options(Duration::ZERO)).unwrap();
    write_messages(&mut w);
    w.finish().unwrap();
    let good = std::fs::read(&path).unwrap();
    let bad = dir.path().join("bad.mcap");
    // A record length near u64::MAX right after the magic (would overflow a length sum).
    let mut huge = good[..8].to_vec();
    huge.push(0x01);
    huge.extend_from_slice(&[0xff; 8]);
    huge.extend_from_slice(&[0u8; 64]);
    std::fs::write(&bad, &huge).unwrap();
    let log = read_log(&bad).unwrap();
    assert!(log.truncated.is_some() && log.messages.is_empty());
    // Flipped bytes in the middle of the data: the chunk's CRC (or an index record's own
    // lengths) catches it; the read goes on after it, so at most the two chunks it touches are
    // lost (one message per chunk here).
    for at in [0.3, 0.6] {
        let mut flipped = good.clone();
        let k = (good.len() as f64 * at) as usize;
        for b in &mut flipped[k..k + 16] {
            *b ^= 0x5a;
        }
        std::fs::write(&bad, &flipped).unwrap();
        let log = read_log(&bad).unwrap();
        let why = log.truncated.expect("corruption not reported");
        assert!(why.contains("unreadable"), "{why}");
        assert!(
            (798..=800).contains(&log.messages.len()),
            "{} messages",
            log.messages.len()
        );
    }
    // Pure garbage after a valid magic.
    let mut garbage = good[..8].to_vec();
    garbage.extend((0..4096u32).map(|k| (k.wrapping_mul(2654435761) >> 13) as u8));
    std::fs::write(&bad, &garbage).unwrap();
    assert!(read_log(&bad).unwrap().truncated.is_some());
}

#[test]
fn non_finite_or_negative_times_are_refused_not_written_as_null() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = LogWriter::create(
        &dir.path().join("run.mcap"),
        options(Duration::from_secs(1)),
    )
    .unwrap();
    let err = w
        .log(&Pressure {
            t_s: 1.0,
            pressure_n_per_m: f64::NAN,
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains(PRESSURE) && err.contains("NaN"), "{err}");
    assert!(w
        .log(&Pressure {
            t_s: f64::INFINITY,
            pressure_n_per_m: 1.0
        })
        .is_err());
    assert!(w
        .log(&Pressure {
            t_s: -1.0,
            pressure_n_per_m: 1.0
        })
        .is_err());
    w.log(&Pressure {
        t_s: 1.0,
        pressure_n_per_m: 1.0,
    })
    .unwrap();
    assert_eq!(w.finish().unwrap().messages, 1);
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_says_no_space_left_and_names_the_file() {
    let full = std::path::Path::new("/dev/full");
    if !full.exists() {
        eprintln!("skipping: no /dev/full");
        return;
    }
    // /dev/full refuses every write with ENOSPC; the error comes out once a chunk is written.
    let mut w = LogWriter::create(full, options(Duration::ZERO)).unwrap();
    let err = (0..100)
        .find_map(|k| {
            w.log(&Pressure {
                t_s: f64::from(k),
                pressure_n_per_m: 1.0,
            })
            .and_then(|()| w.flush())
            .err()
        })
        .expect("writing to /dev/full must fail");
    let text = err.to_string();
    assert!(
        text.contains("no space left on device") && text.contains("/dev/full"),
        "{text}"
    );
    assert!(
        matches!(err, shearcell_format::LogError::DiskFull { .. }),
        "{err:?}"
    );
    // Finishing fails the same way rather than claiming a whole file.
    let err = w.finish().unwrap_err().to_string();
    assert!(err.contains("no space left on device"), "{err}");
}
