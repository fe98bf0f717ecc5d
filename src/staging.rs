//! Output folders that never look complete before they are: work goes into
//! `<out>.partial`, which replaces `<out>` by a rename only when everything is written.

use std::path::{Path, PathBuf};

/// A `<out>.partial` folder being filled.
#[derive(Debug)]
pub struct Staging {
    pub tmp: PathBuf,
    out: PathBuf,
}

impl Staging {
    /// The staging folder of `out`.
    pub fn partial_path(out: &Path) -> PathBuf {
        let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        out.with_file_name(format!("{name}.partial"))
    }

    /// Starts afresh: removes a stale staging folder and creates an empty one.
    pub fn begin(out: &Path) -> std::io::Result<Self> {
        let tmp = Self::partial_path(out);
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir_all(&tmp)?;
        Ok(Staging { tmp, out: out.to_path_buf() })
    }

    /// Continues in an existing staging folder (an interrupted run), or starts afresh.
    pub fn resume(out: &Path) -> std::io::Result<Self> {
        let tmp = Self::partial_path(out);
        std::fs::create_dir_all(&tmp)?;
        Ok(Staging { tmp, out: out.to_path_buf() })
    }

    /// Replaces `out` (if any) with the finished staging folder.
    pub fn finish(self) -> std::io::Result<()> {
        if self.out.exists() {
            std::fs::remove_dir_all(&self.out)?;
        }
        std::fs::rename(&self.tmp, &self.out)
    }

    /// Drops the staging folder (a run that must not leave anything behind).
    pub fn abandon(self) -> std::io::Result<()> {
        std::fs::remove_dir_all(&self.tmp)
    }
}

/// The output errors every stage shares: an output that exists without `--force`, and a
/// failed read or write, with the path.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{0} exists; pass --force to replace it")]
    Exists(PathBuf),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Maps an I/O error to [`OutputError::Io`] at `path`.
pub fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Io { path, source }
}

/// Refuses an existing output unless it may be replaced.
pub fn refuse_existing(out: &Path, force: bool) -> Result<(), OutputError> {
    if out.exists() && !force {
        return Err(OutputError::Exists(out.to_path_buf()));
    }
    Ok(())
}
