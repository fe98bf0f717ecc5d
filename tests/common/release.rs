//! Release-shaped recordings written the way the public loggers write them (DMW's
//! `get_metric_info`, carla_garage's and PDM-Lite's `data_agent.py`): a metric log keyed by
//! step from "1", one entry per 20 Hz CARLA tick, without a timestamp or a control key; box
//! files every `save_every` steps as gzipped JSON lists with 4-digit names (`step // save_every`,
//! or the step itself on purpose), an ego box with extent, speed and brake, a car 10 m ahead,
//! and optionally static boxes, a weather and a landmark box; images as unpadded `{step}.png`
//! every `save_every` steps.

use serde_json::{json, Value};
use std::path::Path;

/// The ego's x position at step `s` (m): it accelerates from rest at 4 m/s² along +x at
/// y = 50, so its speed is 0.2 x step at 20 Hz.
pub fn ego_x(s: i64) -> f64 {
    100.0 + 0.1 * (s * s) as f64 / 20.0
}

/// How box and image files are numbered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Names {
    /// `step // save_every`, as carla_garage and PDM-Lite write them.
    Saved,
    /// The step itself.
    Step,
}

/// One run folder to write.
pub struct Run {
    pub steps: i64,
    pub save_every: i64,
    pub boxes: Names,
    /// Where images are written (None: no `images/`).
    pub images: Option<Names>,
    /// The ego box's speed at a step (the log's is 0.2 x step).
    pub ego_speed: fn(i64) -> f64,
    /// The ego box's brake.
    pub ego_brake: f64,
    /// World (x, y) of `static_car` boxes (half extents 2.0 x 1.0 x 0.8).
    pub statics: Vec<[f64; 2]>,
    /// Adds a `weather` and a `landmark` box to every box file.
    pub weather_and_landmark: bool,
    /// Writes box files the other accepted way: plain `.json` with 6-digit names, each an
    /// object `{"boxes": [...]}`.
    pub plain_box_objects: bool,
}

impl Default for Run {
    fn default() -> Self {
        Run {
            steps: 60,
            save_every: 5,
            boxes: Names::Saved,
            images: None,
            ego_speed: |s| 0.2 * s as f64,
            ego_brake: 0.25,
            statics: Vec::new(),
            weather_and_landmark: false,
            plain_box_objects: false,
        }
    }
}

impl Run {
    /// Writes the run into `dir` (`.../driver_XX/data/<Scenario>`).
    pub fn write(&self, dir: &Path) {
        for sub in ["metric", "boxes"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        let log: serde_json::Map<String, Value> = (1..=self.steps)
            .map(|s| {
                let v = 0.2 * s as f64;
                let step = json!({
                    "acceleration": [4.0, 0.0, 0.0], "angular_velocity": [0.0, 0.0, 0.0],
                    "forward_vector": [1.0, 0.0, 0.0], "right_vector": [0.0, 1.0, 0.0],
                    "location": [ego_x(s), 50.0, 0.5], "rotation": [0.0, 0.0, 0.0], "velocity": [v, 0.0, 0.0], "speed": v,
                    "speed_limit": 50.0, "lane_change_count": 0,
                    "lane_info": {"lane_id": -1, "lane_type": "Driving", "lane_width": 3.5, "is_junction": false},
                    "distance_to_front_vehicle": -1.0, "front_vehicle_info": null, "other_vehicles": []
                });
                (s.to_string(), step)
            })
            .collect();
        std::fs::write(dir.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(log)).unwrap()).unwrap();
        let name = |names: Names, step: i64| if names == Names::Saved { step / self.save_every } else { step };
        for step in (0..=self.steps).step_by(self.save_every as usize) {
            let mut boxes = vec![
                json!({"class": "ego_car", "extent": [2.4, 1.0, 0.8], "position": [0.0, 0.0, 0.0], "yaw": 0.0, "num_points": -1,
                       "distance": -1, "speed": (self.ego_speed)(step), "brake": self.ego_brake, "id": 0}),
                json!({"class": "car", "extent": [2.0, 0.9, 0.7], "position": [10.0, 0.0, 0.0], "yaw": 0.0, "num_points": 40,
                       "distance": 10.0, "speed": 3.0, "brake": 0.0, "id": 42}),
            ];
            for (i, [x, y]) in self.statics.iter().enumerate() {
                let rel = [x - ego_x(step), y - 50.0, 0.0];
                boxes.push(json!({"class": "static_car", "extent": [2.0, 1.0, 0.8], "position": rel, "yaw": 0.0,
                                  "num_points": 10, "distance": (rel[0] * rel[0] + rel[1] * rel[1]).sqrt(), "id": 900 + i}));
            }
            if self.weather_and_landmark {
                boxes.push(json!({"class": "weather", "cloudiness": 10.0, "precipitation": 0.0, "sun_altitude_angle": 45.0}));
                boxes.push(json!({"class": "landmark", "name": "Speed_50", "position": [30.0, 4.0, 0.0], "id": 7001}));
            }
            let n = name(self.boxes, step);
            if self.plain_box_objects {
                std::fs::write(dir.join("boxes").join(format!("{n:06}.json")), serde_json::to_vec(&json!({"boxes": boxes})).unwrap()).unwrap();
            } else {
                let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
                std::io::Write::write_all(&mut gz, &serde_json::to_vec(&Value::Array(boxes)).unwrap()).unwrap();
                std::fs::write(dir.join("boxes").join(format!("{n:04}.json.gz")), gz.finish().unwrap()).unwrap();
            }
            if let Some(names) = self.images {
                std::fs::create_dir_all(dir.join("images")).unwrap();
                let shade = (step % 256) as u8;
                let img = image::RgbImage::from_pixel(16, 8, image::Rgb([shade, 100, 200]));
                img.save(dir.join("images").join(format!("{}.png", name(names, step)))).unwrap();
            }
        }
    }
}
