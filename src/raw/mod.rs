//! The raw PDD format (`pdd-raw/1`): serde types for `route.json`, the per-frame
//! annotations and the driver profiles, plus the directory layout helpers.
//!
//! These types are the single definition of the on-disk raw format; `synth` writes them
//! and the converter reads them. Units follow CARLA: metres, m/s, degrees, CARLA world
//! frame (left-handed: x forward, y right, z up; yaw grows clockwise seen from above).
//! Unknown keys are kept in `extra` maps, so newer recordings round-trip.

pub mod extra;
pub mod frame;
pub mod layout;
pub mod metric;
pub mod profile;
pub mod route;
pub mod route_file;

pub use frame::{Actor, ActorTransform, Control, ExpertControl, FrameAnno, FrontVehicleInfo, LaneInfo, Rotation, StopSign, TrafficLight, Xyz};
pub use layout::{RawLayout, SYNTH_TRUTH_FILE};
pub use profile::ProfileFile;
pub use route::{Camera, RouteMeta, HAS_IMAGES_KEY, RAW_FORMAT};
