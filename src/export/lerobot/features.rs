//! The columns of a LeRobot v3.0 export and how `meta/info.json` describes them: LeRobot's
//! feature keys (`observation.state`, `action`, ...), each taken from one of pdd's feature
//! groups ([`GROUPS`]) or from the episode's bookkeeping, with dtype, shape and `names`.

use crate::export::features::GROUPS;
use serde::Serialize;
use std::collections::BTreeMap;

/// The camera's feature key.
pub const IMAGE_KEY: &str = "observation.images.front";
pub const EMBEDDING_KEY: &str = "observation.user_embedding";
pub const AUGMENTED_KEY: &str = "action.augmented";

/// LeRobot's key of each of pdd's feature groups, in [`GROUPS`] order.
pub const GROUP_KEYS: [&str; 4] = ["observation.state", "action", "observation.expert_action", "observation.target_point"];

/// The dataset's own frame number and time, kept so a row can be joined back to pdd's tables
/// (LeRobot's `timestamp` is `frame_index / fps`, which differs where frames were dropped).
pub const SOURCE_FRAME_KEY: &str = "pdd.frame";
pub const SOURCE_TIME_KEY: &str = "pdd.timestamp_s";

/// One entry of info.json's `features`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feature {
    pub dtype: String,
    pub shape: Vec<usize>,
    pub names: Option<Vec<String>>,
    /// A video's encoding (`video.codec`, `video.fps`, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub info: Option<serde_json::Value>,
}

impl Feature {
    fn new(dtype: &str, shape: Vec<usize>, names: Option<Vec<String>>) -> Self {
        Feature { dtype: dtype.into(), shape, names, info: None }
    }

    fn scalar(dtype: &str) -> Self {
        Feature::new(dtype, vec![1], None)
    }

    fn vector(names: &[&str]) -> Self {
        Feature::new("float32", vec![names.len()], Some(names.iter().map(|s| s.to_string()).collect()))
    }
}

/// The optional columns of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Optional {
    /// Dimension of the user embedding, when one is exported.
    pub embedding_dim: Option<usize>,
    pub augmented: bool,
    /// The camera as videos at this fps, not images in the data files.
    pub video_fps: Option<u32>,
}

/// Every feature, by key: the image (height, width, channels), the feature groups, the
/// optional columns and LeRobot's bookkeeping columns.
pub fn features(image_hw: (usize, usize), opt: Optional) -> BTreeMap<String, Feature> {
    let mut f = BTreeMap::new();
    let (h, w) = image_hw;
    let mut image = Feature::new("image", vec![h, w, 3], Some(["height", "width", "channels"].map(String::from).to_vec()));
    if let Some(fps) = opt.video_fps {
        image.dtype = "video".into();
        image.info = Some(serde_json::json!({
            "video.height": h, "video.width": w, "video.codec": super::video::CODEC, "video.pix_fmt": super::video::PIX_FMT,
            "video.is_depth_map": false, "video.fps": fps, "video.channels": 3, "video.g": super::video::GOP, "has_audio": false
        }));
    }
    f.insert(IMAGE_KEY.into(), image);
    for (key, g) in GROUP_KEYS.iter().zip(&GROUPS) {
        f.insert(key.to_string(), Feature::vector(g.columns));
    }
    if let Some(d) = opt.embedding_dim {
        let names: Vec<String> = (0..d).map(|i| format!("z_{i}")).collect();
        f.insert(EMBEDDING_KEY.into(), Feature::new("float32", vec![d], Some(names)));
    }
    if opt.augmented {
        f.insert(AUGMENTED_KEY.into(), Feature::vector(&["aug_throttle", "aug_brake", "aug_steer"]));
    }
    f.insert(SOURCE_FRAME_KEY.into(), Feature::scalar("int64"));
    f.insert(SOURCE_TIME_KEY.into(), Feature::scalar("float64"));
    f.insert("timestamp".into(), Feature::scalar("float32"));
    for k in ["frame_index", "episode_index", "index", "task_index"] {
        f.insert(k.into(), Feature::scalar("int64"));
    }
    f
}

/// The features a data file holds: all but videos.
pub fn in_data_files(features: &BTreeMap<String, Feature>) -> impl Iterator<Item = (&String, &Feature)> {
    features.iter().filter(|(_, f)| f.dtype != "video")
}

/// The data files' features as the `datasets` library describes them in a Parquet file's
/// `huggingface` metadata (so `datasets.load_dataset("parquet")` decodes the images too).
pub fn hf_features(features: &BTreeMap<String, Feature>) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (k, f) in in_data_files(features) {
        let value = |dtype: &str| serde_json::json!({"dtype": dtype, "_type": "Value"});
        let v = match (f.dtype.as_str(), f.shape.as_slice()) {
            ("image", _) => serde_json::json!({"_type": "Image"}),
            (d, [1]) => value(d),
            (d, [n]) => serde_json::json!({"feature": value(d), "length": n, "_type": "List"}),
            (d, _) => value(d),
        };
        out.insert(k.clone(), v);
    }
    serde_json::json!({"info": {"features": out}})
}
