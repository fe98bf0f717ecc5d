//! Arrow schemas and record batches of the dataset tables. Column names are a public
//! contract (see `schema/README.md`); units are in the names.

use crate::record::{ActorRecord, FrameRecord, SignalRecord};
use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int64Array, StringArray};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use std::sync::Arc;

/// A column: its name, whether it may be null, and how to take it from a record.
enum Col<R> {
    F64(&'static str, fn(&R) -> f64),
    OptF64(&'static str, fn(&R) -> Option<f64>),
    I64(&'static str, fn(&R) -> i64),
    OptI64(&'static str, fn(&R) -> Option<i64>),
    Bool(&'static str, fn(&R) -> bool),
    OptBool(&'static str, fn(&R) -> Option<bool>),
    Str(&'static str, fn(&R) -> &str),
    OptStr(&'static str, fn(&R) -> Option<&str>),
}

impl<R> Col<R> {
    fn field(&self) -> Field {
        match self {
            Col::F64(n, _) => Field::new(*n, DataType::Float64, false),
            Col::OptF64(n, _) => Field::new(*n, DataType::Float64, true),
            Col::I64(n, _) => Field::new(*n, DataType::Int64, false),
            Col::OptI64(n, _) => Field::new(*n, DataType::Int64, true),
            Col::Bool(n, _) => Field::new(*n, DataType::Boolean, false),
            Col::OptBool(n, _) => Field::new(*n, DataType::Boolean, true),
            Col::Str(n, _) => Field::new(*n, DataType::Utf8, false),
            Col::OptStr(n, _) => Field::new(*n, DataType::Utf8, true),
        }
    }

    fn array(&self, rows: &[R]) -> ArrayRef {
        match self {
            Col::F64(_, f) => Arc::new(Float64Array::from_iter_values(rows.iter().map(f))),
            Col::OptF64(_, f) => Arc::new(rows.iter().map(f).collect::<Float64Array>()),
            Col::I64(_, f) => Arc::new(Int64Array::from_iter_values(rows.iter().map(f))),
            Col::OptI64(_, f) => Arc::new(rows.iter().map(f).collect::<Int64Array>()),
            Col::Bool(_, f) => Arc::new(rows.iter().map(|r| Some(f(r))).collect::<BooleanArray>()),
            Col::OptBool(_, f) => Arc::new(rows.iter().map(f).collect::<BooleanArray>()),
            Col::Str(_, f) => Arc::new(rows.iter().map(|r| Some(f(r))).collect::<StringArray>()),
            Col::OptStr(_, f) => Arc::new(rows.iter().map(f).collect::<StringArray>()),
        }
    }
}

fn build<R>(cols: &[Col<R>], rows: &[R]) -> Result<RecordBatch, arrow::error::ArrowError> {
    let schema = Arc::new(schema_of(cols));
    RecordBatch::try_new(schema, cols.iter().map(|c| c.array(rows)).collect())
}

/// Columns of `frames` stored in each partition file (driver_id and route_id are the
/// Hive partition keys, in the path).
fn frame_cols() -> Vec<Col<FrameRecord>> {
    use Col::*;
    vec![
        I64("frame", |r| r.frame),
        F64("timestamp_s", |r| r.timestamp_s),
        F64("x_m", |r| r.x_m),
        F64("y_m", |r| r.y_m),
        F64("z_m", |r| r.z_m),
        F64("roll_deg", |r| r.roll_deg),
        F64("pitch_deg", |r| r.pitch_deg),
        F64("yaw_deg", |r| r.yaw_deg),
        F64("vx_mps", |r| r.vx_mps),
        F64("vy_mps", |r| r.vy_mps),
        F64("vz_mps", |r| r.vz_mps),
        F64("speed_mps", |r| r.speed_mps),
        F64("ax_mps2", |r| r.ax_mps2),
        F64("ay_mps2", |r| r.ay_mps2),
        F64("az_mps2", |r| r.az_mps2),
        F64("accel_lon_mps2", |r| r.accel_lon_mps2),
        F64("accel_lat_mps2", |r| r.accel_lat_mps2),
        F64("yaw_rate_dps", |r| r.yaw_rate_dps),
        OptF64("throttle", |r| r.throttle),
        OptF64("brake", |r| r.brake),
        OptF64("steer", |r| r.steer),
        OptI64("gear", |r| r.gear),
        OptBool("hand_brake", |r| r.hand_brake),
        OptBool("reverse", |r| r.reverse),
        OptF64("speed_limit_kmh", |r| r.speed_limit_kmh),
        OptI64("lane_id", |r| r.lane_id),
        OptStr("lane_type", |r| r.lane_type.as_deref()),
        OptF64("lane_width_m", |r| r.lane_width_m),
        OptBool("is_junction", |r| r.is_junction),
        OptI64("lane_change_count", |r| r.lane_change_count),
        OptF64("expert_throttle", |r| r.expert_throttle),
        OptF64("expert_brake", |r| r.expert_brake),
        OptF64("expert_steer", |r| r.expert_steer),
        OptF64("expert_target_speed_mps", |r| r.expert_target_speed_mps),
        OptF64("target_point_x_m", |r| r.target_point_x_m),
        OptF64("target_point_y_m", |r| r.target_point_y_m),
        OptF64("target_point_next_x_m", |r| r.target_point_next_x_m),
        OptF64("target_point_next_y_m", |r| r.target_point_next_y_m),
        OptI64("front_vehicle_id", |r| r.front_vehicle_id),
        OptF64("front_vehicle_distance_m", |r| r.front_vehicle_distance_m),
        OptF64("front_vehicle_speed_mps", |r| r.front_vehicle_speed_mps),
        OptF64("headway_s", |r| r.headway_s),
        OptF64("ttc_s", |r| r.ttc_s),
        OptF64("speed_minus_expert_mps", |r| r.speed_minus_expert_mps),
        OptStr("image_path", |r| r.image_path.as_deref()),
        OptI64("image_width", |r| r.image_width),
        OptI64("image_height", |r| r.image_height),
        OptI64("image_bytes", |r| r.image_bytes),
        Str("extra_json", |r| &r.extra_json),
    ]
}

fn actor_cols() -> Vec<Col<ActorRecord>> {
    use Col::*;
    vec![
        I64("frame", |r| r.frame),
        I64("actor_id", |r| r.actor_id),
        Str("kind", |r| r.kind.as_str()),
        Str("type", |r| &r.type_id),
        F64("x_m", |r| r.x_m),
        F64("y_m", |r| r.y_m),
        F64("z_m", |r| r.z_m),
        F64("yaw_deg", |r| r.yaw_deg),
        F64("vx_mps", |r| r.vx_mps),
        F64("vy_mps", |r| r.vy_mps),
        F64("vz_mps", |r| r.vz_mps),
        F64("speed_mps", |r| r.speed_mps),
        F64("extent_x_m", |r| r.extent_x_m),
        F64("extent_y_m", |r| r.extent_y_m),
        F64("extent_z_m", |r| r.extent_z_m),
        F64("rel_x_m", |r| r.rel_x_m),
        F64("rel_y_m", |r| r.rel_y_m),
        F64("distance_m", |r| r.distance_m),
    ]
}

fn signal_cols() -> Vec<Col<SignalRecord>> {
    use Col::*;
    vec![
        I64("frame", |r| r.frame),
        I64("signal_id", |r| r.signal_id),
        Str("kind", |r| r.kind),
        OptStr("state", |r| r.state.as_deref()),
        F64("x_m", |r| r.x_m),
        F64("y_m", |r| r.y_m),
        F64("z_m", |r| r.z_m),
        F64("distance_m", |r| r.distance_m),
        Bool("affects_ego", |r| r.affects_ego),
    ]
}

fn schema_of<R>(cols: &[Col<R>]) -> Schema {
    Schema::new(cols.iter().map(Col::field).collect::<Vec<_>>())
}

/// The schema of a partitioned table's files (`frames`, `actors`, `signals`), for checks.
pub fn table_schema(table: &str) -> Option<Schema> {
    match table {
        "frames" => Some(schema_of(&frame_cols())),
        "actors" => Some(schema_of(&actor_cols())),
        "signals" => Some(schema_of(&signal_cols())),
        _ => None,
    }
}

pub fn frames_batch(rows: &[FrameRecord]) -> Result<RecordBatch, arrow::error::ArrowError> {
    build(&frame_cols(), rows)
}

pub fn actors_batch(rows: &[ActorRecord]) -> Result<RecordBatch, arrow::error::ArrowError> {
    build(&actor_cols(), rows)
}

pub fn signals_batch(rows: &[SignalRecord]) -> Result<RecordBatch, arrow::error::ArrowError> {
    build(&signal_cols(), rows)
}

/// One row of `routes.parquet`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RouteRow {
    pub driver_id: String,
    pub route_id: String,
    /// Null for a roll-out whose scenario is unknown (a `dmw-metric` run without route.json,
    /// `--scenario` or `--routes`).
    pub scenario: Option<String>,
    pub scenario_type: Option<String>,
    pub town: Option<String>,
    pub weather: Option<String>,
    pub fps: f64,
    pub n_frames: i64,
    pub duration_s: f64,
    pub camera_width: Option<i64>,
    pub camera_height: Option<i64>,
    pub camera_fov_deg: Option<f64>,
    pub source_path: String,
    /// Where the actions come from: `logged`, `derived` (`--derive-actions`), `none` or `partial`.
    pub action_source: String,
    /// Where `fps` came from: `stated` (route.json), `inferred` (the log's motion) or `assumed`.
    pub fps_source: String,
    /// The logged rate where `--resample` changed it.
    pub source_fps: Option<f64>,
    /// Box and image file n hold step n x these (release runs that have such files).
    pub box_stride: Option<i64>,
    pub image_stride: Option<i64>,
    /// The ego's bounding-box half extents, where the log or its ego boxes give them.
    pub ego_extent_m: Option<[f64; 3]>,
    /// The leaderboard's record of the route, where the recording carries one (`pdm-lite`).
    pub logged_status: Option<String>,
    pub logged_driving_score: Option<f64>,
    pub logged_route_completion_pct: Option<f64>,
    pub logged_infraction_penalty: Option<f64>,
}

pub fn routes_batch(rows: &[RouteRow]) -> Result<RecordBatch, arrow::error::ArrowError> {
    use Col::*;
    let cols: Vec<Col<RouteRow>> = vec![
        Str("driver_id", |r| &r.driver_id),
        Str("route_id", |r| &r.route_id),
        OptStr("scenario", |r| r.scenario.as_deref()),
        OptStr("scenario_type", |r| r.scenario_type.as_deref()),
        OptStr("town", |r| r.town.as_deref()),
        OptStr("weather", |r| r.weather.as_deref()),
        F64("fps", |r| r.fps),
        I64("n_frames", |r| r.n_frames),
        F64("duration_s", |r| r.duration_s),
        OptI64("camera_width", |r| r.camera_width),
        OptI64("camera_height", |r| r.camera_height),
        OptF64("camera_fov_deg", |r| r.camera_fov_deg),
        Str("source_path", |r| &r.source_path),
        Str("action_source", |r| &r.action_source),
        Str("fps_source", |r| &r.fps_source),
        OptF64("source_fps", |r| r.source_fps),
        OptI64("box_stride", |r| r.box_stride),
        OptI64("image_stride", |r| r.image_stride),
        OptF64("ego_extent_x_m", |r| r.ego_extent_m.map(|e| e[0])),
        OptF64("ego_extent_y_m", |r| r.ego_extent_m.map(|e| e[1])),
        OptF64("ego_extent_z_m", |r| r.ego_extent_m.map(|e| e[2])),
        OptStr("logged_status", |r| r.logged_status.as_deref()),
        OptF64("logged_driving_score", |r| r.logged_driving_score),
        OptF64("logged_route_completion_pct", |r| r.logged_route_completion_pct),
        OptF64("logged_infraction_penalty", |r| r.logged_infraction_penalty),
    ];
    build(&cols, rows)
}

/// One row of the `images` table (thumbnails or embedded JPEG bytes).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageRow {
    pub frame: i64,
    pub width: i64,
    pub height: i64,
    pub data: Vec<u8>,
}

/// `images/...`: `thumbnail_rgb` (packed RGB, u8) or `jpeg` (the original file).
pub fn images_batch(rows: &[ImageRow], data_column: &str) -> Result<RecordBatch, arrow::error::ArrowError> {
    let schema = Arc::new(Schema::new(vec![
        Field::new("frame", DataType::Int64, false),
        Field::new("width", DataType::Int64, false),
        Field::new("height", DataType::Int64, false),
        Field::new(data_column, DataType::Binary, false),
    ]));
    let cols: Vec<ArrayRef> = vec![
        Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.frame))),
        Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.width))),
        Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.height))),
        Arc::new(arrow::array::BinaryArray::from_iter_values(rows.iter().map(|r| r.data.as_slice()))),
    ];
    RecordBatch::try_new(schema, cols)
}
