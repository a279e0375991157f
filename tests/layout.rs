//! The source tree's structure: no module of src/ imports, directly or
//! through others, a module that imports it back (an import circle), so
//! that data flows one way between the layers (ARCHITECTURE.md). Doc
//! comments and test modules are not imports.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path ("batch::runner") of every file under src/.
fn modules(dir: &Path, prefix: &[String], out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            let mut p = prefix.to_vec();
            p.push(name);
            modules(&path, &p, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let is_dir_module = name == "mod" || (prefix.is_empty() && name == "lib");
            let mut p = prefix.to_vec();
            if !is_dir_module {
                p.push(name);
            }
            let code = std::fs::read_to_string(&path).unwrap();
            out.insert(p.join("::"), code);
        }
    }
}

/// The modules `code` (of module `m`) refers to by `crate::` or `super::`
/// paths, including those inside `use a::{b, c}` groups.
fn references(m: &str, code: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let code = code.split("#[cfg(test)]").next().unwrap();
    let code: String = code
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    let mut paths: Vec<String> = Vec::new();
    let text = code;
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = text[from..].find(start) {
            let i = from + i;
            from = i + start.len();
            if i > 0
                && text[..i]
                    .chars()
                    .last()
                    .is_some_and(|c| c.is_alphanumeric() || c == '_')
            {
                continue;
            }
            let rest = &text[i..];
            let end = rest
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(rest.len());
            let head = rest[..end].trim_end_matches(':').to_string();
            if rest[end..].starts_with('{') {
                let close = rest[end..].find('}').unwrap_or(rest.len() - end);
                for item in rest[end + 1..end + close].split(',') {
                    let item = item.trim().split("::").next().unwrap_or("").trim();
                    if !item.is_empty() {
                        paths.push(format!("{head}::{item}"));
                    }
                }
            }
            paths.push(head);
        }
    }
    let mut out = BTreeSet::new();
    for p in paths {
        let mut parts: Vec<&str> = p.split("::").collect();
        let mut base: Vec<&str> = m.split("::").filter(|s| !s.is_empty()).collect();
        if parts[0] == "crate" {
            base.clear();
            parts.remove(0);
        } else {
            // `super` is the parent module (of a file module and of a mod.rs alike)
            while parts.first() == Some(&"super") {
                base.pop();
                parts.remove(0);
            }
        }
        for k in (1..=parts.len()).rev() {
            let cand: Vec<&str> = base
                .iter()
                .copied()
                .chain(parts[..k].iter().copied())
                .collect();
            let cand = cand.join("::");
            if known.contains(&cand) {
                if cand != m && !m.starts_with(&format!("{cand}::")) && !cand.is_empty() {
                    out.insert(cand);
                }
                break;
            }
        }
    }
    out
}

/// Every module of src/ (but the binary's main.rs) with the modules it imports.
fn import_graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut mods = BTreeMap::new();
    modules(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &[],
        &mut mods,
    );
    mods.remove("main");
    let known: BTreeSet<String> = mods.keys().cloned().collect();
    mods.iter()
        .map(|(m, code)| (m.clone(), references(m, code, &known)))
        .collect()
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let edges = import_graph();
    // the modules each module reaches
    let reach = |from: &str| {
        let mut seen = BTreeSet::new();
        let mut stack: Vec<String> = edges[from].iter().cloned().collect();
        while let Some(m) = stack.pop() {
            if seen.insert(m.clone()) {
                stack.extend(edges.get(&m).into_iter().flatten().cloned());
            }
        }
        seen
    };
    let mut circles = Vec::new();
    for m in edges.keys() {
        if reach(m).contains(m) {
            circles.push(m.clone());
        }
    }
    assert!(
        edges["app::run"].contains("batch::runner"),
        "the scan sees imports"
    );
    assert!(
        circles.is_empty(),
        "modules on an import circle: {circles:?}"
    );
}

/// The layers, lowest first (ARCHITECTURE.md): a module imports only
/// modules of its own top-level module or of a lower layer; batch and plot
/// share a layer and do not import each other.
const LAYERS: [&[&str]; 6] = [
    &["core"],
    &["spec"],
    &["records"],
    &["batch", "plot"],
    &["app"],
    &["error", "cli"],
];

#[test]
fn data_flows_down_the_layers() {
    let layer = |m: &str| {
        let top = m.split("::").next().unwrap();
        LAYERS.iter().position(|l| l.contains(&top))
    };
    let mut upward = Vec::new();
    for (m, deps) in import_graph() {
        if m.is_empty() {
            continue; // lib.rs declares every module
        }
        let from = layer(&m).unwrap_or_else(|| panic!("{m}: a top-level module without a layer"));
        let top = m.split("::").next().unwrap();
        for d in deps {
            let to = layer(&d).unwrap_or_else(|| panic!("{d}: a top-level module without a layer"));
            if d.split("::").next().unwrap() != top && to >= from {
                upward.push(format!("{m} -> {d}"));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "imports up or across a layer: {upward:?}"
    );
}

/// Every file under src/ with its text.
fn sources(dir: &Path, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push((
                path.display().to_string(),
                std::fs::read_to_string(&path).unwrap(),
            ));
        }
    }
}

/// The functions of rustfmt-formatted `code` with their length in lines,
/// from the `fn` line to the closing brace at the same indentation.
fn function_lengths(code: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let body = line.trim_start();
        let indent = &line[..line.len() - body.len()];
        let rest = [
            "pub fn ",
            "pub(crate) fn ",
            "pub(super) fn ",
            "fn ",
            "const fn ",
        ]
        .iter()
        .find_map(|p| body.strip_prefix(p));
        let Some(rest) = rest else { continue };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // the signature ends with `{` (a body) or `;` (a declaration)
        let Some(open) = (i..lines.len()).find(|&j| {
            let l = lines[j].trim_end();
            l.ends_with('{') || l.ends_with(';')
        }) else {
            continue;
        };
        if lines[open].trim_end().ends_with(';') {
            continue;
        }
        let close = format!("{indent}}}");
        if let Some(end) = (open + 1..lines.len()).find(|&j| lines[j] == close) {
            out.push((name, end - i + 1));
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_150_lines_and_none_takes_too_many_arguments() {
    let mut files = Vec::new();
    sources(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut files,
    );
    let mut long = Vec::new();
    let mut allowed = Vec::new();
    let mut seen = 0;
    for (file, code) in &files {
        for (name, n) in function_lengths(code) {
            seen += 1;
            if n > 150 {
                long.push(format!("{file}: {name} ({n} lines)"));
            }
        }
        if code.contains("too_many_arguments") {
            allowed.push(file.clone());
        }
    }
    assert!(seen > 500, "the scan finds the functions ({seen})");
    let sample = "impl A {\n    pub fn f(\n        x: u8,\n    ) -> u8 {\n        x\n    }\n}\n";
    assert_eq!(function_lengths(sample), vec![("f".to_string(), 5)]);
    assert!(long.is_empty(), "functions over 150 lines: {long:?}");
    assert!(
        allowed.is_empty(),
        "clippy::too_many_arguments allowed in {allowed:?}"
    );
}

/// ARCHITECTURE.md draws the tree: it names every file under src/ (as the
/// last component of its path, on a line of the tree), so that a new
/// module cannot go undescribed.
#[test]
fn architecture_md_names_every_source_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    let src = root.join("src");
    let mut missing = Vec::new();
    for (file, _) in &files {
        let rel = Path::new(file).strip_prefix(&src).unwrap();
        // the file under its folder: each folder opens a block of the tree
        let name = rel.file_name().unwrap().to_string_lossy().to_string();
        let folder = rel
            .parent()
            .map(|p| p.to_string_lossy().to_string())
            .unwrap_or_default();
        let folder_line = format!("{}/", folder.rsplit('/').next().unwrap_or_default());
        let named = doc
            .lines()
            .any(|l| l.trim_start().starts_with(&format!("{name} ")))
            && (folder.is_empty()
                || doc
                    .lines()
                    .any(|l| l.trim_start().starts_with(&folder_line)));
        if !named {
            missing.push(rel.display().to_string());
        }
    }
    assert!(files.len() > 60, "the scan finds the sources");
    assert!(
        missing.is_empty(),
        "files ARCHITECTURE.md does not name: {missing:?}"
    );
}
