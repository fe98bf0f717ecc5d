//! Parameters of `pdd synth`, with their documented defaults, and their validation.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What `pdd synth` generates. Defaults give the embedded demo dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthParams {
    /// Output raw PDD root (default `pdd-raw`).
    pub out: PathBuf,
    /// Number of drivers (default 30, as in PDD).
    pub drivers: usize,
    /// Random seed; the same seed gives byte-identical output (default 7).
    pub seed: u64,
    /// Camera image width and height in pixels (default 256x128; PDD records 1024x512).
    pub image_width: u32,
    pub image_height: u32,
    /// Horizontal field of view of the front camera in degrees (default 110, as in PDD).
    pub fov_deg: f64,
    /// Logging rate in frames per second (default 5, as in PDD).
    pub fps: f64,
    /// Scales route lengths and so episode durations (default 1.0; tests use less).
    pub duration_scale: f64,
    /// JPEG quality 1-100 (default 85).
    pub jpeg_quality: u8,
    /// Write annotations as `.json.gz` instead of `.json` (default false).
    pub gzip: bool,
    /// Replace an existing output directory (default false).
    pub force: bool,
    /// Worker threads; 0 uses every core (default 0).
    pub jobs: usize,
}

impl Default for SynthParams {
    fn default() -> Self {
        Self {
            out: PathBuf::from("pdd-raw"),
            drivers: 30,
            seed: 7,
            image_width: 256,
            image_height: 128,
            fov_deg: 110.0,
            fps: 5.0,
            duration_scale: 1.0,
            jpeg_quality: 85,
            gzip: false,
            force: false,
            jobs: 0,
        }
    }
}

impl SynthParams {
    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<(), String> {
        let check = |ok: bool, msg: &str| if ok { Ok(()) } else { Err(msg.to_string()) };
        check((1..=999).contains(&self.drivers), "drivers must be between 1 and 999")?;
        check((16..=4096).contains(&self.image_width), "image width must be between 16 and 4096")?;
        check((16..=4096).contains(&self.image_height), "image height must be between 16 and 4096")?;
        check(self.fov_deg > 10.0 && self.fov_deg < 170.0, "fov_deg must be in (10, 170)")?;
        check(self.fps >= 1.0 && self.fps <= 50.0, "fps must be in [1, 50]")?;
        check(self.duration_scale >= 0.1 && self.duration_scale <= 5.0, "duration_scale must be in [0.1, 5]")?;
        check((1..=100).contains(&self.jpeg_quality), "jpeg_quality must be in [1, 100]")?;
        check(!self.out.as_os_str().is_empty(), "out must not be empty")?;
        Ok(())
    }

    /// Driver ids `D01`, `D02`, ... (wider when there are more than 99 drivers).
    pub fn driver_ids(&self) -> Vec<String> {
        let width = self.drivers.to_string().len().max(2);
        (1..=self.drivers).map(|i| format!("D{i:0width$}")).collect()
    }
}
