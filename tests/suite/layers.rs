//! Layers point one way: every `crate::` path in `src/` (the binary aside, which is the
//! top) is read, each file mapped to its top-level module, and the test fails on an
//! import against the documented order of DEVELOPERS.md ("Layers"), on an unlisted top
//! module, and on any cycle between top-level modules or between the files of
//! `src/diagnose/` (whose effects, model and refits once imported each other in a circle).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The library's top-level modules, lowest layer first; a module may import only from a
/// strictly lower layer (peers in one layer do not import each other). Keep in step with
/// DEVELOPERS.md.
const LAYERS: &[&[&str]] = &[
    &["error", "stats", "quadrature"],
    &["sizes"],
    &["pbm"],
    &["io"],
    &["plot"],
    &["fit", "dem"],
    &["blend", "ucm", "demcal"],
    &["synth"],
    &["diagnose"],
];

/// A dependency `from -> to` and the file that makes it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Edge {
    from: String,
    to: String,
    file: String,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without its comment lines (docs and `//` comments: an intra-doc
/// link is no dependency).
fn code(text: &str) -> String {
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The first path segments after every `prefix` (e.g. `crate::`) that starts a path:
/// `crate::fit::data` gives `fit`, `use crate::{fit::x, pbm}` gives `fit` and `pbm`.
fn segments_after(code: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(at) = code[from..].find(prefix) {
        let start = from + at;
        from = start + prefix.len();
        let before = code[..start].chars().next_back();
        if before.is_some_and(|c| is_ident(c) || c == ':') {
            continue;
        }
        let rest = &code[from..];
        if let Some(group) = rest.strip_prefix('{') {
            // A group: the leading segment of every item at depth 0.
            let mut depth = 0;
            let mut item = String::new();
            let mut items = Vec::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => items.push(std::mem::take(&mut item)),
                    _ if depth == 0 => item.push(c),
                    _ => {}
                }
            }
            items.push(item);
            for i in items {
                let head: String = i.trim().chars().take_while(|&c| is_ident(c)).collect();
                if !head.is_empty() {
                    out.push(head);
                }
            }
        } else {
            let head: String = rest.chars().take_while(|&c| is_ident(c)).collect();
            if !head.is_empty() {
                out.push(head);
            }
        }
    }
    out
}

/// The top-level module of a file under `src/` (`src/fit/lsq.rs` and `src/fit.rs` are
/// both `fit`); `None` for the crate root and the binary.
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (name != "lib" && name != "main" && name != "bin").then_some(name)
}

/// Every import between top-level modules of the library in `src`.
fn module_edges(src: &Path) -> Vec<Edge> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut edges = BTreeSet::new();
    for file in &files {
        let Some(from) = top_module(src, file) else {
            continue;
        };
        let text = code(&std::fs::read_to_string(file).unwrap());
        for to in segments_after(&text, "crate::") {
            if to != from {
                edges.insert(Edge {
                    from: from.clone(),
                    to,
                    file: file.display().to_string(),
                });
            }
        }
    }
    edges.into_iter().collect()
}

/// Imports between the files of one module directory `dir` (its `mod.rs` is `mod`):
/// `crate::<module>::x`, `super::x` and, in `mod.rs`, a path starting with a child's name.
fn file_edges(dir: &Path, module: &str) -> Vec<Edge> {
    let mut files = Vec::new();
    rust_files(dir, &mut files);
    let stem = |f: &Path| f.file_stem().unwrap().to_str().unwrap().to_string();
    let children: BTreeSet<String> = files
        .iter()
        .map(|f| stem(f))
        .filter(|s| s != "mod")
        .collect();
    let node = |segment: &str| {
        if children.contains(segment) {
            segment.to_string()
        } else {
            "mod".to_string()
        }
    };
    let mut edges = BTreeSet::new();
    for file in &files {
        let from = stem(file);
        let text = code(&std::fs::read_to_string(file).unwrap());
        let mut targets: Vec<String> = segments_after(&text, &format!("crate::{module}::"))
            .iter()
            .map(|s| node(s))
            .collect();
        if from != "mod" {
            targets.extend(segments_after(&text, "super::").iter().map(|s| node(s)));
        } else {
            for child in &children {
                if !segments_after(&text, &format!("{child}::")).is_empty() {
                    targets.push(child.clone());
                }
            }
        }
        for to in targets {
            if to != from {
                edges.insert(Edge {
                    from: from.clone(),
                    to,
                    file: file.display().to_string(),
                });
            }
        }
    }
    edges.into_iter().collect()
}

/// A cycle of the directed graph `edges` (its nodes in order, the first repeated last),
/// if there is one.
fn find_cycle(edges: &[(String, String)]) -> Option<Vec<String>> {
    let mut next: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for (a, b) in edges {
        next.entry(a).or_default().push(b);
    }
    // 0 unvisited, 1 on the current path, 2 done.
    fn visit<'a>(
        node: &'a str,
        next: &BTreeMap<&'a str, Vec<&'a str>>,
        state: &mut BTreeMap<&'a str, u8>,
        path: &mut Vec<&'a str>,
    ) -> Option<Vec<String>> {
        state.insert(node, 1);
        path.push(node);
        for &n in next.get(node).into_iter().flatten() {
            match state.get(n).copied().unwrap_or(0) {
                1 => {
                    let at = path.iter().position(|&p| p == n).unwrap();
                    let mut cycle: Vec<String> = path[at..].iter().map(|s| s.to_string()).collect();
                    cycle.push(n.to_string());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(n, next, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(node, 2);
        None
    }
    let mut state = BTreeMap::new();
    let nodes: Vec<&str> = next.keys().copied().collect();
    for n in nodes {
        if state.get(n).copied().unwrap_or(0) == 0 {
            let mut path = Vec::new();
            if let Some(c) = visit(n, &next, &mut state, &mut path) {
                return Some(c);
            }
        }
    }
    None
}

/// The layer of a top-level module in [`LAYERS`].
fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// Every edge against the order: to the same or a higher layer, or from or to a module
/// the order does not list.
fn violations(edges: &[Edge]) -> Vec<String> {
    edges
        .iter()
        .filter_map(|e| match (layer(&e.from), layer(&e.to)) {
            (Some(a), Some(b)) if b < a => None,
            (Some(_), Some(_)) => Some(format!(
                "{} imports {} ({}): not a lower layer",
                e.from, e.to, e.file
            )),
            _ => Some(format!(
                "{} -> {} ({}): a module missing from the documented layers",
                e.from, e.to, e.file
            )),
        })
        .collect()
}

fn pairs(edges: &[Edge]) -> Vec<(String, String)> {
    edges
        .iter()
        .map(|e| (e.from.clone(), e.to.clone()))
        .collect()
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn top_level_modules_import_only_from_lower_layers() {
    let edges = module_edges(&src());
    // The reader sees the imports (a parser that finds nothing would pass anything).
    for (a, b) in [
        ("diagnose", "fit"),
        ("fit", "pbm"),
        ("synth", "io"),
        ("pbm", "sizes"),
    ] {
        assert!(
            edges.iter().any(|e| e.from == a && e.to == b),
            "{a} -> {b} not found in {edges:?}"
        );
    }
    let bad = violations(&edges);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert_eq!(find_cycle(&pairs(&edges)), None);
}

#[test]
fn the_files_of_diagnose_import_each_other_without_a_cycle() {
    let edges = file_edges(&src().join("diagnose"), "diagnose");
    for (a, b) in [("model", "effect"), ("select", "model"), ("mod", "select")] {
        assert!(
            edges.iter().any(|e| e.from == a && e.to == b),
            "{a} -> {b} not found in {edges:?}"
        );
    }
    if let Some(cycle) = find_cycle(&pairs(&edges)) {
        panic!("diagnose/: {}\n{edges:#?}", cycle.join(" -> "));
    }
    // The effects are the leaf: nothing of the diagnosis but the signatures below them.
    let leaf: Vec<&Edge> = edges
        .iter()
        .filter(|e| e.from == "effect" && e.to != "signature")
        .collect();
    assert!(leaf.is_empty(), "{leaf:?}");
}

mod checker {
    use super::*;

    fn edge(from: &str, to: &str) -> Edge {
        Edge {
            from: from.into(),
            to: to.into(),
            file: "made up".into(),
        }
    }

    #[test]
    fn a_hand_made_cycle_is_found_and_a_chain_is_not() {
        let circle: Vec<(String, String)> = [
            ("effects", "select"),
            ("select", "model"),
            ("model", "effects"),
            ("mod", "effects"),
        ]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
        let cycle = find_cycle(&circle).expect("the circle is a cycle");
        assert_eq!(cycle.first(), cycle.last());
        assert_eq!(cycle.len(), 4, "{cycle:?}");
        let chain: Vec<(String, String)> = circle[..2].to_vec();
        assert_eq!(find_cycle(&chain), None);
        assert!(find_cycle(&[("a".into(), "a".into())]).is_some());
    }

    #[test]
    fn an_upward_peer_or_unlisted_import_is_a_violation() {
        assert!(violations(&[edge("diagnose", "fit")]).is_empty());
        assert_eq!(violations(&[edge("fit", "synth")]).len(), 1);
        assert_eq!(violations(&[edge("fit", "dem")]).len(), 1);
        assert_eq!(violations(&[edge("newmodule", "pbm")]).len(), 1);
    }

    #[test]
    fn paths_are_read_from_code_not_from_comments_or_longer_names() {
        let text = code(
            "//! see [`crate::synth`]\nuse crate::fit::data::FitData;\nuse crate::{pbm::x, sizes};\n\
             let a = crate::io::f(); let b = mycrate::blend::g();",
        );
        assert_eq!(
            segments_after(&text, "crate::"),
            ["fit", "pbm", "sizes", "io"]
        );
    }
}
