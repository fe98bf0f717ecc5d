//! Reading a source file once: its bytes, or only their beginning, together with the size
//! and modification time of the open file. The resume fingerprint ([`super::progress`])
//! reuses these stamps, so a fresh conversion does not stat every file a second time.

use std::io::Read;
use std::path::Path;

/// Size and modification time of a file, as the fingerprint records them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub len: u64,
    /// Nanoseconds since the Unix epoch; 0 where the platform gives none.
    pub mtime_ns: u128,
}

impl Stamp {
    pub fn of(m: &std::fs::Metadata) -> Self {
        let mtime_ns = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok()).map_or(0, |d| d.as_nanos());
        Stamp { len: m.len(), mtime_ns }
    }
}

/// The stamp of `path` (following symlinks), if it can be read.
pub fn stat(path: &Path) -> Option<Stamp> {
    std::fs::metadata(path).ok().map(|m| Stamp::of(&m))
}

/// Reads the first `max` bytes of `path` (all of it when shorter) into `buf`, replacing its
/// contents, and returns the file's stamp: one open, one fstat and one read for a file that
/// fits. A reader reuses one buffer for all its files.
pub fn read_into(path: &Path, max: u64, buf: &mut Vec<u8>) -> std::io::Result<Stamp> {
    let file = std::fs::File::open(path)?;
    let stamp = Stamp::of(&file.metadata()?);
    let want = stamp.len.min(max);
    buf.clear();
    buf.reserve(usize::try_from(want).unwrap_or(0));
    // `take` stops at `want` without the extra read that would confirm the end of file.
    (&file).take(want).read_to_end(buf)?;
    Ok(stamp)
}

/// Every byte of `path` and its stamp.
pub fn read_all(path: &Path) -> std::io::Result<(Vec<u8>, Stamp)> {
    let mut buf = Vec::new();
    let stamp = read_into(path, u64::MAX, &mut buf)?;
    Ok((buf, stamp))
}

/// Names in a folder, sorted, each with whether it is a symlink (from the listing itself,
/// without a stat per file).
pub fn list_with_links(dir: &Path) -> std::io::Result<Vec<(String, bool)>> {
    let mut v: Vec<(String, bool)> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.file_type().is_ok_and(|t| t.is_symlink())))
        .collect();
    v.sort();
    Ok(v)
}

/// What a reader learnt about a route folder's files while reading it: the names in
/// `anno/` and `rgb/` (sorted) and, at the same index, the stamps of the files it opened.
#[derive(Debug, Clone, Default)]
pub struct SourceFiles {
    pub route_json: Option<Stamp>,
    pub anno: Vec<String>,
    pub rgb: Vec<String>,
    pub anno_stamps: Vec<Option<Stamp>>,
    pub rgb_stamps: Vec<Option<Stamp>>,
}
