//! What a trained policy reads at one frame, as one plain record: the ego's motion, the road
//! (speed limit, the expert's target speed, junction, the two route target points in the ego's
//! frame), the front vehicle, the other actors around, the governing light and the pending stop
//! sign. The simulator's policy driver builds it from the scene ([`observation_of`]) and any
//! other caller (the Python package's `pdd.Policy`, a CARLA agent) from its own sensors: the
//! state features and the pursuit steer then come from here alone, so the same record gives
//! the same decision wherever it was made. Serde's shape of it is the documented observation
//! (unknown values are null).

use super::data::N_STATE;
use super::residual::{pursued, pursuit_steer, steer_towards, Pursuit};
use super::surroundings::{self, ActorView, StopMemory};
use crate::ego_state::{StateInputs, STATE};
use crate::geometry::{forward, to_local, Path};
use crate::kinematics::{VehicleParams, VehicleState};
use crate::record::ActorKind;
use crate::sim::world::ActorState;
use crate::sim::{Observation, Situation};
use crate::synth::scene::LightState;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One frame's observation. Frame conventions: positions in the ego's frame are x forward and
/// y to the right (m); velocities are in any frame in which the ego heads `yaw_rad` (the world
/// frame with the ego's world yaw, or the ego's own frame with `yaw_rad` 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyObservation {
    /// The ego's speed (m/s).
    #[serde(deserialize_with = "number")]
    pub speed_mps: f64,
    /// Longitudinal acceleration (m/s²): the simulator takes the speed's change over the last
    /// frame interval.
    #[serde(default, deserialize_with = "number")]
    pub accel_lon_mps2: f64,
    /// Lateral acceleration (m/s²): speed times yaw rate.
    #[serde(default, deserialize_with = "number")]
    pub accel_lat_mps2: f64,
    /// Yaw rate (°/s): the yaw's change over the last frame interval.
    #[serde(default, deserialize_with = "number")]
    pub yaw_rate_dps: f64,
    /// The ego's heading in the frame of the actors' velocities (rad).
    #[serde(default, deserialize_with = "number")]
    pub yaw_rad: f64,
    /// The speed limit where the ego is (km/h; null: unknown).
    #[serde(default = "nan", serialize_with = "nullable", deserialize_with = "number")]
    pub speed_limit_kmh: f64,
    /// The expert's target speed (m/s; null: unknown, as in CARLA without PDM-Lite).
    #[serde(default = "nan", serialize_with = "nullable", deserialize_with = "number")]
    pub expert_target_mps: f64,
    /// 1 in a junction, 0 outside (null: unknown).
    #[serde(default = "nan", serialize_with = "nullable", deserialize_with = "number")]
    pub is_junction: f64,
    /// The next route target point and the one after it, in the ego's frame (m).
    #[serde(serialize_with = "nullable_point", deserialize_with = "point")]
    pub target_point: [f64; 2],
    #[serde(serialize_with = "nullable_point", deserialize_with = "point")]
    pub target_point_next: [f64; 2],
    /// The same two points of the route's path moved to the ego's own offset across it (ego
    /// frame, m): where holding its lane takes the ego. The safety layer steers there while
    /// the lane the policy would move into has no gap ([`super::gap`]); null (or absent): the
    /// route target points stand in for them.
    #[serde(default = "nan_point", serialize_with = "nullable_point", deserialize_with = "point")]
    pub hold_point: [f64; 2],
    #[serde(default = "nan_point", serialize_with = "nullable_point", deserialize_with = "point")]
    pub hold_point_next: [f64; 2],
    /// The nearest vehicle ahead in the ego's lane.
    #[serde(default)]
    pub front_vehicle: Option<FrontVehicle>,
    /// The other actors (those beyond [`surroundings::RANGE_M`] are not seen).
    #[serde(default)]
    pub actors: Vec<SeenActor>,
    /// The traffic light that governs the ego, while its stop line is ahead.
    #[serde(default)]
    pub light: Option<SeenLight>,
    /// The distance to the stop line of the next stop sign the ego has not stopped for yet
    /// (m, from the ego's centre; [`surroundings::StopMemory`] keeps that account).
    #[serde(default, deserialize_with = "optional_number")]
    pub stop_sign_m: Option<f64>,
    /// From the ego's centre along the route to the end of the lane it drives in, where that
    /// lane ends and the route goes on in another (a merge, an exit; m, negative past the
    /// end); null (or absent): none, or unknown. The safety layer stops before it until the
    /// lane moved into leaves a gap ([`super::shield`]); the network does not read it.
    #[serde(default, deserialize_with = "optional_number")]
    pub lane_end_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrontVehicle {
    /// Centre-to-centre distance (m).
    pub distance_m: f64,
    /// Its speed (m/s).
    pub speed_mps: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeenActor {
    /// `vehicle`, `walker` or `static`.
    #[serde(serialize_with = "kind_name", deserialize_with = "kind")]
    pub kind: ActorKind,
    /// Its centre in the ego's frame (m, x forward, y to the right).
    pub x_m: f64,
    pub y_m: f64,
    /// Its velocity (m/s) in the frame of `yaw_rad`.
    pub vx_mps: f64,
    pub vy_mps: f64,
    /// Its full length (m).
    pub length_m: f64,
    /// Its full width (m); absent or None: [`surroundings::width_of_length_m`] stands in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeenLight {
    /// From the ego's centre to the light's stop line (m).
    pub distance_m: f64,
    /// `red`, `yellow` (or `amber`) or `green`, in any case.
    #[serde(serialize_with = "light_name", deserialize_with = "light")]
    pub state: LightState,
}

/// What the features carry from frame to frame: the last speed and yaw (accelerations, yaw
/// rate) and the stop signs the ego has stopped for.
#[derive(Debug, Clone, Default)]
pub struct Memory {
    prev: Option<(f64, f64)>,
    stops: StopMemory,
}

/// The observation of `o` as the policy reads it; `memory` is updated.
pub fn observation_of(o: &Observation<'_>, memory: &mut Memory) -> PolicyObservation {
    let scene = o.scene;
    let parts = surroundings_at(&o.state, o.s_m, scene.path(), scene.actors(), &scene.lights(), &scene.stop_signs());
    assemble(&o.state, o.dt_s, &o.situation, o.front, parts, memory)
}

/// The observation of an ego in `state` a frame interval `dt_s` after the last one, where
/// the road is as `sit` says, with front vehicle `front` (id, centre distance, speed) and
/// the surroundings `parts` ([`surroundings_at`]); `memory` is updated.
pub fn assemble(
    state: &VehicleState,
    dt_s: f64,
    sit: &Situation,
    front: Option<(i64, f64, f64)>,
    parts: (Vec<SeenActor>, Option<(f64, LightState)>, Option<(i64, f64)>),
    memory: &mut Memory,
) -> PolicyObservation {
    let (v, yaw) = (state.speed_mps, state.yaw_rad);
    let (accel, yaw_rate) = memory.prev.map_or((0.0, 0.0), |(pv, py)| ((v - pv) / dt_s, (yaw - py) / dt_s));
    memory.prev = Some((v, yaw));
    let (actors, light, stop) = parts;
    PolicyObservation {
        speed_mps: v,
        accel_lon_mps2: accel,
        accel_lat_mps2: v * yaw_rate,
        yaw_rate_dps: yaw_rate.to_degrees(),
        yaw_rad: yaw,
        speed_limit_kmh: sit.speed_limit_kmh,
        expert_target_mps: sit.expert_target_mps,
        is_junction: sit.is_junction,
        target_point: sit.target_point,
        target_point_next: sit.target_point_next,
        hold_point: sit.hold_point,
        hold_point_next: sit.hold_point_next,
        front_vehicle: front.map(|(_, distance_m, speed_mps)| FrontVehicle { distance_m, speed_mps }),
        actors,
        light: light.map(|(distance_m, state)| SeenLight { distance_m, state }),
        stop_sign_m: memory.stops.pending(stop, v),
        lane_end_m: Some(sit.lane_end_m).filter(|d| d.is_finite()),
    }
}

/// The state features of `o` (in [`super::data::state_names`] order); `memory` is updated.
pub fn state_of(o: &Observation<'_>, memory: &mut Memory) -> [f64; N_STATE] {
    observation_of(o, memory).state()
}

/// The other actors, the governing light (distance to its stop line, state) and the stop sign
/// ahead (id, distance) around an ego in `ego` at `s_m` along `path`, among `actors`, the
/// route's `lights` (id, stop line along the path, state) and `stops` (id, stop line), as the
/// logger records them: signals whose line is still ahead of the ego's front, distances from
/// its centre to the line's point on the route.
pub fn surroundings_at(
    ego: &VehicleState,
    s_m: f64,
    path: &Path,
    actors: &[ActorState],
    lights: &[(i64, f64, LightState)],
    stops: &[(i64, f64)],
) -> (Vec<SeenActor>, Option<(f64, LightState)>, Option<(i64, f64)>) {
    let actors = actors
        .iter()
        .map(|a| {
            let rel = to_local(a.obb.center, ego.pos, ego.yaw_rad);
            let vel = forward(a.obb.yaw_rad).map(|c| c * a.speed_mps);
            SeenActor {
                kind: a.kind,
                x_m: rel[0],
                y_m: rel[1],
                vx_mps: vel[0],
                vy_mps: vel[1],
                length_m: 2.0 * a.obb.half[0],
                width_m: Some(2.0 * a.obb.half[1]),
            }
        })
        .collect();
    let front_s = s_m + crate::kinematics::VehicleParams::default().half_length_m;
    let line = |s_stop: f64| {
        let p = path.world(s_stop, 0.0);
        ((p[0] - ego.pos[0]).powi(2) + (p[1] - ego.pos[1]).powi(2)).sqrt()
    };
    let ahead = |s_stop: f64| front_s < s_stop + 0.5 && line(s_stop) <= crate::synth::logger::SIGNAL_RADIUS_M;
    let light = lights.iter().filter(|l| ahead(l.1)).map(|l| (line(l.1), l.2)).min_by(|a, b| a.0.total_cmp(&b.0));
    let stop = stops.iter().filter(|s| ahead(s.1)).map(|s| (s.0, line(s.1))).min_by(|a, b| a.1.total_cmp(&b.1));
    (actors, light, stop)
}

impl PolicyObservation {
    /// The pursuit steers of `vehicle` ([`Pursuit`]): the hold points, where unknown the
    /// route target points, give the lane held, the road's direction (from the first point to
    /// the next) and how far ahead the hold steer's point lies; the lane's end is [`Self::lane_end_m`].
    pub fn pursuit(&self, vehicle: &VehicleParams) -> Pursuit {
        let route = pursuit_steer(vehicle, self.target_point, self.target_point_next);
        let known = |p: &[f64; 2]| p.iter().all(|v| v.is_finite());
        let (a, b) = if known(&self.hold_point) { (self.hold_point, self.hold_point_next) } else { (self.target_point, self.target_point_next) };
        let held = pursued(a, b);
        let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
        Pursuit {
            route,
            hold: held.map_or(0.0, |p| steer_towards(vehicle, p)),
            road_yaw_rad: if known(&a) && known(&b) && yaw.is_finite() { yaw } else { 0.0 },
            hold_m: held.map_or(f64::NAN, |p| p[0]),
            lane_end_m: self.lane_end_m.filter(|d| d.is_finite()).unwrap_or(f64::NAN),
        }
    }

    /// The state features the policy was trained on (in [`super::data::state_names`] order).
    pub fn state(&self) -> [f64; N_STATE] {
        let v = self.speed_mps;
        let (dist, closing) = self.front_vehicle.map_or((f64::NAN, f64::NAN), |f| (f.distance_m, v - f.speed_mps));
        let ego = StateInputs {
            speed_mps: v,
            speed_limit_kmh: self.speed_limit_kmh,
            expert_target_mps: self.expert_target_mps,
            accel_lon_mps2: self.accel_lon_mps2,
            accel_lat_mps2: self.accel_lat_mps2,
            yaw_rate_dps: self.yaw_rate_dps,
            target_point: self.target_point,
            front_distance_m: dist,
            headway_s: crate::record::headway_s(dist, v).unwrap_or(f64::NAN),
            ttc_s: crate::record::ttc_s(dist, closing).unwrap_or(f64::NAN),
            is_junction: self.is_junction,
        }
        .row();
        let actors: Vec<ActorView> = self
            .actors
            .iter()
            .map(|a| ActorView::of_length(a.kind, [a.x_m, a.y_m], [a.vx_mps, a.vy_mps], a.length_m).with_width(a.width_m))
            .collect();
        let light = self.light.map(|l| (l.distance_m, l.state));
        let mut out = [0.0; N_STATE];
        out[..STATE.len()].copy_from_slice(&ego);
        out[STATE.len()..].copy_from_slice(&surroundings::row(v, self.yaw_rad, &actors, light, self.stop_sign_m));
        out
    }
}

fn nan() -> f64 {
    f64::NAN
}

fn nan_point() -> [f64; 2] {
    [f64::NAN; 2]
}

/// A number, or null for an unknown one (NaN).
fn number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn optional_number<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    Option::<f64>::deserialize(d)
}

fn point<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let p = <[Option<f64>; 2]>::deserialize(d)?;
    Ok(p.map(|v| v.unwrap_or(f64::NAN)))
}

fn nullable<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    v.is_finite().then_some(*v).serialize(s)
}

fn nullable_point<S: Serializer>(p: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
    p.map(|v| v.is_finite().then_some(v)).serialize(s)
}

fn kind<'de, D: Deserializer<'de>>(d: D) -> Result<ActorKind, D::Error> {
    let s = String::deserialize(d)?;
    match s.as_str() {
        "vehicle" => Ok(ActorKind::Vehicle),
        "walker" => Ok(ActorKind::Walker),
        "static" => Ok(ActorKind::Static),
        other => Err(serde::de::Error::custom(format!("`{other}`: one of vehicle, walker, static"))),
    }
}

fn kind_name<S: Serializer>(k: &ActorKind, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(k.as_str())
}

fn light<'de, D: Deserializer<'de>>(d: D) -> Result<LightState, D::Error> {
    let s = String::deserialize(d)?;
    if ["red", "yellow", "amber", "green"].iter().any(|k| s.eq_ignore_ascii_case(k)) {
        Ok(LightState::parse_logged(&s))
    } else {
        Err(serde::de::Error::custom(format!("`{s}`: one of red, yellow (amber), green")))
    }
}

fn light_name<S: Serializer>(l: &LightState, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&l.as_str().to_ascii_lowercase())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs() -> PolicyObservation {
        PolicyObservation {
            speed_mps: 8.0,
            accel_lon_mps2: -0.5,
            accel_lat_mps2: 0.25,
            yaw_rate_dps: 1.5,
            yaw_rad: 0.3,
            speed_limit_kmh: 50.0,
            expert_target_mps: f64::NAN,
            is_junction: 0.0,
            target_point: [6.0, 0.2],
            target_point_next: [f64::NAN, f64::NAN],
            hold_point: [6.0, -0.4],
            hold_point_next: [f64::NAN, f64::NAN],
            front_vehicle: Some(FrontVehicle { distance_m: 20.0, speed_mps: 5.0 }),
            actors: vec![SeenActor { kind: ActorKind::Walker, x_m: 10.0, y_m: -3.0, vx_mps: 0.0, vy_mps: 1.0, length_m: 0.5, width_m: None }],
            light: Some(SeenLight { distance_m: 30.0, state: LightState::Red }),
            stop_sign_m: None,
            lane_end_m: Some(12.5),
        }
    }

    #[test]
    fn the_json_shape_round_trips_bit_for_bit_with_nulls_for_unknowns() {
        let o = obs();
        let text = serde_json::to_string(&o).unwrap();
        assert!(text.contains(r#""expert_target_mps":null"#) && text.contains(r#""target_point_next":[null,null]"#), "{text}");
        assert!(text.contains(r#""state":"red""#) && text.contains(r#""kind":"walker""#), "{text}");
        let back: PolicyObservation = serde_json::from_str(&text).unwrap();
        let bits = |s: [f64; N_STATE]| s.map(f64::to_bits);
        assert_eq!(bits(back.state()), bits(o.state()));
    }

    #[test]
    fn the_features_follow_the_observation_and_bad_fields_are_named() {
        let s = obs().state();
        assert_eq!(s[0], 8.0);
        let mut far = obs();
        far.front_vehicle = Some(FrontVehicle { distance_m: 40.0, speed_mps: 5.0 });
        assert_ne!(far.state(), s, "the front vehicle's distance is a feature");
        let mut green = obs();
        green.light = Some(SeenLight { distance_m: 30.0, state: LightState::Green });
        assert_ne!(green.state(), s);
        // An actor's width is a feature; left out (or null), two fifths of its length stand in.
        // The walker (10 m ahead, 3 m to the left) fills the first ahead-left slot.
        let width = crate::policy::data::state_names().iter().position(|n| n == "ahead_left_0_width_m").unwrap();
        assert_eq!(s[width], crate::policy::surroundings::width_of_length_m(0.5));
        let mut wide = obs();
        wide.actors[0].width_m = Some(0.9);
        assert_eq!(wide.state()[width], 0.9);
        let bits = |s: [f64; N_STATE]| s.map(f64::to_bits);
        for text in [
            serde_json::to_string(&wide).unwrap().replace(r#","width_m":0.9"#, ""),
            serde_json::to_string(&wide).unwrap().replace(r#""width_m":0.9"#, r#""width_m":null"#),
        ] {
            assert_eq!(bits(serde_json::from_str::<PolicyObservation>(&text).unwrap().state()), bits(s), "{text}");
        }
        let err = serde_json::from_str::<PolicyObservation>(
            r#"{"speed_mps": 1, "target_point": [1, 0], "target_point_next": [2, 0], "light": {"distance_m": 3, "state": "blue"}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("blue"), "{err}");
        let err = serde_json::from_str::<PolicyObservation>(r#"{"speed": 1}"#).unwrap_err().to_string();
        assert!(err.contains("speed"), "{err}");
    }
}
