//! Output folders that never look complete before they are: work goes into
//! `<out>.partial`, which replaces `<out>` by a rename only when everything is written.
//! [`Staging::start`] is how every stage begins its output: it refuses an existing output
//! without `--force`, and either starts afresh or continues an interrupted run.

use crate::error::{io_at, CommonError, ParamError};
use std::path::{Path, PathBuf};

/// How a run treats an interrupted run's `<out>.partial`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume<'a> {
    /// Start afresh.
    No,
    /// Continue in `<out>.partial` when there is one, else start afresh.
    IfInterrupted,
    /// Continue an interrupted run: `<out>.partial` must hold `marker`.
    Required { marker: &'a str },
}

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

    /// Starts the output `out`: refused when it exists unless `force`; then, as `resume`
    /// says, afresh (a stale `<out>.partial` is removed) or continuing an interrupted run in
    /// its `<out>.partial`.
    pub fn start(out: &Path, force: bool, resume: Resume<'_>) -> Result<Self, CommonError> {
        refuse_existing(out, force)?;
        let tmp = Self::partial_path(out);
        match resume {
            Resume::No if tmp.exists() => std::fs::remove_dir_all(&tmp).map_err(io_at(&tmp))?,
            Resume::Required { marker } if !tmp.join(marker).is_file() => {
                return Err(CommonError::NothingToResume { path: tmp, marker: marker.to_string() })
            }
            _ => {}
        }
        std::fs::create_dir_all(&tmp).map_err(io_at(&tmp))?;
        Ok(Staging { tmp, out: out.to_path_buf() })
    }

    /// For a resumed run: file `name` of the staging folder (written when the interrupted run
    /// started) must hold `bytes`, else parameter `field` differs from the interrupted run's.
    pub fn ensure_unchanged(&self, name: &str, bytes: &[u8], field: &str) -> Result<(), ParamError> {
        let path = self.tmp.join(name);
        if std::fs::read(&path).ok().as_deref() == Some(bytes) {
            Ok(())
        } else {
            Err(ParamError::new(field, format!("differs from the interrupted run's {}", path.display())))
        }
    }

    /// Replaces `out` (if any) with the finished staging folder.
    pub fn finish(self) -> Result<(), CommonError> {
        if self.out.exists() {
            std::fs::remove_dir_all(&self.out).map_err(io_at(&self.out))?;
        }
        std::fs::rename(&self.tmp, &self.out).map_err(io_at(&self.out))
    }

    /// Drops the staging folder (a run that must not leave anything behind).
    pub fn abandon(self) -> Result<(), CommonError> {
        std::fs::remove_dir_all(&self.tmp).map_err(io_at(&self.tmp))
    }
}

/// Refuses an existing output (a folder or a file) unless it may be replaced.
pub fn refuse_existing(out: &Path, force: bool) -> Result<(), CommonError> {
    if out.exists() && !force {
        return Err(CommonError::Exists(out.to_path_buf()));
    }
    Ok(())
}
