//! The workspace's structure: no import cycles between the modules of a crate, and the crate
//! graph in docs/architecture.md is the one `cargo metadata` reports.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every crate's `src` folder in the workspace.
fn crate_sources() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for group in ["runtime", "processes"] {
        for e in std::fs::read_dir(root().join(group)).unwrap() {
            let src = e.unwrap().path().join("src");
            if src.is_dir() {
                out.push(src);
            }
        }
    }
    for single in ["rt-config", "shm-schemas", "tests"] {
        out.push(root().join(single).join("src"));
    }
    out.sort();
    out
}

/// The first path segments after `crate::` in `code` (comments left out): `crate::a::b` and
/// `crate::{a::x, b}` name `a` (and `b`).
fn crate_references(code: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for line in code.lines() {
        let line = line.trim_start();
        if line.starts_with("//") {
            continue;
        }
        let line = line.split(" //").next().unwrap_or("");
        let mut rest = line;
        while let Some(at) = rest.find("crate::") {
            let after = &rest[at + "crate::".len()..];
            if let Some(inner) = after.strip_prefix('{') {
                // Top-level names of the group, up to its closing brace.
                let (mut depth, mut start) = (0, 0);
                for (i, c) in inner.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => {
                            add(&mut names, &inner[start..i]);
                            break;
                        }
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            add(&mut names, &inner[start..i]);
                            start = i + 1;
                        }
                        _ => {}
                    }
                }
            } else {
                add(&mut names, after);
            }
            rest = after;
        }
    }
    names
}

fn add(names: &mut BTreeSet<String>, path: &str) {
    let first: String = path.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
    if !first.is_empty() {
        names.insert(first);
    }
}

/// A cycle in `graph` (module -> modules it uses), if any, as the modules along it.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let from = path.iter().position(|p| p == m).unwrap();
                    let mut cycle = path[from..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, graph, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0
            && let Some(c) = visit(n, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_crate_has_an_import_cycle_between_its_modules() {
    let mut cycles = Vec::new();
    let mut modules_seen = 0;
    for src in crate_sources() {
        let mut graph = BTreeMap::new();
        let files: Vec<PathBuf> = std::fs::read_dir(&src)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "rs"))
            .collect();
        let modules: BTreeSet<String> =
            files.iter().map(|f| f.file_stem().unwrap().to_string_lossy().into_owned()).collect();
        for f in &files {
            let name = f.file_stem().unwrap().to_string_lossy().into_owned();
            if name == "lib" || name == "main" {
                continue;
            }
            let uses: BTreeSet<String> = crate_references(&std::fs::read_to_string(f).unwrap())
                .into_iter()
                .filter(|m| modules.contains(m) && *m != name)
                .collect();
            graph.insert(name, uses);
            modules_seen += 1;
        }
        if let Some(c) = find_cycle(&graph) {
            cycles.push(format!("{}: {}", src.parent().unwrap().display(), c.join(" -> ")));
        }
    }
    assert!(modules_seen > 100, "only {modules_seen} modules found: is the layout still flat?");
    assert!(cycles.is_empty(), "import cycles between modules:\n{}", cycles.join("\n"));
}

#[test]
fn the_cycle_finder_finds_a_cycle_and_references_are_read_from_groups() {
    let refs = crate_references("use crate::{a::X, b};\n// crate::c in a comment\nlet x = crate::d::f();\n");
    assert_eq!(refs, ["a", "b", "d"].map(String::from).into_iter().collect());
    let graph: BTreeMap<String, BTreeSet<String>> = [("a", "b"), ("b", "c"), ("c", "a")]
        .into_iter()
        .map(|(k, v)| (k.to_string(), [v.to_string()].into_iter().collect()))
        .collect();
    assert_eq!(find_cycle(&graph).unwrap(), ["a", "b", "c", "a"]);
    let mut acyclic = graph.clone();
    acyclic.get_mut("c").unwrap().clear();
    assert_eq!(find_cycle(&acyclic), None);
}

/// The workspace's crates and, for each, the workspace crates it depends on (normal
/// dependencies), from `cargo metadata`.
fn crate_graph() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = std::process::Command::new(cargo)
        .args(["metadata", "--no-deps", "--format-version", "1", "--offline"])
        .current_dir(root())
        .output()
        .expect("cargo metadata");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let packages = m["packages"].as_array().unwrap();
    let names: BTreeSet<String> = packages.iter().map(|p| p["name"].as_str().unwrap().to_string()).collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null() && names.contains(d["name"].as_str().unwrap()))
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

/// The crate graph as docs/architecture.md shows it: one line per crate.
fn graph_text(g: &BTreeMap<String, BTreeSet<String>>) -> String {
    g.iter()
        .map(|(k, v)| {
            let deps: Vec<&str> = v.iter().map(String::as_str).collect();
            format!("{k} -> {}\n", if deps.is_empty() { "(none)".into() } else { deps.join(", ") })
        })
        .collect()
}

/// Every crate `name` depends on, directly or not.
fn reaches(g: &BTreeMap<String, BTreeSet<String>>, name: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![name.to_string()];
    while let Some(n) = todo.pop() {
        for d in g.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn the_crate_graph_in_the_architecture_doc_is_the_real_one() {
    let g = crate_graph();
    let want = graph_text(&g);
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let block = doc
        .split_once("```text crate-graph\n")
        .and_then(|(_, rest)| rest.split_once("```"))
        .map(|(b, _)| b.to_string())
        .expect("docs/architecture.md has a ```text crate-graph block");
    assert_eq!(block, want, "docs/architecture.md's crate graph is stale; it should read:\n{want}");
}

#[test]
fn configuration_sits_below_the_domain_crates() {
    let g = crate_graph();
    // The configuration is plain data: it builds no domain type.
    let below = reaches(&g, "rt-config");
    assert!(below.is_subset(&BTreeSet::new()), "rt-config depends on {below:?}");
    // The bus builds no vision pipeline.
    for bus in ["ethercat", "realtime", "cia402"] {
        let r = reaches(&g, bus);
        for domain in ["vision", "vision-gpu", "servo", "scene", "calib"] {
            assert!(!r.contains(domain), "{bus} depends on {domain} (through {r:?})");
        }
    }
}
