//! Golden trajectory hashes (issue 35, item 7): a change of results is a decision, not an
//! accident. Every shipped scene is stepped from its build until its first contacts have formed
//! and then [`STEPS_AFTER_CONTACT`] steps more, and its state hashed bit for bit; the simulated
//! rigs without the engine (kinematic, analytic) run the short protocol through the binary; the small test campaign
//! runs whole (trainings, snapshots, branched measurements). Each hash is compared with
//! `tests/golden/hashes.toml`, so any change of any bit of a trajectory, on whatever CPU runs the
//! tests (a kernel that differs there shows up too), fails here with the files it touched.
//!
//! A deliberate change of results is blessed with
//! `SHEARCELL_BLESS=1 cargo test --test golden`, which rewrites the file; the commit
//! that does so says why the results changed.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use common::{run_protocol, scratch, workspace};
use shearcell_campaign::layout::Layout;
use shearcell_campaign::Campaign;
use shearcell_daq::simulated::cell::{self, SimulatedCell};
use shearcell_format::reader::read_log;
use shearcell_sim::World;

/// Steps run after the first contact: long enough that contacts multiply, slide and carry
/// tangential history (the engine's first divergence in issue 35 showed one step after the
/// first contact), short enough that the paper's 4000 disks take about a second.
const STEPS_AFTER_CONTACT: u64 = 4000;
/// The first contact is looked for every this many steps.
const CONTACT_PROBE_STEPS: u64 = 100;
/// A scene that never brings disks into contact (one disk alone, the kinematic sample) is hashed
/// this many steps in, and [`STEPS_AFTER_CONTACT`] on.
const MAX_STEPS_TO_CONTACT: u64 = 100_000;

/// The folders whose TOML files are shipped scenes (a file there that is not a scene, a
/// protocol or campaign, is skipped by [`is_scene`]).
const SCENE_FOLDERS: &[&str] = &["scenes", "campaigns", "study", "tests/data"];
/// The protocol the rigs without the engine run.
const RIG_PROTOCOL: &str = "tests/data/short-protocol.toml";
/// The campaign run whole.
const CAMPAIGN: &str = "tests/data/campaign-small/campaign.toml";
/// The committed hashes.
const GOLDEN: &str = "tests/golden/hashes.toml";

/// One hashed trajectory: what it covers, and its hash.
#[derive(Debug, Clone, PartialEq)]
struct Golden {
    /// How many engine steps the hash covers (0 where it is a log's).
    steps: u64,
    /// SHA-256 of the state or of the logs' messages, hex.
    sha256: String,
}

fn hex(digest: &[u8]) -> String {
    digest.iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// Every TOML file under the scene folders, relative to the workspace, sorted; a campaign's
/// output folder (one with a manifest.json, as campaigns/paper-mu0.1/state) holds no shipped
/// input and is not walked.
fn toml_files() -> Vec<String> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<String>) {
        if dir.join("manifest.json").is_file() {
            return;
        }
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, root, out);
            } else if path.extension().is_some_and(|e| e == "toml") {
                out.push(
                    path.strip_prefix(root)
                        .unwrap()
                        .to_string_lossy()
                        .into_owned(),
                );
            }
        }
    }
    let root = workspace("");
    let mut out = Vec::new();
    for folder in SCENE_FOLDERS {
        walk(&root.join(folder), &root, &mut out);
    }
    out.sort();
    out
}

/// Whether a TOML file is a scene or a simulated rig's file (a `[cell]` or a `[rig]` table).
fn is_scene(relative: &str) -> bool {
    let text = std::fs::read_to_string(workspace(relative)).unwrap();
    let table: toml::Table = match text.parse() {
        Ok(t) => t,
        Err(_) => return false,
    };
    table.contains_key("cell") || table.contains_key("rig")
}

/// The engine state's bits: time, and every disk's position, velocity and spin.
fn state_hash(world: &World) -> String {
    let p = &world.state().particles;
    let mut h = Sha256::new();
    h.update(world.time().to_le_bytes());
    for column in [&p.x, &p.y, &p.vx, &p.vy, &p.omega] {
        h.update((column.len() as u64).to_le_bytes());
        for v in column.iter() {
            h.update(v.to_le_bytes());
        }
    }
    hex(&h.finalize())
}

/// A scene's trajectory: built, stepped to its first contacts and [`STEPS_AFTER_CONTACT`] on.
fn scene_golden(relative: &str) -> Golden {
    let SimulatedCell::Scene { scene, .. } = cell::load(&workspace(relative)).unwrap() else {
        panic!("{relative}: not a scene with a pack");
    };
    let mut world = World::new(&scene).unwrap();
    let mut steps = 0;
    while world.observe().contacts == 0 && steps < MAX_STEPS_TO_CONTACT {
        world.run_steps(CONTACT_PROBE_STEPS).unwrap();
        steps += CONTACT_PROBE_STEPS;
    }
    world.run_steps(STEPS_AFTER_CONTACT).unwrap();
    steps += STEPS_AFTER_CONTACT;
    Golden {
        steps,
        sha256: state_hash(&world),
    }
}

/// Each message of the logs, in order: its topic and payload (the payload carries the rig's
/// time; MCAP's log times and the `run` record carry the wall clock's, and are left out).
fn logs_hash(logs: &[PathBuf]) -> String {
    let mut h = Sha256::new();
    for path in logs {
        let log = read_log(path).unwrap();
        assert!(
            log.truncated.is_none(),
            "{}: {:?}",
            path.display(),
            log.truncated
        );
        h.update((log.messages.len() as u64).to_le_bytes());
        for m in &log.messages {
            h.update((m.topic.len() as u64).to_le_bytes());
            h.update(m.topic.as_bytes());
            h.update((m.data.len() as u64).to_le_bytes());
            h.update(&m.data);
        }
    }
    hex(&h.finalize())
}

/// A rig without the engine (kinematic, analytic) running the short protocol.
fn rig_golden(relative: &str) -> Golden {
    let dir = scratch(&format!("golden-{}", relative.replace('/', "_")));
    let out = dir.join("run.mcap");
    let run = run_protocol(&workspace(relative), &workspace(RIG_PROTOCOL), &out);
    assert!(
        run.status.success(),
        "{relative}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let golden = Golden {
        steps: 0,
        sha256: logs_hash(&[out]),
    };
    let _ = std::fs::remove_dir_all(&dir);
    golden
}

/// The small campaign run whole on one job: every training and measurement log, in task order.
fn campaign_golden() -> Golden {
    let dir = scratch("golden-campaign");
    let c = Campaign::load(&workspace(CAMPAIGN)).unwrap();
    let out = Layout::new(&dir.join("out"));
    shearcell_campaign::schedule::run_all(&c, &out, 1, &|_| ()).unwrap();
    let mut logs: Vec<PathBuf> = c.trajectories.iter().map(|t| out.training_log(t)).collect();
    logs.extend(c.measurements.iter().map(|m| out.run_log(m)));
    let golden = Golden {
        steps: 0,
        sha256: logs_hash(&logs),
    };
    let _ = std::fs::remove_dir_all(&dir);
    golden
}

/// Every golden value, computed now: `scene <file>`, `rig <file>` and `campaign <file>`.
fn compute() -> BTreeMap<String, Golden> {
    let mut all = BTreeMap::new();
    for file in toml_files().into_iter().filter(|f| is_scene(f)) {
        let golden = match cell::load(&workspace(&file)).unwrap() {
            SimulatedCell::Scene {
                fidelity: shearcell_daq::simulated::Fidelity::Dem,
                ..
            } => scene_golden(&file),
            // The analytic and kinematic rigs: their models' runs (the analytic rig's pack has
            // no gravity and no walls, so the engine would never bring it into contact).
            SimulatedCell::Scene { .. } | SimulatedCell::Kinematic => rig_golden(&file),
        };
        let kind = if golden.steps == 0 { "rig" } else { "scene" };
        all.insert(format!("{kind} {file}"), golden);
    }
    all.insert(format!("campaign {CAMPAIGN}"), campaign_golden());
    all
}

fn parse_golden(text: &str) -> BTreeMap<String, Golden> {
    let table: toml::Table = text.parse().unwrap();
    table
        .iter()
        .filter_map(|(key, value)| {
            let v = value.as_table()?;
            Some((
                key.clone(),
                Golden {
                    steps: v.get("steps")?.as_integer()? as u64,
                    sha256: v.get("sha256")?.as_str()?.to_string(),
                },
            ))
        })
        .collect()
}

fn write_golden(all: &BTreeMap<String, Golden>) -> String {
    let mut s = String::from(
        "# Golden trajectory hashes (tests/golden.rs): every shipped scene stepped to its first\n\
         # contacts and 4000 steps on (`steps` in all), the rigs without the engine on the short\n\
         # protocol, the small campaign whole. A deliberate change of results is blessed with\n\
         # `SHEARCELL_BLESS=1 cargo test --test golden`; its commit says why.\n",
    );
    for (key, g) in all {
        let _ = write!(
            s,
            "\n[{key:?}]\nsteps = {}\nsha256 = {:?}\n",
            g.steps, g.sha256
        );
    }
    s
}

#[test]
fn every_shipped_trajectory_is_the_blessed_one_bit_for_bit() {
    let path = workspace(GOLDEN);
    let now = compute();
    if std::env::var_os("SHEARCELL_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, write_golden(&now)).unwrap();
        eprintln!("blessed {} trajectories into {GOLDEN}", now.len());
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{GOLDEN}: {e}; bless it with SHEARCELL_BLESS=1"));
    let blessed = parse_golden(&text);
    let kernel = shearcell_sim::contact::ContactKernel::fastest();
    let mut report = Vec::new();
    for (key, g) in &now {
        match blessed.get(key) {
            None => report.push(format!("{key}: new, not blessed")),
            Some(b) if b != g => report.push(format!(
                "{key}: {} steps, sha256 {} (blessed: {} steps, {})",
                g.steps, g.sha256, b.steps, b.sha256
            )),
            Some(_) => {}
        }
    }
    for key in blessed.keys().filter(|k| !now.contains_key(*k)) {
        report.push(format!("{key}: blessed but no longer shipped"));
    }
    assert!(
        report.is_empty(),
        "results changed (contact kernel {kernel:?} on this CPU):\n  {}\n\
         If the change is deliberate, bless it: SHEARCELL_BLESS=1 cargo test --test golden",
        report.join("\n  ")
    );
    assert!(now.len() >= 12, "only {} trajectories hashed", now.len());
}
