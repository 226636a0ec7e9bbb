//! The crate's layers and its import circles, checked on its source.
//!
//! Layers: model < msgs < record < node | cli. A module may use the layers below it and never one
//! above; `cli` may use `node` (the replay republisher publishes with the node's publishers),
//! `node` never uses `cli`.
//!
//! Circles: inside every folder, the files and sibling modules form no import circle, so each can
//! be read on its own terms. A folder's parent (its `mod.rs`, or `x.rs` beside a folder `x/`)
//! declares, re-exports and dispatches to its children and is not one of them: a child may use
//! the parent's own items, and a name the parent re-exports from a child counts as that child's.
//! A sibling module counts as one node with everything under it (`rt/core.rs` using
//! `super::super::params` is `rt` using `params`).
//!
//! The scanner reads paths as text: `crate::`, `super::`, `self::` (and `use` of a child by its
//! bare name), with groups (`use super::{a::X, b::{Y, Z}}`) and aliases, each resolved from the
//! module it is written in (inline `mod tests { .. }` included); comments, string and character
//! literals are not code.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// Each layer and the layers it may use.
const ALLOWED: &[(&str, &[&str])] = &[
    ("model", &[]),
    ("msgs", &["model"]),
    ("record", &["model", "msgs"]),
    ("node", &["model", "msgs", "record"]),
    ("cli", &["model", "msgs", "record", "node"]),
];

/// The import circles not cut yet: a folder and the members of one circle in it (its strongly
/// connected files and sibling modules, sorted). Each entry must be removed when its circle is
/// cut: the test fails when a listed circle no longer exists as listed (the list only shrinks) and
/// when a circle not listed appears.
const KNOWN_CIRCLES: &[(&str, &[&str])] = &[];

/// A module's path from the crate root (`["node", "rt", "core"]`; the root is `[]`).
type Module = Vec<String>;

/// A token of the code: an identifier or keyword, `::`, or any other character.
#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    PathSep,
    Punct(char),
}

/// The code of `text` without comments, string and character literals (each becomes a space).
fn strip(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let at = |j: usize| c.get(j).copied();
        let prev_ident = i > 0 && ident(c[i - 1]);
        if c[i] == '/' && at(i + 1) == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
            continue;
        }
        if c[i] == '/' && at(i + 1) == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && at(i + 1) == Some('*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == Some('/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
            continue;
        }
        // Raw strings: r"..", r#".."#, br#".."#.
        let raw_start = if prev_ident {
            None
        } else if c[i] == 'r' {
            Some(i + 1)
        } else if c[i] == 'b' && at(i + 1) == Some('r') {
            Some(i + 2)
        } else {
            None
        };
        if let Some(mut j) = raw_start {
            let mut hashes = 0;
            while at(j) == Some('#') {
                hashes += 1;
                j += 1;
            }
            if at(j) == Some('"') {
                j += 1;
                loop {
                    match at(j) {
                        None => break,
                        Some('"') if (1..=hashes).all(|h| at(j + h) == Some('#')) => {
                            j += 1 + hashes;
                            break;
                        }
                        _ => j += 1,
                    }
                }
                out.push(' ');
                i = j;
                continue;
            }
        }
        if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push(' ');
            continue;
        }
        if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{7f}', '\''), else a lifetime or label.
            if at(i + 1) == Some('\\') {
                let mut j = i + 3;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                i = j + 1;
                out.push(' ');
                continue;
            }
            if at(i + 2) == Some('\'') {
                i += 3;
                out.push(' ');
                continue;
            }
        }
        out.push(c[i]);
        i += 1;
    }
    out
}

fn tokens(code: &str) -> Vec<Token> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphabetic() || c[i] == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(Token::Ident(c[start..i].iter().collect()));
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            out.push(Token::PathSep);
            i += 2;
        } else {
            if !c[i].is_whitespace() {
                out.push(Token::Punct(c[i]));
            }
            i += 1;
        }
    }
    out
}

fn is_ident(t: Option<&Token>, name: &str) -> bool {
    matches!(t, Some(Token::Ident(s)) if s == name)
}

/// The use tree (or path) that starts at token `k`: every path it names, with its alias
/// (`a::X as Y`), groups expanded. `k` ends past it.
fn use_tree(t: &[Token], k: &mut usize) -> Vec<(Vec<String>, Option<String>)> {
    let mut prefix = Vec::new();
    loop {
        match t.get(*k) {
            Some(Token::Ident(s)) => {
                prefix.push(s.clone());
                *k += 1;
                if t.get(*k) == Some(&Token::PathSep) {
                    *k += 1;
                    continue;
                }
                let mut alias = None;
                if is_ident(t.get(*k), "as") {
                    if let Some(Token::Ident(a)) = t.get(*k + 1) {
                        alias = Some(a.clone());
                    }
                    *k += 2;
                }
                return vec![(prefix, alias)];
            }
            Some(Token::Punct('{')) => {
                *k += 1;
                let mut all = Vec::new();
                while *k < t.len() && t[*k] != Token::Punct('}') {
                    for (member, alias) in use_tree(t, k) {
                        let mut path = prefix.clone();
                        path.extend(member);
                        all.push((path, alias));
                    }
                    if t.get(*k) == Some(&Token::Punct(',')) {
                        *k += 1;
                    } else if t.get(*k) != Some(&Token::Punct('}')) {
                        break; // not a use tree after all
                    }
                }
                *k += 1;
                return all;
            }
            Some(Token::Punct('*')) => {
                *k += 1;
                return vec![(prefix, None)]; // a glob names the module itself
            }
            _ => return vec![(prefix, None)], // `::<T>`, or the end of the path
        }
    }
}

/// `path` written in `module`, from the crate root; `None` if it climbs above the root.
fn resolve(module: &[String], path: &[String]) -> Option<Module> {
    let mut abs: Module = match path.first().map(String::as_str) {
        Some("crate") => Vec::new(),
        _ => module.to_vec(),
    };
    for seg in path {
        match seg.as_str() {
            "crate" | "self" => {}
            "super" => {
                abs.pop()?;
            }
            _ => abs.push(seg.clone()),
        }
    }
    Some(abs)
}

/// One file as the scanner reads it.
struct File {
    name: String,
    module: Module,
    /// Every path it names, resolved from the crate root.
    paths: Vec<Module>,
    /// What it re-exports (`pub use`): the name in this module -> the path it stands for.
    reexports: BTreeMap<String, Module>,
}

/// The module of a file of the library (`src/a/b.rs`, `src/a/b/mod.rs` -> `["a", "b"]`);
/// `None` for a file outside the library (`src/main.rs` is the binary's root).
fn module_of(name: &str) -> Option<Module> {
    let rel = name.strip_prefix("src/")?.strip_suffix(".rs")?;
    if rel == "main" {
        return None;
    }
    let mut m: Module = rel.split('/').map(String::from).collect();
    if matches!(m.last().map(String::as_str), Some("mod" | "lib")) {
        m.pop();
    }
    Some(m)
}

/// The crate's library as the scanner reads it.
struct Crate {
    files: Vec<File>,
    modules: BTreeSet<Module>,
}

impl Crate {
    /// From `(path under the crate root, text)` pairs.
    fn new(sources: &[(String, String)]) -> Self {
        let named: Vec<(String, Module, String)> = sources
            .iter()
            .filter_map(|(name, text)| Some((name.clone(), module_of(name)?, strip(text))))
            .collect();
        let modules: BTreeSet<Module> = named.iter().map(|(_, m, _)| m.clone()).collect();
        let is_module_or_above = |m: &[String]| modules.iter().any(|f| f.starts_with(m));
        let files = named
            .into_iter()
            .map(|(name, module, code)| {
                let t = tokens(&code);
                let inline = inline_modules(&t);
                let mut file = File {
                    name,
                    module: module.clone(),
                    paths: Vec::new(),
                    reexports: BTreeMap::new(),
                };
                for k in 0..t.len() {
                    let Some(Token::Ident(word)) = t.get(k) else {
                        continue;
                    };
                    let after_sep = k > 0 && t[k - 1] == Token::PathSep;
                    let dollar = k > 0 && t[k - 1] == Token::Punct('$');
                    let anchored = matches!(word.as_str(), "crate" | "super" | "self")
                        && t.get(k + 1) == Some(&Token::PathSep)
                        && !after_sep
                        && !dollar;
                    let bare_use = word == "use" && !anchored;
                    if !anchored && !bare_use {
                        continue;
                    }
                    let mut here = module.clone();
                    here.extend(
                        inline
                            .iter()
                            .filter(|(open, close, _)| *open < k && k < *close)
                            .map(|(_, _, n)| n.clone()),
                    );
                    let mut end = if bare_use { k + 1 } else { k };
                    let tree = use_tree(&t, &mut end);
                    let public = bare_use && is_pub(&t, k);
                    for (path, alias) in tree {
                        // A `use` of a bare name reaches a child module of this one (or an
                        // outside crate, which is no file of this one).
                        let anchored_path = matches!(path[0].as_str(), "crate" | "super" | "self");
                        if bare_use && !anchored_path {
                            let mut child = here.clone();
                            child.push(path[0].clone());
                            if !is_module_or_above(&child) {
                                continue;
                            }
                        }
                        let Some(abs) = resolve(&here, &path) else {
                            continue;
                        };
                        if public && here == module {
                            let name = alias.or_else(|| path.last().cloned());
                            if let Some(name) = name.filter(|n| n != "self") {
                                file.reexports.insert(name, abs.clone());
                            }
                        }
                        file.paths.push(abs);
                    }
                }
                file
            })
            .collect();
        Crate { files, modules }
    }

    fn read(root: &Path) -> Self {
        fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
            for entry in fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    walk(root, &path, out);
                } else if path.extension().is_some_and(|e| e == "rs") {
                    let name = path.strip_prefix(root).unwrap().to_string_lossy();
                    out.push((name.replace('\\', "/"), fs::read_to_string(&path).unwrap()));
                }
            }
        }
        let mut sources = Vec::new();
        walk(root, &root.join("src"), &mut sources);
        Crate::new(&sources)
    }

    /// The file module that `path` lands in: the longest module it starts with, seen through
    /// a parent's re-export of a name from one of its own descendants.
    fn file_of(&self, path: &[String]) -> Module {
        let mut path = path.to_vec();
        for _ in 0..16 {
            let n = (0..=path.len())
                .rev()
                .find(|&n| self.modules.contains(&path[..n]))
                .unwrap_or(0);
            let module = path[..n].to_vec();
            let through = path.get(n).and_then(|name| {
                let file = self.files.iter().find(|f| f.module == module)?;
                let target = file.reexports.get(name)?;
                (target.len() > module.len() && target.starts_with(&module)).then_some(target)
            });
            match through {
                Some(target) => {
                    let mut next = target.clone();
                    next.extend_from_slice(&path[n + 1..]);
                    path = next;
                }
                None => return module,
            }
        }
        panic!("re-exports of `{}` go round", path.join("::"));
    }

    /// The imports between children of one parent: (folder, child, child it uses) -> the
    /// files that tie them.
    fn edges(&self) -> BTreeMap<(String, String, String), BTreeSet<String>> {
        let mut edges: BTreeMap<_, BTreeSet<String>> = BTreeMap::new();
        for file in &self.files {
            for path in &file.paths {
                let (s, t) = (&file.module, self.file_of(path));
                let common = s.iter().zip(&t).take_while(|(a, b)| a == b).count();
                if common == s.len() || common == t.len() {
                    continue; // the same file, or a parent and its descendant
                }
                let folder = std::iter::once("src")
                    .chain(s[..common].iter().map(String::as_str))
                    .collect::<Vec<_>>()
                    .join("/");
                edges
                    .entry((folder, s[common].clone(), t[common].clone()))
                    .or_default()
                    .insert(format!("{} -> {}", file.name, t.join("::")));
            }
        }
        edges
    }

    /// Every circle: a folder and the members of one strongly connected set of its children.
    fn circles(&self) -> BTreeSet<(String, Vec<String>)> {
        let mut graphs: BTreeMap<String, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
        for (folder, from, to) in self.edges().into_keys() {
            graphs
                .entry(folder)
                .or_default()
                .entry(from)
                .or_default()
                .insert(to);
        }
        let mut circles = BTreeSet::new();
        for (folder, graph) in &graphs {
            let reach = |from: &str| {
                let mut seen = BTreeSet::new();
                let mut todo = vec![from.to_string()];
                while let Some(n) = todo.pop() {
                    for m in graph.get(&n).into_iter().flatten() {
                        if seen.insert(m.clone()) {
                            todo.push(m.clone());
                        }
                    }
                }
                seen
            };
            let reached: BTreeMap<&String, BTreeSet<String>> =
                graph.keys().map(|n| (n, reach(n))).collect();
            for (n, from_n) in &reached {
                if !from_n.contains(*n) {
                    continue;
                }
                let members: Vec<String> = from_n
                    .iter()
                    .filter(|m| reached.get(m).is_some_and(|r| r.contains(*n)))
                    .cloned()
                    .collect();
                circles.insert((folder.clone(), members));
            }
        }
        circles
    }

    /// Every path of a layer into a layer it may not use.
    fn upward(&self) -> BTreeSet<String> {
        let allowed: BTreeMap<&str, &[&str]> = ALLOWED.iter().copied().collect();
        let mut out = BTreeSet::new();
        for file in &self.files {
            let Some(ok) = file.module.first().and_then(|l| allowed.get(l.as_str())) else {
                continue; // lib.rs: the crate root uses everything
            };
            for path in &file.paths {
                let Some(used) = path.first() else { continue };
                if *used != file.module[0]
                    && allowed.contains_key(used.as_str())
                    && !ok.contains(&used.as_str())
                {
                    out.insert(format!("{} uses crate::{}", file.name, path.join("::")));
                }
            }
        }
        out
    }
}

/// Where an inline module `mod name { .. }` opens and closes, by token index.
fn inline_modules(t: &[Token]) -> Vec<(usize, usize, String)> {
    let mut out = Vec::new();
    for k in 0..t.len() {
        let (Some(Token::Ident(name)), Some(Token::Punct('{'))) = (t.get(k + 1), t.get(k + 2))
        else {
            continue;
        };
        if !is_ident(t.get(k), "mod") {
            continue;
        }
        let mut depth = 0;
        for (j, tok) in t.iter().enumerate().skip(k + 2) {
            match tok {
                Token::Punct('{') => depth += 1,
                Token::Punct('}') => {
                    depth -= 1;
                    if depth == 0 {
                        out.push((k + 2, j, name.clone()));
                        break;
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// Whether the `use` at token `k` is `pub` (`pub use`, `pub(crate) use`, `pub(super) use`).
fn is_pub(t: &[Token], k: usize) -> bool {
    match k.checked_sub(1).map(|j| &t[j]) {
        Some(Token::Ident(s)) => s == "pub",
        Some(Token::Punct(')')) => {
            let open = t[..k].iter().rposition(|x| *x == Token::Punct('('));
            open.is_some_and(|o| o > 0 && is_ident(t.get(o - 1), "pub"))
        }
        _ => false,
    }
}

fn this_crate() -> Crate {
    Crate::read(Path::new(env!("CARGO_MANIFEST_DIR")))
}

#[test]
fn no_layer_uses_a_layer_above_it() {
    let list: Vec<_> = this_crate().upward().into_iter().collect();
    assert!(list.is_empty(), "upward imports:\n{}", list.join("\n"));
}

#[test]
fn no_folder_has_an_import_circle_but_the_known_ones() {
    let krate = this_crate();
    assert!(
        krate.files.len() > 50 && krate.edges().len() > 50,
        "the scan found {} files and {} imports between siblings: it does not read the source",
        krate.files.len(),
        krate.edges().len()
    );
    let found = krate.circles();
    let known: BTreeSet<(String, Vec<String>)> = KNOWN_CIRCLES
        .iter()
        .map(|(folder, members)| {
            let members: BTreeSet<String> = members.iter().map(|m| m.to_string()).collect();
            (folder.to_string(), members.into_iter().collect())
        })
        .collect();
    let edges = krate.edges();
    let show = |(folder, members): &(String, Vec<String>)| {
        let ties = edges
            .iter()
            .filter(|((f, a, b), _)| f == folder && members.contains(a) && members.contains(b))
            .flat_map(|(_, files)| files.iter().map(|f| format!("\n    {f}")))
            .collect::<String>();
        format!("{folder}: {}{ties}", members.join(", "))
    };
    let new: Vec<String> = found.difference(&known).map(show).collect();
    let gone: Vec<String> = known
        .difference(&found)
        .map(|(f, m)| format!("{f}: {}", m.join(", ")))
        .collect();
    assert!(
        new.is_empty() && gone.is_empty(),
        "import circles not in KNOWN_CIRCLES:\n{}\n\nKNOWN_CIRCLES entries that no longer exist as \
         listed (remove or shrink them):\n{}",
        new.join("\n"),
        gone.join("\n")
    );
}

mod scanner {
    use super::*;

    fn krate(sources: &[(&str, &str)]) -> Crate {
        let sources: Vec<(String, String)> = sources
            .iter()
            .map(|(n, t)| (n.to_string(), t.to_string()))
            .collect();
        Crate::new(&sources)
    }

    fn circle(folder: &str, members: &[&str]) -> (String, Vec<String>) {
        let members = members.iter().map(|m| m.to_string()).collect();
        (folder.to_string(), members)
    }

    #[test]
    fn a_circle_through_super_is_found() {
        let c = krate(&[
            ("src/lib.rs", "pub mod a;"),
            ("src/a/mod.rs", "mod x; mod y; mod z;"),
            ("src/a/x.rs", "use super::y::Y;\npub struct X;"),
            ("src/a/y.rs", "pub struct Y(super::x::X);"),
            ("src/a/z.rs", "use super::x::X;"),
        ]);
        assert_eq!(c.circles(), BTreeSet::from([circle("src/a", &["x", "y"])]));
    }

    #[test]
    fn a_group_import_names_each_member() {
        let c = krate(&[
            ("src/a/mod.rs", "mod x; mod y; mod z;"),
            ("src/a/x.rs", "use super::{y::*, z::{self, Z as W}};"),
            ("src/a/y.rs", "pub struct Y;"),
            ("src/a/z.rs", "use super::x::X;"),
        ]);
        let edges: Vec<_> = c.edges().into_keys().map(|(_, a, b)| (a, b)).collect();
        let pair = |a: &str, b: &str| (a.to_string(), b.to_string());
        assert_eq!(edges, [pair("x", "y"), pair("x", "z"), pair("z", "x")]);
        assert_eq!(c.circles(), BTreeSet::from([circle("src/a", &["x", "z"])]));
    }

    #[test]
    fn super_super_and_a_parents_reexport_reach_the_sibling_module() {
        let c = krate(&[
            ("src/n/mod.rs", "mod params; mod rt;"),
            ("src/n/params.rs", "use crate::n::rt::Core;"),
            ("src/n/rt/mod.rs", "mod core;\npub use core::Core;"),
            ("src/n/rt/core.rs", "use super::super::params::Config;"),
        ]);
        assert_eq!(
            c.circles(),
            BTreeSet::from([circle("src/n", &["params", "rt"])])
        );
    }

    #[test]
    fn a_parent_its_inline_modules_and_text_make_no_circle() {
        let c = krate(&[
            // The parent uses its children and they use its own items: no circle.
            (
                "src/a/mod.rs",
                "mod x; mod y;\npub struct Error;\nfn f() { x::run(); }",
            ),
            // `super` in an inline module is this file; comments and strings are no code.
            (
                "src/a/x.rs",
                "use super::Error;\n// use super::y::Y;\nconst S: &str = \"super::y\";\n\
                 const C: char = '{';\nmod tests { use super::y::Helper; }",
            ),
            ("src/a/y.rs", "use super::x::X;\nfn g<'a>(s: &'a str) {}"),
        ]);
        assert_eq!(c.circles(), BTreeSet::new());
        assert_eq!(c.edges().len(), 1, "{:?}", c.edges());
    }

    #[test]
    fn a_layer_above_is_found_through_super() {
        let c = krate(&[
            ("src/model/m.rs", "use super::super::node::Node;"),
            ("src/node/mod.rs", "use crate::model::Valve;"),
        ]);
        let upward: Vec<_> = c.upward().into_iter().collect();
        assert_eq!(upward, ["src/model/m.rs uses crate::node::Node"]);
    }
}
