//! The import graph points one way: no module (file) reaches itself through `crate::` or
//! `super::` paths. Test modules are left out; a module naming its own ancestors (their
//! re-exports) or its children (its `mod` and `pub use` lines) is not an edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path ("crate::a::b") → the file's text, tests cut off.
fn modules() -> BTreeMap<String, String> {
    fn walk(dir: &Path, prefix: &str, out: &mut BTreeMap<String, String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            if path.is_dir() {
                walk(&path, &format!("{prefix}::{stem}"), out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let name = match stem.as_str() {
                    "mod" | "lib" => prefix.to_string(),
                    "main" => continue,
                    _ => format!("{prefix}::{stem}"),
                };
                let text = std::fs::read_to_string(&path).unwrap();
                let code = text.split("#[cfg(test)]").next().unwrap().to_string();
                out.insert(name, code);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), "crate", &mut out);
    out.retain(|k, _| !k.starts_with("crate::cli"));
    out
}

/// The paths a file names: `crate::a::b` and `super::c` (made absolute), word by word.
fn paths(module: &str, code: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let bytes: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < bytes.len() {
            let starts = |w: &str| line[line.char_indices().nth(i).map_or(line.len(), |(b, _)| b)..].starts_with(w);
            let boundary = i == 0 || !(bytes[i - 1].is_alphanumeric() || bytes[i - 1] == '_' || bytes[i - 1] == ':');
            if boundary && (starts("crate::") || starts("super::")) {
                let mut j = i;
                while j < bytes.len() && (bytes[j].is_alphanumeric() || bytes[j] == '_' || bytes[j] == ':') {
                    j += 1;
                }
                let p: String = bytes[i..j].iter().collect();
                let mut parts: Vec<&str> = p.split("::").filter(|s| !s.is_empty()).collect();
                let base: Vec<String> = module.split("::").map(str::to_string).collect();
                let mut abs = if parts[0] == "crate" {
                    parts.remove(0);
                    vec!["crate".to_string()]
                } else {
                    base.clone()
                };
                for part in parts {
                    if part == "super" {
                        abs.pop();
                    } else {
                        abs.push(part.to_string());
                    }
                }
                // `use super::{a, b}`: each name in the braces.
                if j < bytes.len() && bytes[j] == '{' {
                    let close = bytes[j..].iter().position(|c| *c == '}').map_or(bytes.len(), |k| j + k);
                    let inner: String = bytes[j + 1..close].iter().collect();
                    for name in inner.split(',') {
                        let name = name.trim().split("::").next().unwrap_or("").trim();
                        if !name.is_empty() {
                            out.push(format!("{}::{name}", abs.join("::")));
                        }
                    }
                } else {
                    out.push(abs.join("::"));
                }
                i = j;
            } else {
                i += 1;
            }
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mods = modules();
    // What each module re-exports from its children: (module::Name) → the child's path.
    let mut reexports: BTreeMap<String, String> = BTreeMap::new();
    for (m, code) in &mods {
        for line in code.lines().map(str::trim) {
            let Some(rest) = line.strip_prefix("pub use ") else { continue };
            let rest = rest.trim_end_matches(';');
            let Some((child, names)) = rest.split_once("::") else { continue };
            let names = names.trim_start_matches('{').trim_end_matches('}');
            for name in names.split(',').map(|n| n.trim().rsplit("::").next().unwrap_or("").trim()) {
                if !name.is_empty() && mods.contains_key(&format!("{m}::{child}")) {
                    reexports.insert(format!("{m}::{name}"), format!("{m}::{child}"));
                }
            }
        }
    }
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, code) in &mods {
        let edges = g.entry(m.clone()).or_default();
        for p in paths(m, code) {
            // The longest module prefix of the path is what it depends on (through the
            // re-exports of a module, the child that defines the name).
            let mut target = p.clone();
            while !mods.contains_key(&target) {
                if let Some(child) = reexports.get(&target) {
                    target = child.clone();
                    break;
                }
                match target.rfind("::") {
                    Some(k) => target.truncate(k),
                    None => break,
                }
            }
            let ancestor = m.starts_with(&format!("{target}::")) || target == "crate";
            let child = target.starts_with(&format!("{m}::"));
            if mods.contains_key(&target) && &target != m && !ancestor && !child {
                edges.insert(target);
            }
        }
    }
    g
}

/// The cycles: strongly connected components of more than one module (Tarjan).
fn cycles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct T<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a str) {
        let k = t.index.len();
        t.index.insert(v, k);
        t.low.insert(v, k);
        t.stack.push(v);
        t.on.insert(v);
        for w in t.g.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !t.index.contains_key(w) {
                visit(t, w);
                let lw = t.low[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut scc = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                scc.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if scc.len() > 1 {
                scc.sort();
                t.out.push(scc);
            }
        }
    }
    let mut t =
        T { g, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), out: Vec::new() };
    for v in g.keys() {
        if !t.index.contains_key(v.as_str()) {
            visit(&mut t, v);
        }
    }
    t.out
}

#[test]
fn the_import_graph_has_no_cycles() {
    let g = graph();
    let edges: usize = g.values().map(BTreeSet::len).sum();
    assert!(g.len() > 60 && edges > 100, "the graph was read: {} modules, {edges} edges", g.len());
    assert!(g["crate::api::handlers"].iter().any(|t| t.starts_with("crate::service::flight")), "a known edge is seen");
    let found = cycles(&g);
    assert!(found.is_empty(), "cycles in the import graph: {found:#?}");
}

#[test]
fn the_top_level_modules_depend_one_way() {
    let top = |m: &str| m.split("::").take(2).collect::<Vec<_>>().join("::");
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, edges) in graph() {
        let from = top(&m);
        let e = g.entry(from.clone()).or_default();
        e.extend(edges.iter().map(|t| top(t)).filter(|t| *t != from));
    }
    let found = cycles(&g);
    assert!(found.is_empty(), "cycles between top-level modules: {found:#?}");
}

#[test]
#[ignore]
fn print_graph() {
    for (m, e) in graph() {
        eprintln!("{m} -> {e:?}");
    }
}
