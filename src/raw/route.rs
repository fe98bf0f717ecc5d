//! `route.json`: metadata of one (driver, route) recording.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The format tag every `route.json` carries.
pub const RAW_FORMAT: &str = "pdd-raw/1";

/// The optional `route.json` key that says whether the recording has camera images
/// (`rgb/NNNN.jpg`); `false` for recordings without a camera, such as policy roll-outs.
/// Absent means true.
pub const HAS_IMAGES_KEY: &str = "has_images";

/// Front camera intrinsics of a recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Horizontal field of view in degrees.
    pub fov_deg: f64,
}

/// Contents of `routes/<driver_id>/<route_id>/route.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteMeta {
    /// Always [`RAW_FORMAT`].
    pub format: String,
    pub driver_id: String,
    pub route_id: String,
    /// CARLA scenario name, e.g. `ConstructionObstacle`.
    pub scenario: String,
    /// One of `overtaking`, `merging`, `emergency_brake`, `traffic_sign`.
    pub scenario_type: String,
    pub town: String,
    pub weather: String,
    /// Logging rate in frames per second (5.0 in PDD).
    pub fps: f64,
    pub camera: Camera,
    /// Keys this version does not know; kept verbatim.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}
