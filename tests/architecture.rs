//! docs/architecture.md is checked against the code: its table of which crate depends on which
//! against `cargo metadata`, its forbidden dependencies against `cargo tree`, and the engine's
//! modules for import cycles. A change of the crate graph must change the page with it.
#![expect(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `cargo` with `args` in the workspace root; its standard output.
fn cargo(args: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let out = Command::new(cargo)
        .args(args)
        .current_dir(root())
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The page's table: crate → the crates of ours it depends on.
fn documented_dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let page = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let (_, rest) = page
        .split_once("<!-- crate-dependencies:begin -->")
        .expect("the page's dependency block");
    let (block, _) = rest.split_once("<!-- crate-dependencies:end -->").unwrap();
    block
        .lines()
        .filter_map(|line| line.split_once(':'))
        .map(|(name, deps)| {
            (
                name.trim().to_string(),
                deps.split_whitespace().map(str::to_string).collect(),
            )
        })
        .collect()
}

#[test]
fn the_pages_crate_table_is_the_workspaces() {
    let metadata: serde_json::Value =
        serde_json::from_str(&cargo(&["metadata", "--format-version", "1", "--no-deps"])).unwrap();
    let mut actual = BTreeMap::new();
    for package in metadata["packages"].as_array().unwrap() {
        let name = package["name"].as_str().unwrap().to_string();
        let ours: BTreeSet<String> = package["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap().to_string())
            .filter(|d| d.starts_with("shearcell"))
            .collect();
        actual.insert(name, ours);
    }
    assert_eq!(
        documented_dependencies(),
        actual,
        "docs/architecture.md's crate table differs from the workspace's Cargo.toml files"
    );
}

/// The crates `package` pulls in when built alone (normal dependencies, features resolved).
fn tree(package: &str) -> BTreeSet<String> {
    cargo(&["tree", "-p", package, "-e", "normal", "--prefix", "none"])
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn readers_of_logs_compile_neither_the_engine_nor_tokio_and_replay_no_plotting() {
    let (analysis, replay) = (tree("shearcell-analysis"), tree("shearcell-replay"));
    for (package, crates) in [
        ("shearcell-analysis", &analysis),
        ("shearcell-replay", &replay),
    ] {
        for forbidden in ["shearcell-sim", "tokio"] {
            assert!(
                !crates.contains(forbidden),
                "{package} pulls in {forbidden}"
            );
        }
    }
    assert!(!replay.contains("plotters"), "replay pulls in plotters");
    let format = tree("shearcell-format");
    let ours: Vec<&String> = format
        .iter()
        .filter(|c| c.starts_with("shearcell") && *c != "shearcell-format")
        .collect();
    assert!(ours.is_empty(), "the format crate depends on {ours:?}");
}

/// The engine's modules (`a::b` for `sim/src/a/b.rs` or `sim/src/a/b/mod.rs`; "" for lib.rs)
/// and each one's source, without comments and without its `mod tests`.
fn modules(src: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(src).unwrap().with_extension("");
            let mut name: Vec<String> = relative
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if name.last().is_some_and(|n| n == "mod" || n == "lib") {
                name.pop();
            }
            let text = std::fs::read_to_string(&path).unwrap();
            out.insert(name.join("::"), code_outside_tests(&text));
        }
    }
    out
}

/// `text` without `//` comments and from its `#[cfg(test)] mod tests` on.
fn code_outside_tests(text: &str) -> String {
    let code: String = text
        .lines()
        .map(|l| l.find("//").map_or(l, |at| &l[..at]))
        .collect::<Vec<_>>()
        .join("\n");
    let mut end = code.len();
    let mut from = 0;
    while let Some(at) = code[from..].find("#[cfg(test)]") {
        let after = code[from + at + "#[cfg(test)]".len()..].trim_start();
        if after.starts_with("mod tests") {
            end = from + at;
            break;
        }
        from += at + 1;
    }
    code[..end].to_string()
}

/// The paths after `crate::` and `super::` in `code`: each as `(is_super, path)`; a group
/// `crate::{a, b::c}` gives each of its paths.
fn referenced_paths(code: &str) -> Vec<(bool, String)> {
    let is_path_char = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':';
    let mut out = Vec::new();
    for (prefix, is_super) in [("crate::", false), ("super::", true)] {
        let mut from = 0;
        while let Some(at) = code[from..].find(prefix) {
            let start = from + at + prefix.len();
            from = start;
            let before = code[..start - prefix.len()].chars().next_back();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let path: String = code[start..]
                .chars()
                .take_while(|&c| is_path_char(c))
                .collect();
            let rest = &code[start + path.len()..];
            if path.is_empty() && rest.starts_with('{') {
                let group_end = rest.find('}').unwrap_or(rest.len());
                for item in rest[1..group_end].split([',', '{']) {
                    let item: String = item
                        .trim()
                        .chars()
                        .take_while(|&c| is_path_char(c))
                        .collect();
                    let item = item.trim_end_matches(':');
                    if !item.is_empty() {
                        out.push((is_super, item.to_string()));
                    }
                }
            } else if !path.is_empty() {
                out.push((is_super, path.trim_end_matches(':').to_string()));
            }
        }
    }
    out
}

/// The module of `names` that `path` names: its longest prefix that is a module.
fn resolve<'a>(names: &'a BTreeSet<String>, path: &str) -> Option<&'a String> {
    let parts: Vec<&str> = path.split("::").collect();
    (1..=parts.len())
        .rev()
        .find_map(|k| names.get(&parts[..k].join("::")))
}

/// A cycle in `graph`, if any, as the modules along it.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let from = path.iter().position(|p| p == next).unwrap();
                    let mut cycle = path[from..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(next, graph, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(node, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// The engine's import graph, module to module and top-level module to top-level module.
fn engine_graphs() -> [BTreeMap<String, BTreeSet<String>>; 2] {
    let modules = modules(&root().join("sim/src"));
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    let mut by_module: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut by_top: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, code) in &modules {
        let parent = module.rsplit_once("::").map_or("", |(p, _)| p);
        for (is_super, path) in referenced_paths(code) {
            let full = match (is_super, parent) {
                (false, _) | (true, "") => path,
                (true, parent) => format!("{parent}::{path}"),
            };
            let Some(target) = resolve(&names, &full) else {
                continue;
            };
            let is_ancestor = module.starts_with(&format!("{target}::"));
            if target == module || target.is_empty() || is_ancestor {
                continue;
            }
            by_module
                .entry(module.clone())
                .or_default()
                .insert(target.clone());
            let top = |m: &str| m.split("::").next().unwrap_or("").to_string();
            let (a, b) = (top(module), top(target));
            if a != b && !a.is_empty() {
                by_top.entry(a).or_default().insert(b);
            }
        }
    }
    [by_module, by_top]
}

#[test]
fn the_engine_has_no_import_cycle() {
    let [by_module, by_top] = engine_graphs();
    // The scan sees the imports it should: the scene's build reads the effects' plan.
    assert!(
        by_module["scene::build"].contains("effects"),
        "the import scan missed scene::build → effects: {:?}",
        by_module.get("scene::build")
    );
    assert_eq!(
        find_cycle(&by_module),
        None,
        "sim's modules import in a cycle"
    );
    assert_eq!(
        find_cycle(&by_top),
        None,
        "sim's top-level modules import in a cycle"
    );
}

#[test]
fn the_cycle_finder_finds_a_planted_cycle() {
    let graph: BTreeMap<String, BTreeSet<String>> = [("a", "b"), ("b", "c"), ("c", "a")]
        .iter()
        .map(|(x, y)| (x.to_string(), BTreeSet::from([y.to_string()])))
        .collect();
    assert_eq!(
        find_cycle(&graph),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
    let paths = referenced_paths("use crate::{effects::Plan, state};\nlet x = super::spec::X;");
    assert!(paths.contains(&(false, "effects::Plan".to_string())));
    assert!(paths.contains(&(false, "state".to_string())));
    assert!(paths.contains(&(true, "spec::X".to_string())));
}
