//! The crate's layers, checked on its source: model < msgs < record < node | cli.
//!
//! A module may use the layers below it and never one above; `cli` may use `node` (the replay
//! republisher publishes with the node's publishers), `node` never uses `cli`. Inside the model,
//! the physical parts form no import circle (each part's module can be read on its own terms).

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Each layer and the layers it may use.
const ALLOWED: &[(&str, &[&str])] = &[
    ("model", &[]),
    ("msgs", &["model"]),
    ("record", &["model", "msgs"]),
    ("node", &["model", "msgs", "record"]),
    ("cli", &["model", "msgs", "record", "node"]),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The source without `//` comments (doc links name other layers legitimately).
fn code(path: &Path) -> String {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first path segment after every `<prefix>` in `text`; for a group
/// (`<prefix>{a::X, b::{Y, Z}}`) the first segment of each member.
fn names_after<'a>(text: &'a str, prefix: &str) -> Vec<&'a str> {
    let ident = |s: &'a str| {
        let s = s.trim_start();
        let end = s
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(s.len());
        &s[..end]
    };
    let mut names = Vec::new();
    for (i, _) in text.match_indices(prefix) {
        let rest = &text[i + prefix.len()..];
        let Some(group) = rest.strip_prefix('{') else {
            names.push(ident(rest));
            continue;
        };
        // Members at depth 0 of the group.
        let (mut depth, mut start) = (0, 0);
        for (j, c) in group.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    names.push(ident(&group[start..j]));
                    break;
                }
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    names.push(ident(&group[start..j]));
                    start = j + 1;
                }
                _ => {}
            }
        }
    }
    names.retain(|n| !n.is_empty());
    names
}

fn layer_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

#[test]
fn no_layer_uses_a_layer_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let allowed: BTreeMap<&str, &[&str]> = ALLOWED.iter().copied().collect();
    let layers: BTreeSet<&str> = allowed.keys().copied().collect();
    let mut violations = BTreeSet::new();
    for file in &files {
        let layer = layer_of(&src, file);
        let Some(ok) = allowed.get(layer.as_str()) else {
            continue; // lib.rs, main.rs: the crate root uses everything
        };
        for used in names_after(&code(file), "crate::") {
            if used != layer && layers.contains(used) && !ok.contains(&used) {
                violations.insert(format!("{} uses crate::{used}", file.display()));
            }
        }
    }
    let list: Vec<_> = violations.into_iter().collect();
    assert!(list.is_empty(), "upward imports:\n{}", list.join("\n"));
}

#[test]
fn the_model_modules_form_no_import_circle() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/model");
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    let module = |f: &Path| f.file_stem().unwrap().to_string_lossy().into_owned();
    let modules: BTreeSet<String> = files.iter().map(|f| module(f)).collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let me = module(file);
        if me == "mod" {
            continue; // the parent declares and re-exports its children
        }
        let text = code(file);
        let used = names_after(&text, "super::")
            .into_iter()
            .chain(names_after(&text, "crate::model::"));
        let targets = edges.entry(me.clone()).or_default();
        targets.extend(
            used.filter(|u| *u != me && modules.contains(*u))
                .map(String::from),
        );
    }
    // Depth-first search for a back edge.
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut circle = path[i..].to_vec();
            circle.push(n.to_string());
            return Some(circle);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, edges, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for n in edges.keys() {
        if let Some(circle) = visit(n, &edges, &mut Vec::new(), &mut done) {
            panic!("import circle in src/model: {}", circle.join(" -> "));
        }
    }
}
