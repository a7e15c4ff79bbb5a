//! Hostile input files, seeded and bounded in time: every committed scene, protocol, rig.toml
//! and campaign is mutated (a number made NaN, ±inf, 0, negative, huge or tiny; a field dropped
//! or duplicated; a value's type swapped) and given to `shearcell check` under a 1 GiB
//! address-space limit. Each must end in exit 2 with a message naming the file and the field
//! mutated (or the table holding it), or
//! in a successful check whose printed bounds are within the run limits — never a panic (101),
//! an abort or a kill (an allocation beyond the limit aborts), never a hang.
//!
//! Small scenes that pass are also run (`shearcell sim`) under the same limits: a check that
//! passes must be a run that ends.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::{scratch, text, workspace};

/// Mutated variants per committed file (about 600 in all).
const VARIANTS_PER_FILE: usize = 24;
/// The address-space limit of each child, KiB.
const MEMORY_LIMIT_KIB: u64 = 1 << 20;
/// A check or a small run that takes longer than this has hung.
const TIME_LIMIT: Duration = Duration::from_secs(60);

/// The committed input files, relative to the workspace, with the folders a campaign reads.
fn committed_inputs() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for dir in [
        "scenes",
        "protocols",
        "rigs",
        "tests/data",
        "campaigns/demo",
        "study",
        "campaigns/paper",
        "campaigns/reproduction",
        "campaigns/convergence",
        "campaigns/paper-mu0.1",
        "tests/data/campaign-small",
    ] {
        for entry in std::fs::read_dir(workspace(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                files.push(path.strip_prefix(workspace("")).unwrap().to_path_buf());
            }
        }
    }
    files.sort();
    files
}

/// Run the binary under the memory limit, killed after [`TIME_LIMIT`].
fn limited(args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_shearcell");
    let script = format!(
        "ulimit -v {MEMORY_LIMIT_KIB}; exec timeout -s KILL {} \"$0\" \"$@\"",
        TIME_LIMIT.as_secs()
    );
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(bin)
        .args(args)
        .output()
        .expect("run shearcell")
}

/// The dotted paths of every leaf of a TOML value.
fn leaves(value: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                path.push(k.clone());
                leaves(v, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (k, v) in a.iter().enumerate() {
                path.push(k.to_string());
                leaves(v, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
    if !path.is_empty() {
        out.push(path.clone());
    }
}

fn at<'a>(value: &'a mut toml::Value, path: &[String]) -> Option<&'a mut toml::Value> {
    path.iter().try_fold(value, |v, key| match v {
        toml::Value::Table(t) => t.get_mut(key),
        toml::Value::Array(a) => a.get_mut(key.parse::<usize>().ok()?),
        _ => None,
    })
}

/// One mutation of `text`, what it did (for the failure message), and the keys of the field it
/// touched (outermost first; empty for a doubled line).
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> (String, String, Vec<String>) {
    let mut doc: toml::Value = toml::Value::Table(text.parse().unwrap());
    let mut paths = Vec::new();
    leaves(&doc, &mut Vec::new(), &mut paths);
    let path = paths.choose(rng).unwrap().clone();
    let what = rng.gen_range(0..10);
    if what == 9 {
        // Duplicate a line (TOML refuses a key given twice).
        let lines: Vec<&str> = text.lines().collect();
        let k = rng.gen_range(0..lines.len());
        let mut out: Vec<&str> = lines.clone();
        out.insert(k, lines[k]);
        return (
            out.join("\n"),
            format!("line {} doubled", k + 1),
            Vec::new(),
        );
    }
    let numbers = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -1.0,
        -1e300,
        1e300,
        1e12,
        5e-324,
        1e-12,
    ];
    let (parent, last) = path.split_at(path.len() - 1);
    let description;
    match what {
        0 => {
            // Drop the field.
            if let Some(toml::Value::Table(t)) = at(&mut doc, parent) {
                t.remove(&last[0]);
            } else if let Some(toml::Value::Array(a)) = at(&mut doc, parent) {
                let k: usize = last[0].parse().unwrap();
                a.remove(k);
            }
            description = format!("{} dropped", path.join("."));
        }
        1 => {
            let v = at(&mut doc, &path).unwrap();
            *v = toml::Value::String("x".into());
            description = format!("{} = \"x\"", path.join("."));
        }
        2 => {
            let v = at(&mut doc, &path).unwrap();
            *v = toml::Value::Table(toml::map::Map::new());
            description = format!("{} = {{}}", path.join("."));
        }
        3 => {
            let v = at(&mut doc, &path).unwrap();
            let n = [0_i64, -1, i64::MAX, 1_000_000_000, 3][rng.gen_range(0..5)];
            *v = toml::Value::Integer(n);
            description = format!("{} = {n}", path.join("."));
        }
        _ => {
            let v = at(&mut doc, &path).unwrap();
            let x = *numbers.choose(rng).unwrap();
            *v = match v {
                // An integer field keeps its type where the number is one.
                toml::Value::Integer(_) if x.is_finite() && x.fract() == 0.0 && x.abs() < 9e18 => {
                    toml::Value::Integer(x as i64)
                }
                _ => toml::Value::Float(x),
            };
            description = format!("{} = {x:e}", path.join("."));
        }
    }
    let keys = path
        .into_iter()
        .filter(|k| k.parse::<usize>().is_err())
        .collect();
    (toml::to_string(&doc).unwrap(), description, keys)
}

/// Copy the folders the inputs live in (campaigns read their scene and protocol beside them).
fn copy_tree(to: &Path) {
    for file in committed_inputs() {
        let dest = to.join(&file);
        std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
        std::fs::copy(workspace(file.to_str().unwrap()), dest).unwrap();
    }
}

/// The number after `prefix` in `line`.
fn number_after(line: &str, prefix: &str) -> Option<f64> {
    let rest = &line[line.find(prefix)? + prefix.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || ".e+-".contains(c)))
        .unwrap_or(rest.len());
    rest[..end].parse().ok()
}

#[test]
fn mutated_inputs_are_refused_precisely_or_bounded() {
    let root = scratch("input-fuzz");
    copy_tree(&root);
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut refused, mut passed, mut ran) = (0, 0, 0);
    let mut unnamed: Vec<String> = Vec::new();
    for file in committed_inputs() {
        let path = root.join(&file);
        let original = std::fs::read_to_string(&path).unwrap();
        let name = path.to_str().unwrap().to_string();
        for _ in 0..VARIANTS_PER_FILE {
            let (mutated, what, keys) = mutate(&original, &mut rng);
            std::fs::write(&path, &mutated).unwrap();
            let out = limited(&["check", &name]);
            let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
            let context = format!("{} with {what}:\n{stdout}{stderr}", file.display());
            match out.status.code() {
                Some(2) => {
                    refused += 1;
                    // `error: FILE: FIELD: what was expected`, FILE one of the inputs.
                    let message = stderr.trim_start_matches("error: ");
                    assert!(
                        stderr.starts_with("error: ") && message.contains(".toml"),
                        "no file named: {context}"
                    );
                    let after_file = &message[message.find(".toml").unwrap() + 5..];
                    assert!(
                        after_file.starts_with(": ") && after_file[2..].contains(':')
                            || after_file.contains("expected"),
                        "no field named: {context}"
                    );
                    // The field named is the one mutated, or the table holding it.
                    if !keys.is_empty() && !keys.iter().any(|k| message.contains(k.as_str())) {
                        unnamed.push(context.clone());
                    }
                }
                Some(0) => {
                    passed += 1;
                    if let Some(steps) = number_after(&stdout, "`sim` runs ") {
                        assert!(steps <= 1e10, "unbounded run: {context}");
                        let small =
                            original.contains("kind = \"list\"") || file.starts_with("tests/data");
                        if small && steps <= 2e6 {
                            let run = limited(&["sim", &name, "--quiet"]);
                            assert!(
                                matches!(run.status.code(), Some(0..=2)),
                                "the run of a passing check crashed or hung ({:?}): {context}\n{}",
                                run.status,
                                text(&run.stderr)
                            );
                            ran += 1;
                        }
                    }
                    if let Some(mb) = number_after(&stdout, "a log of at most ") {
                        let limit_gb = number_after(&stdout, "max_log_gb = ").unwrap();
                        assert!(mb <= limit_gb * 1000.0, "log beyond its bound: {context}");
                    }
                }
                other => panic!("exit {other:?} (a panic, abort or kill): {context}"),
            }
        }
        std::fs::write(&path, &original).unwrap();
    }
    eprintln!("{refused} refused, {passed} passed the check, {ran} of those run");
    assert!(
        unnamed.is_empty(),
        "{} refusals do not name the mutated field:\n{}",
        unnamed.len(),
        unnamed.join("\n---\n")
    );
    assert!(
        refused > 100 && passed > 10,
        "{refused} refused, {passed} passed"
    );
}
