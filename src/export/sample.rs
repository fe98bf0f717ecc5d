//! One exported sample: a window of K frames of one route with its metadata.

use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Meta {
    pub driver_id: String,
    pub route_id: String,
    pub split: String,
    pub scenario: String,
    pub scenario_type: String,
    pub frames: Vec<i64>,
    pub timestamps_s: Vec<f64>,
    pub profile_text: Option<String>,
}

#[derive(Debug, Clone)]
pub enum Images {
    /// One JPEG per frame.
    Jpeg(Vec<Vec<u8>>),
    /// Packed RGB thumbnails of the K frames, (K, H, W, 3).
    Thumbs { width: usize, height: usize, data: Vec<u8> },
}

#[derive(Debug, Clone)]
pub struct Sample {
    /// `{driver}_{route}_{first frame:06}`, with no dots (WebDataset splits keys at dots).
    pub key: String,
    pub meta: Meta,
    /// Per feature group ([`super::features::GROUPS`]), row-major (K, columns) values.
    pub groups: Vec<Vec<f32>>,
    pub images: Images,
    /// The driver's user embedding, when export is given one.
    pub z_p: Option<Vec<f32>>,
    /// Augmented (throttle, brake, steer) per frame, (K, 3), NaN where a frame has none.
    pub aug_action: Option<Vec<f32>>,
}

impl Sample {
    /// Bytes of payload, for shard-size accounting.
    pub fn payload_bytes(&self) -> usize {
        let img = match &self.images {
            Images::Jpeg(v) => v.iter().map(Vec::len).sum(),
            Images::Thumbs { data, .. } => data.len(),
        };
        img + self.groups.iter().map(|g| 4 * g.len()).sum::<usize>() + 512
    }
}
