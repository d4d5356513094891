//! The shape of the code, checked on the sources: no module of any crate imports another in a
//! circle (parent and child modules included), and no source file grows past 600 lines.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The source folders of the workspace's crates.
fn crates() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root.join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path().join("src"))
        .collect();
    dirs.extend(["orchestrator", "worker", "learner"].map(|c| root.join(c).join("src")));
    dirs.sort();
    dirs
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

/// A file's module path in its crate (`sim::record`; the crate root is "").
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts.join("::")
}

/// The code of a file without its comments and its unit tests.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths that follow `prefix` (`crate::` or `super::`): `a::B`, and each item of
/// `prefix{a, b::C}`.
fn paths_after(code: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in code.match_indices(prefix) {
        // Inside a longer path (`a::crate::`, the second `super::` of a chain): not a start.
        if code[..i]
            .chars()
            .next_back()
            .is_some_and(|c| is_ident(c) || c == ':')
        {
            continue;
        }
        let rest = &code[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            out.extend(group.split(',').map(|item| {
                item.trim()
                    .chars()
                    .take_while(|&c| is_ident(c) || c == ':')
                    .collect::<String>()
            }));
        } else {
            out.push(
                rest.chars()
                    .take_while(|&c| is_ident(c) || c == ':')
                    .collect(),
            );
        }
    }
    out
}

/// The modules `module` refers to: `crate::` and `super::` paths, and its own children by
/// their relative paths.
fn references(module: &str, code: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let own: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
    let mut paths: Vec<Vec<String>> = paths_after(code, "crate::")
        .into_iter()
        .map(|p| p.split("::").map(str::to_string).collect())
        .collect();
    for p in paths_after(code, "super::") {
        // `super::super::x` is x two levels up.
        let (mut up, mut rest) = (1, p.as_str());
        while let Some(r) = rest.strip_prefix("super::") {
            up += 1;
            rest = r;
        }
        let mut full: Vec<String> = own[..own.len().saturating_sub(up)]
            .iter()
            .map(|s| s.to_string())
            .collect();
        full.extend(rest.split("::").map(str::to_string));
        paths.push(full);
    }
    for line in code.lines() {
        let line = line.trim();
        let decl = ["mod ", "pub mod ", "pub(crate) mod "]
            .iter()
            .find_map(|d| line.strip_prefix(d));
        if let Some(child) = decl.and_then(|d| d.strip_suffix(';')) {
            let used = code
                .match_indices(&format!("{child}::"))
                .any(|(i, _)| !code[..i].ends_with(|c: char| is_ident(c) || c == ':'));
            if used {
                let mut full: Vec<String> = module
                    .split("::")
                    .filter(|s| !s.is_empty())
                    .map(str::to_string)
                    .collect();
                full.push(child.to_string());
                paths.push(full);
            }
        }
    }
    let mut out = BTreeSet::new();
    for path in paths {
        let path: Vec<String> = path.into_iter().filter(|s| !s.is_empty()).collect();
        // The longest prefix of the path that is a module.
        let target = (1..=path.len())
            .rev()
            .map(|k| path[..k].join("::"))
            .find(|m| modules.contains(m));
        if let Some(t) = target.filter(|t| t != module) {
            out.insert(t);
        }
    }
    out
}

fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for next in graph.get(m).into_iter().flatten() {
            match state.get(next) {
                Some(1) => {
                    let from = stack.iter().position(|s| s == next).unwrap();
                    let mut c = stack[from..].to_vec();
                    c.push(next.clone());
                    return Some(c);
                }
                None => {
                    if let Some(c) = visit(next, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if !state.contains_key(m)
            && let Some(c) = visit(m, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_module_imports_another_in_a_circle() {
    for src in crates() {
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        let texts: BTreeMap<String, String> = files
            .iter()
            .map(|f| {
                (
                    module_of(&src, f),
                    code(&std::fs::read_to_string(f).unwrap()),
                )
            })
            .collect();
        let modules: BTreeSet<String> = texts.keys().cloned().collect();
        let graph: BTreeMap<String, BTreeSet<String>> = texts
            .iter()
            .map(|(m, code)| (m.clone(), references(m, code, &modules)))
            .collect();
        if let Some(c) = cycle(&graph) {
            panic!(
                "{}: modules import each other: {}",
                src.display(),
                c.join(" -> ")
            );
        }
    }
}

#[test]
fn the_checker_sees_a_circle() {
    let modules: BTreeSet<String> = ["a", "b", "b::c"].map(String::from).into();
    let graph: BTreeMap<String, BTreeSet<String>> = [
        ("a", "use crate::b::Thing;"),
        ("b", "mod c;\npub use c::Other;"),
        ("b::c", "use super::super::a::X;"),
    ]
    .into_iter()
    .map(|(m, code)| (m.to_string(), references(m, code, &modules)))
    .collect();
    assert_eq!(graph["b"], ["b::c".to_string()].into());
    assert_eq!(graph["b::c"], ["a".to_string()].into());
    assert_eq!(cycle(&graph).unwrap(), ["a", "b", "b::c", "a"]);
}

#[test]
fn no_source_file_is_longer_than_600_lines() {
    for src in crates() {
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        for f in files {
            let n = std::fs::read_to_string(&f).unwrap().lines().count();
            assert!(n <= 600, "{} has {n} lines: split it by idea", f.display());
        }
    }
}
