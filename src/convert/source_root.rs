//! Where a dataset's source is. `pdd convert` records the folder it read as an absolute path
//! (`source_root`) and, where the dataset and that folder share a parent below the filesystem
//! root and the relative path is the shorter, also relative to the dataset's own folder
//! (`source_root_relative`, e.g. `../raw`). Readers find it with [`resolve`], trying in order:
//! a folder the user names (`--source-root DIR`; when given it is the only one tried, so a
//! wrong one is an error, not silently bypassed), the recorded absolute path, the recorded
//! relative path (so a dataset moved together with its raw folder keeps working), then the
//! [`ENV`] variable. Manifests written before the absolute path was recorded hold the path as
//! convert was given it; it is tried from the current directory and then from the dataset's
//! parent folders.

use super::Manifest;
use std::path::{Component, Path, PathBuf};

/// The environment variable that points every reader at a moved source folder.
pub const ENV: &str = "PDD_SOURCE_ROOT";

/// The help text of `--source-root`, on every command that reads source files.
pub const HELP: &str = "The folder `pdd convert` read (the raw PDD root), where it is now; for a dataset whose recorded \
                        source folder moved. Also the PDD_SOURCE_ROOT variable (tried after the recorded paths)";

/// A path recorded for a folder that is moved after conversion: a stage that converts inside
/// its staging folder names (staging folder, final folder), and paths under the first are
/// recorded under the second.
pub type Relocation = (PathBuf, PathBuf);

/// What convert records of the source `source` of the dataset written to `out`: (absolute
/// path, path relative to the dataset folder where shorter and under a shared parent).
pub fn record(source: &Path, out: &Path, relocation: Option<&Relocation>) -> (String, Option<String>) {
    let moved = |p: PathBuf| match relocation {
        Some((from, to)) => match p.strip_prefix(absolute_clean(from)) {
            Ok(rest) => absolute_clean(to).join(rest),
            Err(_) => p,
        },
        None => p,
    };
    let source = moved(absolute_clean(source));
    let out = moved(absolute_clean(out));
    let abs = source.display().to_string();
    let rel = relative(&out, &source).map(|r| r.display().to_string()).filter(|r| r.len() < abs.len());
    (abs, rel)
}

/// One place the source root was looked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    /// Where the path came from (`--source-root`, `recorded absolute path`, ...).
    pub from: String,
    pub path: PathBuf,
}

impl std::fmt::Display for Candidate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.path.display(), self.from)
    }
}

/// The folders to try for the source of the dataset at `dataset`, in order.
pub fn candidates(manifest: &Manifest, dataset: &Path, given: Option<&Path>) -> Vec<Candidate> {
    if let Some(g) = given {
        return vec![Candidate { from: "--source-root".into(), path: g.to_path_buf() }];
    }
    let recorded = PathBuf::from(&manifest.source_root);
    let dataset_abs = absolute_clean(dataset);
    let mut out: Vec<Candidate> = Vec::new();
    // One entry per folder, naming every way it was recorded.
    let mut push = |from: &str, path: PathBuf| match out.iter_mut().find(|c| c.path == path) {
        Some(c) => c.from = format!("{}, {from}", c.from),
        None => out.push(Candidate { from: from.into(), path }),
    };
    if recorded.is_absolute() {
        push("recorded absolute path", recorded);
    } else {
        push("recorded path, from the current directory", recorded.clone());
        let from_parents = dataset_abs.ancestors().skip(1).map(|a| a.join(&recorded));
        let mut from_parents = from_parents.peekable();
        let first = from_parents.peek().cloned();
        if let Some(p) = from_parents.find(|p| p.is_dir()).or(first) {
            push("recorded path, from the dataset's parent folders", p);
        }
    }
    if let Some(rel) = &manifest.source_root_relative {
        push("recorded path relative to the dataset", lexical_clean(&dataset_abs.join(rel)));
    }
    if let Some(env) = std::env::var_os(ENV).filter(|v| !v.is_empty()) {
        push(ENV, PathBuf::from(env));
    }
    out
}

/// The first candidate that is a folder, or every candidate tried.
pub fn resolve(manifest: &Manifest, dataset: &Path, given: Option<&Path>) -> Result<PathBuf, Vec<Candidate>> {
    let tried = candidates(manifest, dataset, given);
    match tried.iter().find(|c| c.path.is_dir()) {
        Some(c) => Ok(c.path.clone()),
        None => Err(tried),
    }
}

/// `p` as an absolute path with `.` and `..` resolved, and symbolic links resolved in the
/// part that exists.
pub fn absolute_clean(p: &Path) -> PathBuf {
    let abs = lexical_clean(&std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()));
    // Canonicalize the longest existing ancestor; keep the rest as written.
    for a in abs.ancestors() {
        if let Ok(c) = a.canonicalize() {
            let rest = abs.strip_prefix(a).expect("an ancestor is a prefix");
            return if rest.as_os_str().is_empty() { c } else { c.join(rest) };
        }
    }
    abs
}

/// `p` with `.` dropped and `..` applied to the component before it.
fn lexical_clean(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

/// `to` relative to the folder `from` (both absolute and clean), when they share at least one
/// named folder.
fn relative(from: &Path, to: &Path) -> Option<PathBuf> {
    let (f, t): (Vec<Component>, Vec<Component>) = (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    if !f[..common].iter().any(|c| matches!(c, Component::Normal(_))) {
        return None;
    }
    let mut r = PathBuf::new();
    for _ in common..f.len() {
        r.push("..");
    }
    for c in &t[common..] {
        r.push(c);
    }
    Some(if r.as_os_str().is_empty() { PathBuf::from(".") } else { r })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_need_a_shared_named_parent() {
        let r = |a: &str, b: &str| relative(Path::new(a), Path::new(b)).map(|p| p.display().to_string());
        assert_eq!(r("/work/demo/dataset", "/work/demo/raw").as_deref(), Some("../raw"));
        assert_eq!(r("/work/demo/runs/ds", "/work/demo/raw").as_deref(), Some("../../raw"));
        assert_eq!(r("/work/raw/ds", "/work/raw").as_deref(), Some(".."));
        assert_eq!(r("/a/ds", "/b/raw"), None, "only the filesystem root in common");
    }

    #[test]
    fn recorded_paths_are_absolute_and_relocated() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().canonicalize().unwrap();
        std::fs::create_dir_all(base.join("x/raw")).unwrap();
        let (abs, rel) = record(&base.join("x/./raw"), &base.join("x/ds"), None);
        assert_eq!((abs, rel.as_deref()), (base.join("x/raw").display().to_string(), Some("../raw")));
        // Converted inside EVAL.partial: recorded as under EVAL.
        std::fs::create_dir_all(base.join("EVAL.partial/s/raw")).unwrap();
        let reloc = (base.join("EVAL.partial"), base.join("EVAL"));
        let (abs, rel) = record(&base.join("EVAL.partial/s/raw"), &base.join("EVAL.partial/s/dataset"), Some(&reloc));
        assert_eq!((abs, rel.as_deref()), (base.join("EVAL/s/raw").display().to_string(), Some("../raw")));
        assert_eq!(lexical_clean(Path::new("/a/b/../c/./d")), PathBuf::from("/a/c/d"));
    }
}
