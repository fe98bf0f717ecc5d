//! What a sample holds: per-frame feature groups (each a float32 array of shape
//! (window, columns) taken from the frames table) and how index.json describes them.

use serde::Serialize;

/// A feature group: the `.npy` (or Parquet column) name and its frame columns.
pub struct Group {
    pub name: &'static str,
    pub columns: &'static [&'static str],
    pub units: &'static [&'static str],
    pub doc: &'static str,
}

pub const GROUPS: [Group; 4] = [
    Group {
        name: "ego",
        columns: &["x_m", "y_m", "yaw_deg", "speed_mps", "vx_mps", "vy_mps", "accel_lon_mps2", "accel_lat_mps2", "yaw_rate_dps"],
        units: &["m", "m", "deg", "m/s", "m/s", "m/s", "m/s^2", "m/s^2", "deg/s"],
        doc: "ego state, CARLA world frame",
    },
    Group {
        name: "action",
        columns: &["throttle", "brake", "steer"],
        units: &["1", "1", "1"],
        doc: "human controls (NaN where the source has none)",
    },
    Group {
        name: "expert",
        columns: &["expert_throttle", "expert_brake", "expert_steer", "expert_target_speed_mps"],
        units: &["1", "1", "1", "m/s"],
        doc: "PDM-Lite expert controls and target speed in the human's state",
    },
    Group {
        name: "target",
        columns: &["target_point_x_m", "target_point_y_m", "target_point_next_x_m", "target_point_next_y_m"],
        units: &["m", "m", "m", "m"],
        doc: "the next two route target points in the ego frame (x forward, y right, from the ego's location)",
    },
];

/// One feature's description in index.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureDoc {
    pub name: String,
    pub file: String,
    pub dtype: String,
    pub shape: Vec<String>,
    pub names: Vec<String>,
    pub units: Vec<String>,
    pub doc: String,
}

pub fn docs(window: usize, image_file: &str, image_dtype: &str, image_shape: Vec<String>, image_doc: &str) -> Vec<FeatureDoc> {
    let mut out: Vec<FeatureDoc> = GROUPS
        .iter()
        .map(|g| FeatureDoc {
            name: g.name.into(),
            file: format!("{}.npy", g.name),
            dtype: "float32".into(),
            shape: vec![window.to_string(), g.columns.len().to_string()],
            names: g.columns.iter().map(|s| s.to_string()).collect(),
            units: g.units.iter().map(|s| s.to_string()).collect(),
            doc: g.doc.into(),
        })
        .collect();
    out.push(FeatureDoc {
        name: "image".into(),
        file: image_file.into(),
        dtype: image_dtype.into(),
        shape: image_shape,
        names: vec![],
        units: vec![],
        doc: image_doc.into(),
    });
    out.push(FeatureDoc {
        name: "meta".into(),
        file: "json".into(),
        dtype: "json".into(),
        shape: vec![],
        names: ["driver_id", "route_id", "split", "scenario", "scenario_type", "frames", "timestamps_s", "profile_text"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        units: vec![],
        doc: "sample metadata; frames are the dataset's frame numbers".into(),
    });
    out
}

/// Descriptions of the optional inputs: the user embedding and the augmented actions.
pub fn extra_docs(window: usize, z_dim: Option<usize>, augmented: bool) -> Vec<FeatureDoc> {
    let mut out = Vec::new();
    if let Some(d) = z_dim {
        out.push(FeatureDoc {
            name: "z_p".into(),
            file: "z_p.npy".into(),
            dtype: "float32".into(),
            shape: vec![d.to_string()],
            names: vec![],
            units: vec![],
            doc: "the driver's user embedding (profile encoder)".into(),
        });
    }
    if augmented {
        out.push(FeatureDoc {
            name: "aug_action".into(),
            file: "aug_action.npy".into(),
            dtype: "float32".into(),
            shape: vec![window.to_string(), "3".into()],
            names: vec!["aug_throttle".into(), "aug_brake".into(), "aug_steer".into()],
            units: vec!["1".into(), "1".into(), "1".into()],
            doc: "counter-driver augmented actions (pdd augment; NaN where a frame has none)".into(),
        });
    }
    out
}
