//! A route folder of expert training data written the way carla_garage's autopilot and data
//! agent write it: every 5th 20 Hz tick (4 Hz), `measurements/%04d.json.gz` (`pos_global`,
//! `theta`, `speed`, `target_speed`, ego-frame `target_point`s, the expert's `steer`,
//! `throttle` and the bools `brake` and `control_brake`, `junction`, `ego_matrix`, ...),
//! `boxes/%04d.json.gz` (the ego box and a car 10 m ahead), `rgb/%04d.jpg` and
//! `results.json.gz` (the leaderboard's route record).

use serde_json::{json, Value};
use std::path::Path;

/// The heading of the straight road (rad).
pub const YAW: f64 = 0.3;

/// Distance driven by measurement n (m): 4 m/s² from rest, measurements 0.25 s apart.
pub fn s_of(n: i64) -> f64 {
    (n * n) as f64 / 8.0
}

/// World (x, y) at measurement n.
pub fn xy(n: i64) -> [f64; 2] {
    [100.0 + YAW.cos() * s_of(n), 50.0 + YAW.sin() * s_of(n)]
}

fn gz(path: &Path, v: &Value) {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut e, &serde_json::to_vec(v).unwrap()).unwrap();
    std::fs::write(path, e.finish().unwrap()).unwrap();
}

/// Writes `count` measurements into route folder `dir`; the expert brakes (`control_brake`)
/// from measurement `brake_from` on.
pub fn write(dir: &Path, count: i64, brake_from: i64) {
    for sub in ["measurements", "boxes", "rgb"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let (c, s) = (YAW.cos(), YAW.sin());
    for n in 0..count {
        let [x, y] = xy(n);
        let braking = n >= brake_from;
        let m = json!({
            "pos_global": [x, y], "theta": YAW, "speed": n as f64, "target_speed": 8.0,
            "target_point": [30.0, 0.5], "target_point_next": [60.0, 1.0], "command": 4, "next_command": 4,
            "aim_wp": [5.0, 0.0], "route": [[1.0, 0.0], [2.0, 0.0]],
            "steer": 0.01, "throttle": if braking { 0.0 } else { 0.6 }, "brake": false, "control_brake": braking,
            "junction": false, "vehicle_hazard": false, "light_hazard": false, "walker_hazard": false,
            "stop_sign_hazard": false, "stop_sign_close": false, "walker_close": false, "angle": 0.0,
            "augmentation_translation": 0.0, "augmentation_rotation": 0.0,
            "ego_matrix": [[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.3], [0.0, 0.0, 0.0, 1.0]]
        });
        gz(&dir.join("measurements").join(format!("{n:04}.json.gz")), &m);
        let boxes = json!([
            {"class": "ego_car", "extent": [2.45, 1.05, 0.75], "position": [0.0, 0.0, 0.0], "yaw": 0.0, "num_points": -1,
             "distance": -1, "speed": n as f64, "brake": if braking { 1.0 } else { 0.0 }, "id": 1},
            {"class": "car", "extent": [2.0, 0.9, 0.7], "position": [10.0, 0.0, 0.0], "yaw": 0.0, "num_points": 40,
             "distance": 10.0, "speed": 3.0, "brake": 0.0, "id": 42}
        ]);
        gz(&dir.join("boxes").join(format!("{n:04}.json.gz")), &boxes);
        let img = image::RgbImage::from_pixel(16, 8, image::Rgb([(n * 10 % 256) as u8, 90, 30]));
        img.save(dir.join("rgb").join(format!("{n:04}.jpg"))).unwrap();
    }
    let results = json!({"index": 0, "route_id": "RouteScenario_0", "status": "Completed",
        "infractions": {"collisions_vehicle": []}, "scores": {"score_route": 100.0, "score_penalty": 0.8, "score_composed": 80.0},
        "meta": {"route_length": 120.0}, "num_infractions": 1});
    gz(&dir.join("results.json.gz"), &results);
}
