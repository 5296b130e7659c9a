//! The library's layers (docs/architecture.md): the top-level modules of `src/` form a
//! stack, and a module may use only those below it. Read from the source itself: every
//! `crate::<module>` path outside comments is an edge. A circle between two modules, or an
//! edge that points up the stack, fails here with the files that make it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The stack, bottom first (docs/architecture.md). `cli/` and `main.rs` are the binary,
/// above everything; `hil-sim/` is another binary.
const LAYERS: &[&str] = &[
    "model",
    "sense",
    "actuation",
    "wire",
    "control",
    "backend",
    "log",
    "config",
    "runtime",
    "experiment",
];

/// `from -> to -> files` of every use of one top-level module by another.
type Edges = BTreeMap<String, BTreeMap<String, BTreeSet<String>>>;

/// Removes `//` comments (doc comments included) and string literals, so that a path named
/// in prose or a message is not an edge.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = '\0';
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            if !in_str && c == '/' && chars.peek() == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                out.push(c);
            }
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// The top-level modules named by `crate::x` and `crate::{x, y::z}` in `code`.
fn used_modules(code: &str) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name = ident(item.trim());
                if !name.is_empty() {
                    used.insert(name);
                }
            }
        } else {
            used.insert(ident(rest));
        }
    }
    used
}

/// Every edge between the library's top-level modules, read from `src/`.
fn library_edges(src: &Path) -> Edges {
    let mut edges = Edges::new();
    for top in LAYERS {
        let dir = src.join(top);
        let mut files = if dir.is_dir() {
            crate::common::rust_files(&dir)
        } else {
            Vec::new()
        };
        let single = src.join(format!("{top}.rs"));
        if single.is_file() {
            files.push(single);
        }
        assert!(!files.is_empty(), "no module src/{top}: update LAYERS");
        for file in files {
            let code = code_only(&std::fs::read_to_string(&file).unwrap());
            for used in used_modules(&code) {
                if used != *top && LAYERS.contains(&used.as_str()) {
                    edges
                        .entry((*top).to_owned())
                        .or_default()
                        .entry(used)
                        .or_default()
                        .insert(file.strip_prefix(src).unwrap().display().to_string());
                }
            }
        }
    }
    edges
}

/// Every edge that does not point down `layers`, described.
fn upward(edges: &Edges, layers: &[&str]) -> Vec<String> {
    let rank = |m: &str| layers.iter().position(|l| *l == m);
    let mut bad = Vec::new();
    for (from, tos) in edges {
        for (to, files) in tos {
            if rank(to) >= rank(from) {
                bad.push(format!(
                    "{from} uses {to}, which is not below it: {}",
                    files.iter().cloned().collect::<Vec<_>>().join(", ")
                ));
            }
        }
    }
    bad
}

/// A circle in the graph, if any (depth-first search), as the modules on it.
fn circle(edges: &Edges) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        edges: &Edges,
        done: &mut BTreeSet<String>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == node) {
            let mut c = path[i..].to_vec();
            c.push(node.to_owned());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_owned());
        for next in edges.get(node).into_iter().flat_map(|t| t.keys()) {
            if let Some(c) = visit(next, edges, done, path) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_owned());
        None
    }
    let mut done = BTreeSet::new();
    edges
        .keys()
        .find_map(|n| visit(n, edges, &mut done, &mut Vec::new()))
}

#[test]
fn every_module_uses_only_modules_below_it() {
    let edges = library_edges(&crate::common::repo("src"));
    assert!(
        edges.values().map(BTreeMap::len).sum::<usize>() >= 10,
        "too few edges read ({edges:?}): the reader is broken"
    );
    let bad = upward(&edges, LAYERS);
    assert!(bad.is_empty(), "layering broken:\n{}", bad.join("\n"));
    assert_eq!(circle(&edges), None);
}

/// The checks above can fail: a use of `config` from `backend` (a circle with
/// `config -> backend`) is found by both.
#[test]
fn negative_control_a_circle_is_found() {
    let mut edges = library_edges(&crate::common::repo("src"));
    let code = code_only(
        "use crate::config::Config; // crate::log in a comment\nlet s = \"crate::runtime\";\n",
    );
    assert_eq!(
        used_modules(&code),
        BTreeSet::from(["config".to_owned()]),
        "comments and strings are not edges"
    );
    edges
        .entry("backend".into())
        .or_default()
        .entry("config".into())
        .or_default()
        .insert("backend/injected.rs".into());
    let bad = upward(&edges, LAYERS);
    assert!(
        bad.iter()
            .any(|b| b.starts_with("backend uses config") && b.contains("injected.rs")),
        "{bad:?}"
    );
    let c = circle(&edges).expect("the injected circle");
    assert!(
        c.contains(&"backend".to_owned()) && c.contains(&"config".to_owned()),
        "{c:?}"
    );
    assert_eq!(
        used_modules("crate::{model::Cone, sense, log::topics}"),
        BTreeSet::from(["model".into(), "sense".into(), "log".into()])
    );
}
