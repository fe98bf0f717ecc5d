//! The library's floors as `src/lib.rs` states them, checked on the source text: every
//! `crate::` path in a module's files names a module on its own floor or below, the
//! modules import each other without a circle, no two files import each other, and the
//! dataset's Parquet files are read only where the dataset lives.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each top-level module's floor, as `src/lib.rs` lists them.
const FLOORS: &[(&str, u8)] = &[
    ("raw", 1),
    ("record", 1),
    ("questionnaire", 1),
    ("scenarios", 1),
    ("geometry", 1),
    ("kinematics", 1),
    ("rng", 1),
    ("ego_state", 1),
    ("b2d", 1),
    ("error", 1),
    ("files", 1),
    ("staging", 1),
    ("checksum", 1),
    ("quantile", 1),
    ("instructions", 1),
    ("synth", 2),
    ("convert", 2),
    ("dataset", 2),
    ("stats", 3),
    ("split", 3),
    ("cluster", 3),
    ("augment", 3),
    ("export", 3),
    ("encoders", 3),
    ("align", 4),
    ("sim", 4),
    ("policy", 5),
    ("study", 6),
    ("pipeline", 6),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`, relative to `src/`, with its text minus comment lines and
/// the unit-test module at its end (tests may reach anywhere).
fn library_files(dir: &Path, out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            library_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(src()).unwrap().to_string_lossy().replace('\\', "/");
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap();
            let code: Vec<&str> = code.lines().filter(|l| !l.trim_start().starts_with("//")).collect();
            out.insert(rel, code.join("\n"));
        }
    }
}

/// The module path of a file: `policy/eval/mod.rs` → `[policy, eval]`.
fn module_of(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel.trim_end_matches(".rs").split('/').map(str::to_string).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        parts.pop();
    }
    parts
}

/// The identifiers after each occurrence of `prefix` (`crate::a::b` → `[a, b]`).
fn paths_after<'a>(code: &'a str, prefix: &str) -> Vec<Vec<&'a str>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find(prefix) {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let end = rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')).unwrap_or(rest.len());
        out.push(rest[..end].split("::").filter(|s| !s.is_empty()).collect());
    }
    out
}

fn library() -> BTreeMap<String, String> {
    let mut files = BTreeMap::new();
    library_files(&src(), &mut files);
    files.retain(|rel, _| !rel.starts_with("cli/") && rel != "main.rs" && rel != "lib.rs");
    files
}

fn floor(module: &str) -> u8 {
    FLOORS.iter().find(|(m, _)| *m == module).map(|(_, f)| *f).unwrap_or_else(|| panic!("module `{module}` has no floor in this test"))
}

/// The top-level module graph: who imports whom, with one file that shows each edge.
fn module_edges(files: &BTreeMap<String, String>) -> BTreeMap<(String, String), String> {
    let mut edges = BTreeMap::new();
    for (rel, code) in files {
        let me = module_of(rel);
        for path in paths_after(code, "crate::") {
            let Some(top) = path.first() else { continue };
            if *top != me[0] && FLOORS.iter().any(|(m, _)| m == top) {
                edges.entry((me[0].clone(), top.to_string())).or_insert_with(|| rel.clone());
            }
        }
    }
    edges
}

#[test]
fn every_module_has_a_floor_and_lib_rs_lists_them_all() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let declared: BTreeSet<&str> = lib.lines().filter_map(|l| l.strip_prefix("pub mod ")?.strip_suffix(';')).collect();
    let floored: BTreeSet<&str> = FLOORS.iter().map(|(m, _)| *m).collect();
    assert_eq!(declared, floored, "src/lib.rs's modules and this test's floors differ");
    for (m, _) in FLOORS {
        assert!(lib.contains(&format!("[`{m}`]")), "src/lib.rs's layer list does not name `{m}`");
    }
}

#[test]
fn no_import_runs_up_a_floor() {
    let files = library();
    let mut up = Vec::new();
    for ((from, to), file) in module_edges(&files) {
        if floor(&to) > floor(&from) {
            up.push(format!("{file}: `{from}` (floor {}) imports `{to}` (floor {})", floor(&from), floor(&to)));
        }
    }
    assert!(up.is_empty(), "imports that run up:\n{}", up.join("\n"));
}

#[test]
fn modules_import_each_other_without_a_circle() {
    let files = library();
    let edges = module_edges(&files);
    let mut graph: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for (from, to) in edges.keys() {
        graph.entry(from).or_default().push(to);
    }
    // Depth-first search; a grey node met again closes a circle.
    fn visit<'a>(
        n: &'a str,
        g: &BTreeMap<&'a str, Vec<&'a str>>,
        state: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
    ) -> Option<Vec<&'a str>> {
        state.insert(n, 1);
        stack.push(n);
        for &m in g.get(n).into_iter().flatten() {
            match state.get(m) {
                Some(1) => {
                    let at = stack.iter().position(|s| *s == m).unwrap();
                    return Some(stack[at..].to_vec());
                }
                None => {
                    if let Some(c) = visit(m, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n, 2);
        None
    }
    let mut state = BTreeMap::new();
    for &n in graph.keys() {
        if !state.contains_key(n) {
            if let Some(circle) = visit(n, &graph, &mut state, &mut Vec::new()) {
                panic!("modules import each other in a circle: {}", circle.join(" → "));
            }
        }
    }
}

#[test]
fn no_two_files_import_each_other() {
    let files = library();
    let by_module: BTreeMap<Vec<String>, &String> = files.keys().map(|rel| (module_of(rel), rel)).collect();
    let mut imports: BTreeSet<(String, String)> = BTreeSet::new();
    for (rel, code) in &files {
        let me = module_of(rel);
        let mut targets: Vec<Vec<String>> = paths_after(code, "crate::").into_iter().map(|p| p.iter().map(|s| s.to_string()).collect()).collect();
        // `super` of `a/b.rs` (module a::b) and of `a/mod.rs` (module a) is the module path minus its last part.
        for p in paths_after(code, "super::").into_iter().filter(|p| p.first() != Some(&"super")) {
            let mut t = me[..me.len() - 1].to_vec();
            t.extend(p.iter().map(|s| s.to_string()));
            targets.push(t);
        }
        for t in targets {
            // The longest prefix of the path that is a file.
            if let Some(file) = (1..=t.len()).rev().find_map(|k| by_module.get(&t[..k])) {
                if *file != rel {
                    imports.insert((rel.clone(), (*file).clone()));
                }
            }
        }
    }
    let both: Vec<String> =
        imports.iter().filter(|(a, b)| a < b && imports.contains(&(b.clone(), a.clone()))).map(|(a, b)| format!("{a} ↔ {b}")).collect();
    assert!(both.is_empty(), "files that import each other:\n{}", both.join("\n"));
}

#[test]
fn parquet_files_are_read_only_where_the_dataset_lives() {
    let mut files = BTreeMap::new();
    library_files(&src(), &mut files);
    let readers: Vec<&String> = files
        .iter()
        .filter(|(rel, code)| {
            !(rel.starts_with("dataset/") || rel.starts_with("convert/"))
                && (code.contains("scan_parquet") || code.contains("ParquetRecordBatchReaderBuilder"))
        })
        .map(|(rel, _)| rel)
        .collect();
    assert!(readers.is_empty(), "Parquet read outside src/dataset/ and src/convert/: {readers:?}");
}

#[test]
fn only_staging_refuses_an_existing_output() {
    let mut files = BTreeMap::new();
    library_files(&src(), &mut files);
    let inline: Vec<&String> = files
        .iter()
        .filter(|(rel, code)| *rel != "staging.rs" && code.lines().any(|l| l.find("exists() && !").is_some_and(|at| l[at..].contains("force"))))
        .map(|(r, _)| r)
        .collect();
    assert!(inline.is_empty(), "outputs refused inline instead of through staging: {inline:?}");
}
