//! Hostile logs: a real log (four topics, metadata, many chunks) cut at every length of a
//! stride and hit by ~200 seeded single-byte flips, some aimed at the string-map lengths of
//! metadata and channel records. On every variant the reader neither panics nor allocates much
//! beyond the file's size, recovery saves only messages that were written and at least as many
//! as python's `mcap` reads (with its CRC checks), and the recovered file reads back whole.

#![allow(clippy::unwrap_used, clippy::expect_used)]
// The counting allocator below needs `unsafe impl GlobalAlloc`; nothing else here is unsafe.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use shearcell_format::messages::{DisplacementBatch, Pressure, SimDiagnostics, StagePosition};
use shearcell_format::Result;
use shearcell_format::{read_log, recover, stream_log, LogMessage, LogOptions, LogWriter};

/// Counts the bytes allocated on each thread, to measure a read's peak.
struct Counting;

thread_local! {
    static NOW: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn grow(n: usize) {
    let _ = NOW.try_with(|now| {
        let v = now.get() + n;
        now.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

fn shrink(n: usize) {
    let _ = NOW.try_with(|now| now.set(now.get().saturating_sub(n)));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        shrink(layout.size());
    }
    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            shrink(layout.size());
            grow(new_size);
        }
        q
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// What `f` returns and the most it had allocated at once on this thread.
fn peak<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = NOW.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, PEAK.with(Cell::get).saturating_sub(base))
}

/// Counts messages and keeps nothing: what streaming itself allocates.
struct CountOnly(usize);

impl shearcell_format::Visitor for CountOnly {
    fn metadata(&mut self, _: &str, _: &BTreeMap<String, String>) -> Result<()> {
        Ok(())
    }
    fn message(&mut self, _: &str, _: u64, _: &[u8]) -> Result<()> {
        self.0 += 1;
        Ok(())
    }
}

fn entries(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// 2000 messages on four topics in 16 KiB chunks, metadata before, between and after them.
/// The four messages written at step `k`, in order.
fn written_at(k: u32) -> (StagePosition, Pressure, DisplacementBatch, SimDiagnostics) {
    let t_s = f64::from(k) / 100.0;
    (
        StagePosition {
            t_s,
            position_m: 0.3 + 1e-6 * f64::from(k),
        },
        Pressure {
            t_s,
            pressure_n_per_m: 5.0 * f64::from(k),
        },
        DisplacementBatch {
            t_s,
            sample_rate_hz: 10_000.0,
            displacement_m: (0..20).map(|s| f64::from(s * k % 97) * 1e-8).collect(),
        },
        SimDiagnostics {
            t_s,
            kinetic_energy_j: 1e-3 / f64::from(k + 1),
            contacts: 700 + u64::from(k),
            coordination: 3.5,
            max_overlap_m: 1e-5,
            packing_fraction: 0.81,
            dt_s: 6e-6,
        },
    )
}

/// Every message of the log `write_log` writes, as (topic, JSON value), in order.
fn written_messages() -> Vec<(String, serde_json::Value)> {
    use shearcell_format::Topic;
    fn one<T: Topic + serde::Serialize>(m: &T) -> (String, serde_json::Value) {
        (T::TOPIC.to_string(), serde_json::to_value(m).unwrap())
    }
    (0..500u32)
        .flat_map(|k| {
            let (a, b, c, d) = written_at(k);
            [one(&a), one(&b), one(&c), one(&d)]
        })
        .collect()
}

fn write_log(path: &Path) -> shearcell_format::writer::LogSummary {
    let options = LogOptions {
        start_unix_nanos: 1_700_000_000_000_000_000,
        flush_interval: Duration::from_secs(3600),
        chunk_size: 16 << 10,
    };
    let mut w = LogWriter::create(path, options).unwrap();
    w.write_metadata(
        "run",
        &entries(&[
            ("id", "hostile"),
            ("rig_backend", "simulated"),
            ("notes", ""),
        ]),
    )
    .unwrap();
    w.write_metadata("sample", &entries(&[("grains", "1000"), ("d_m", "0.004")]))
        .unwrap();
    for k in 0..500u32 {
        let (stage, pressure, batch, diagnostics) = written_at(k);
        w.log(&stage).unwrap();
        w.log(&pressure).unwrap();
        w.log(&batch).unwrap();
        w.log(&diagnostics).unwrap();
        if k == 250 {
            w.write_metadata("note", &entries(&[("text", "half way")]))
                .unwrap();
        }
    }
    w.write_metadata("end", &entries(&[("reason", "done")]))
        .unwrap();
    w.finish().unwrap()
}

/// Offsets of the length fields worth aiming at: each metadata record's string-map length and
/// first key length (data section), each channel's metadata-map length (summary), and the high
/// bytes of each chunk's uncompressed size.
fn length_fields(bytes: &[u8]) -> Vec<usize> {
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let mut fields = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() - 8 {
        let opcode = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let body = pos + 9;
        match opcode {
            0x0c => {
                let map = body + 4 + u32_at(body);
                fields.extend([map + 3, map + 1, map + 4 + 3, map + 4]);
            }
            0x04 => {
                let topic = body + 4;
                let encoding = topic + 4 + u32_at(topic);
                let map = encoding + 4 + u32_at(encoding);
                fields.extend([map + 3, map]);
            }
            0x06 => fields.extend([body + 16 + 2, body + 16 + 3, body + 16 + 4]),
            _ => {}
        }
        pos = body + len;
    }
    fields
}

/// Messages python's `mcap` reads from each file: with CRC checks and without.
fn python_counts(files: &[PathBuf], total: usize) -> Option<BTreeMap<String, (usize, usize)>> {
    let ok = Command::new("python3")
        .args(["-c", "import mcap"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        if std::env::var("CI").is_ok() {
            panic!("python3 with the mcap package is required in CI (.ci/run installs it)");
        }
        eprintln!("skipping the python comparison: python3 -c 'import mcap' fails");
        return None;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/count_messages.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(total.to_string())
        .args(files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    Some(
        counts
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| {
                let n = |key: &str| v[key].as_u64().unwrap() as usize;
                (k.clone(), (n("crc"), n("no_crc")))
            })
            .collect(),
    )
}

/// Whether `part` is `whole` with some messages left out, the rest in order.
fn is_subsequence(part: &[LogMessage], whole: &[LogMessage]) -> bool {
    let mut rest = whole.iter();
    part.iter().all(|m| rest.any(|w| w == m))
}

#[test]
fn truncated_and_flipped_logs_never_panic_stay_bounded_and_recover_at_least_what_python_reads() {
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let good_path = dir.path().join("good.mcap");
    let summary = write_log(&good_path);
    let written = summary.messages as usize;
    let good = std::fs::read(&good_path).unwrap();
    let original = read_log(&good_path).unwrap();
    assert!(original.truncated.is_none());
    assert_eq!(original.messages.len(), written);
    // What is read is what was written, topic and content, in order: the reference every
    // variant's recovery is compared with below.
    let expected = written_messages();
    assert_eq!(expected.len(), written);
    for (k, (m, (topic, value))) in original.messages.iter().zip(&expected).enumerate() {
        assert_eq!(&m.topic, topic, "message {k}");
        let read: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(&read, value, "message {k} on {topic}");
    }
    let payload: usize = original.messages.iter().map(|m| m.data.len()).sum();

    let mut variants: Vec<(String, Vec<u8>)> = Vec::new();
    let stride = good.len() / 60;
    for cut in
        (0..good.len())
            .step_by(stride)
            .chain([good.len() - 1, good.len() - 8, good.len() - 37])
    {
        variants.push((format!("cut-{cut}"), good[..cut].to_vec()));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20_240_611);
    let aimed = length_fields(&good);
    let mut flips: Vec<(usize, u8)> = aimed.iter().map(|&at| (at, 0x80)).collect();
    while flips.len() < 200 {
        flips.push((rng.gen_range(0..good.len()), rng.gen_range(1..=255u8)));
    }
    for &(at, mask) in &flips {
        let mut bytes = good.clone();
        bytes[at] ^= mask;
        variants.push((format!("flip-{at}-{mask:02x}"), bytes));
    }
    let files: Vec<PathBuf> = variants
        .iter()
        .enumerate()
        .map(|(k, (_, bytes))| {
            let path = dir.path().join(format!("v{k:03}.mcap"));
            std::fs::write(&path, bytes).unwrap();
            path
        })
        .collect();
    let python = python_counts(&files, written);
    let python_s = started.elapsed().as_secs_f64();

    let fixed = dir.path().join("fixed.mcap");
    let (mut worst_stream, mut worst_read) = (0usize, 0usize);
    let (mut total_recovered, mut total_python, mut total_python_no_crc) = (0, 0, 0);
    let (mut refused, mut below_no_crc) = (0, Vec::new());
    let (mut whole_recovered, mut whole_python) = (0, 0);
    for ((name, bytes), path) in variants.iter().zip(&files) {
        let len = bytes.len();
        // Streaming holds one chunk at a time: whatever the lengths say, the reader allocates
        // at most about the file's size (plus the decompression slack and buffers).
        let (streamed, allocated) = peak(|| stream_log(path, &mut CountOnly(0)));
        worst_stream = worst_stream.max(allocated);
        assert!(
            allocated <= 2 * len + (72 << 20),
            "{name}: streaming allocated {allocated} bytes for a file of {len}"
        );
        let (read, allocated) = peak(|| read_log(path));
        worst_read = worst_read.max(allocated);
        // Reading whole holds every message: at most about three times the good log's payload
        // (the messages, their topics and the decompressed chunk in hand) plus the buffers,
        // whatever a flipped length claims.
        assert!(
            allocated <= 3 * payload + (72 << 20),
            "{name}: read_log allocated {allocated} bytes for a log of {payload} payload bytes"
        );
        let read = match read {
            Ok(log) => log.messages.len(),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(&path.display().to_string()), "{name}: {e}");
                assert!(streamed.is_err(), "{name}: streamed but not read");
                refused += 1;
                0
            }
        };
        let _ = std::fs::remove_file(&fixed);
        let recovered = match recover(path, &fixed) {
            Ok(saved) if saved.log.messages.is_empty() => {
                assert!(
                    !fixed.exists(),
                    "{name}: nothing recovered, yet a file written"
                );
                0
            }
            Ok(saved) => {
                let unwritten: Vec<_> = saved
                    .log
                    .messages
                    .iter()
                    .filter(|m| !original.messages.contains(m))
                    .take(2)
                    .collect();
                assert!(
                    is_subsequence(&saved.log.messages, &original.messages),
                    "{name}: recovered messages that were not written, e.g. {unwritten:?}"
                );
                let back = read_log(&fixed).unwrap();
                assert!(back.truncated.is_none(), "{name}: {:?}", back.truncated);
                assert_eq!(back.messages, saved.log.messages, "{name}");
                saved.log.messages.len()
            }
            Err(e) => {
                // Only a file with nothing readable at all is refused.
                let e = e.to_string();
                assert!(e.contains("not an MCAP log"), "{name}: {e}");
                0
            }
        };
        assert!(
            recovered >= read,
            "{name}: recovered {recovered}, read {read}"
        );
        total_recovered += recovered;
        whole_recovered += usize::from(recovered == written);
        if let Some(python) = &python {
            let (crc, no_crc) = python[&path.display().to_string()];
            assert!(
                recovered >= crc,
                "{name}: recovered {recovered}, python read {crc}"
            );
            total_python += crc;
            whole_python += usize::from(crc == written);
            total_python_no_crc += no_crc;
            if recovered < no_crc {
                below_no_crc.push(format!("{name}: {recovered} < {no_crc}"));
            }
        }
    }
    eprintln!(
        "{} variants ({} aimed flips) of a {}-byte log of {written} messages in {} chunks: recovered {total_recovered} \
         messages, python {total_python} with CRC checks, {total_python_no_crc} without; \
         {refused} refused by read_log; peak allocation {worst_stream} bytes streaming, \
         {worst_read} reading whole; {:.1} s ({python_s:.1} s until python was done)",
        variants.len(),
        aimed.len(),
        good.len(),
        summary.chunks,
        started.elapsed().as_secs_f64()
    );
    eprintln!(
        "all {written} messages: recovered from {whole_recovered} variants, python (with CRC \
         checks) read them from {whole_python}"
    );
    // Python without CRC checks also takes chunks whose content is corrupt; recovery does not.
    eprintln!(
        "variants where python without CRC checks read more: {}",
        below_no_crc.len()
    );
    for line in &below_no_crc {
        eprintln!("  {line}");
    }
}

#[test]
fn a_flipped_topic_in_the_summary_does_not_rename_the_recovered_messages() {
    // The summary's channel records carry no checksum; the chunks' copies do. A flip in the
    // last copy of a topic string (the summary's) must not reach the recovered messages.
    let dir = tempfile::tempdir().unwrap();
    let good_path = dir.path().join("good.mcap");
    write_log(&good_path);
    let original = read_log(&good_path).unwrap();
    let mut bytes = std::fs::read(&good_path).unwrap();
    let topic = b"/sensor/pressure";
    let at = bytes
        .windows(topic.len())
        .rposition(|w| w == topic)
        .expect("the topic is in the file");
    bytes[at + 3] = b'\t';
    let broken = dir.path().join("broken.mcap");
    std::fs::write(&broken, &bytes).unwrap();
    let saved = recover(&broken, &dir.path().join("fixed.mcap")).unwrap();
    assert!(!saved.log.messages.is_empty());
    assert!(
        is_subsequence(&saved.log.messages, &original.messages),
        "a message came back under a topic that was never written"
    );
}
