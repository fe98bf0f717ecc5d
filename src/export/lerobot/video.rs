//! The camera as MP4 videos for `--images video`: the frames of consecutive episodes are
//! encoded into `videos/observation.images.front/chunk-CCC/file-FFF.mp4` by an `ffmpeg`
//! process (found as `PDD_FFMPEG` or `ffmpeg` on PATH; H.264 through libx264, yuv420p, a
//! keyframe every 2 frames as LeRobot's own encoder sets it, at the dataset's fps, bit-exact
//! and single-threaded so the same frames give the same bytes). A file is closed at the end of
//! an episode once the images fed to it pass the bound (so the video itself, smaller than its
//! JPEGs, stays under it); an episode's frames start at `from_timestamp` in its file.

use super::data::{chunk_file, next_file};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// What LeRobot records of the videos in info.json (`features[key].info`).
pub const CODEC: &str = "h264";
pub const PIX_FMT: &str = "yuv420p";
pub const GOP: u32 = 2;

/// The ffmpeg to run: `PDD_FFMPEG`, or `ffmpeg` on PATH; an error saying what to install.
pub fn find_ffmpeg() -> Result<PathBuf, String> {
    let candidate = std::env::var_os("PDD_FFMPEG").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("ffmpeg"));
    let ok = Command::new(&candidate)
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .map(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("libx264"));
    match ok {
        Ok(true) => Ok(candidate),
        Ok(false) => Err(format!("{} has no libx264 encoder", candidate.display())),
        Err(e) => {
            Err(format!("`--images video` runs ffmpeg with libx264 (`apt-get install ffmpeg`, or PDD_FFMPEG=PATH): {}: {e}", candidate.display()))
        }
    }
}

struct Open {
    child: Child,
    stdin: ChildStdin,
    file: String,
    frames: u64,
    fed: u64,
}

/// Where an episode's frames went.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Placed {
    pub chunk: usize,
    pub file: usize,
    pub from_timestamp: f64,
    pub to_timestamp: f64,
}

/// Writes the episodes' frames into video files of bounded size.
pub struct VideoWriter {
    root: PathBuf,
    dir: String,
    ffmpeg: PathBuf,
    fps: u32,
    limit: u64,
    open: Option<Open>,
    at: (usize, usize),
    pub files: Vec<String>,
}

impl VideoWriter {
    /// Videos of feature `key` under `root`, from JPEG images (the originals: `--images
    /// video` reads no thumbnails).
    pub fn new(root: &Path, key: &str, ffmpeg: PathBuf, fps: u32, limit_bytes: u64) -> Self {
        VideoWriter {
            root: root.to_path_buf(),
            dir: format!("videos/{key}"),
            ffmpeg,
            fps,
            limit: limit_bytes,
            open: None,
            at: (0, 0),
            files: Vec::new(),
        }
    }

    fn start(&mut self) -> std::io::Result<()> {
        let file = chunk_file(&self.dir, self.at.0, self.at.1).replace(".parquet", ".mp4");
        let path = self.root.join(&file);
        std::fs::create_dir_all(path.parent().expect("a chunk folder"))?;
        let fps = self.fps.to_string();
        let gop = GOP.to_string();
        let mut child = Command::new(&self.ffmpeg)
            .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-f", "image2pipe", "-c:v", "mjpeg", "-framerate", &fps, "-i", "-"])
            .args(["-c:v", "libx264", "-pix_fmt", PIX_FMT, "-g", &gop, "-crf", "23", "-preset", "veryfast", "-threads", "1"])
            .args(["-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1", "-y"])
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()?;
        let stdin = child.stdin.take().expect("a piped stdin");
        self.open = Some(Open { child, stdin, file, frames: 0, fed: 0 });
        Ok(())
    }

    /// Encodes an episode's frames (JPEG files, one per frame).
    pub fn write(&mut self, images: &[Vec<u8>]) -> std::io::Result<Placed> {
        if self.open.is_none() {
            self.start()?;
        }
        let o = self.open.as_mut().expect("an open video");
        let from = o.frames as f64 / self.fps as f64;
        for img in images {
            if let Err(e) = o.stdin.write_all(img) {
                let _ = self.close();
                return Err(e);
            }
            o.fed += img.len() as u64;
        }
        o.frames += images.len() as u64;
        let placed = Placed { chunk: self.at.0, file: self.at.1, from_timestamp: from, to_timestamp: o.frames as f64 / self.fps as f64 };
        if o.fed >= self.limit {
            self.close()?;
        }
        Ok(placed)
    }

    /// Ends the open file's ffmpeg; its error output on failure.
    fn close(&mut self) -> std::io::Result<()> {
        if let Some(o) = self.open.take() {
            drop(o.stdin);
            let out = o.child.wait_with_output()?;
            if !out.status.success() {
                return Err(std::io::Error::other(format!("ffmpeg writing {}: {}", o.file, String::from_utf8_lossy(&out.stderr).trim())));
            }
            self.files.push(o.file);
            self.at = next_file(self.at);
        }
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<Vec<String>> {
        self.close()?;
        Ok(std::mem::take(&mut self.files))
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if let Some(mut o) = self.open.take() {
            let _ = o.child.kill();
            let _ = o.child.wait();
        }
    }
}
