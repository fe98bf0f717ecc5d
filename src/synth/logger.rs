//! The logger of a synthetic episode: one frame of the simulated world as PDD's raw frame
//! annotation (the ego's state and controls, the expert's controls and target speed, route
//! target points, the actors within the logger's radius, the front vehicle, lights and stop
//! signs), and the boxes the camera renders.

use super::actors::ActorState;
use super::driver::Decision;
use super::render::Shape;
use super::scene::{Lane, LightState, World};
use crate::geometry::{forward, right, to_local, wrap_pi};
use crate::kinematics::{Pedals, VehicleParams, VehicleState};
use crate::raw::{Actor, ActorTransform, Control, ExpertControl, FrameAnno, FrontVehicleInfo, LaneInfo, Rotation, StopSign, TrafficLight, Xyz};
use crate::record::ActorKind;
use serde_json::{Map, Value};

/// Actors farther than this from the ego are not logged (m).
pub const LOG_RADIUS_M: f64 = 50.0;
/// Spacing of the route's target points (m).
pub const TARGET_SPACING_M: f64 = 10.0;

/// Rounds to `dp` decimals, so files stay small and stable.
fn r(x: f64, dp: i32) -> f64 {
    let k = 10f64.powi(dp);
    let y = (x * k).round() / k;
    if y == 0.0 {
        0.0
    } else {
        y
    }
}

fn xyz(p: [f64; 2], z: f64) -> Xyz {
    Xyz { x: r(p[0], 3), y: r(p[1], 3), z: r(z, 3) }
}

/// One frame as the raw format logs it: the ego at `ego` (at `(s, d)` on the route, in
/// `lane` after `lane_changes` changes) applying `act` with the resulting `a_lon` and
/// `yaw_rate`, the expert's decision `exp`, the actors' states and the lights' states.
#[allow(clippy::too_many_arguments)]
pub fn annotate(
    world: &World,
    vp: &VehicleParams,
    frame: usize,
    t: f64,
    ego: &VehicleState,
    s: f64,
    d: f64,
    lane: Lane,
    lane_changes: i64,
    act: &Pedals,
    exp: &Decision,
    a_lon: f64,
    yaw_rate: f64,
    actors: &[ActorState],
    lights: &[LightState],
) -> FrameAnno {
    let z = world.origin_z;
    let (fw, rt) = (forward(ego.yaw_rad), right(ego.yaw_rad));
    let vel = vp.velocity(ego);
    let acc = vp.acceleration(ego, a_lon, yaw_rate);
    let front_s = s + vp.half_length_m;
    let v3 = |p: [f64; 2], dp: i32| [r(p[0], dp), r(p[1], dp), 0.0];

    // Route target points: waypoints every TARGET_SPACING_M along the route, in the ego frame.
    let (first, next) = target_points(world, s);
    let wp = |p: crate::geometry::P2| {
        let p = to_local(p, ego.pos, ego.yaw_rad);
        [r(p[0], 3), r(p[1], 3)]
    };

    let (other_vehicles, walkers, statics, front) = logged_actors(world, ego, s, d, actors);
    let (distance_to_front_vehicle, front_vehicle_info) = front_vehicle(world, ego, actors, front);
    let (traffic_lights, stop_signs) = logged_signals(world, ego, front_s, lights);
    let mut extra = Map::new();
    extra.insert("static_objects".into(), serde_json::to_value(statics).unwrap_or(Value::Null));

    FrameAnno {
        frame: frame as i64,
        timestamp: r(t, 3),
        location: [r(ego.pos[0], 4), r(ego.pos[1], 4), r(z, 4)],
        rotation: [0.0, 0.0, r(wrap_pi(ego.yaw_rad).to_degrees(), 4)],
        velocity: v3(vel, 4),
        acceleration: v3(acc, 4),
        angular_velocity: [0.0, 0.0, r(yaw_rate.to_degrees(), 4)],
        forward_vector: [r(fw[0], 6), r(fw[1], 6), 0.0],
        right_vector: [r(rt[0], 6), r(rt[1], 6), 0.0],
        speed: r(ego.speed_mps, 4),
        speed_limit: world.speed_limit_kmh,
        lane_info: LaneInfo {
            lane_id: lane.lane_id,
            lane_type: "Driving".into(),
            lane_width: super::scene::LANE_WIDTH_M,
            is_junction: world.in_junction(s),
        },
        lane_change_count: lane_changes,
        control: Control { throttle: r(act.throttle, 4), brake: r(act.brake, 4), steer: r(act.steer, 4), gear: 1, hand_brake: false, reverse: false },
        expert: ExpertControl {
            throttle: r(exp.pedals.throttle, 4),
            brake: r(exp.pedals.brake, 4),
            steer: r(exp.pedals.steer, 4),
            target_speed: r(exp.target_speed, 4),
        },
        target_point: wp(first),
        target_point_next: wp(next),
        distance_to_front_vehicle,
        front_vehicle_info,
        other_vehicles,
        walkers,
        traffic_lights,
        stop_signs,
        extra,
    }
}

/// The route's next two target points for an ego at `s` along the route (world frame): the
/// first waypoint of the TARGET_SPACING_M grid at least 5 m ahead, and the one after.
pub fn target_points(world: &World, s: f64) -> (crate::geometry::P2, crate::geometry::P2) {
    let first = ((s + 5.0) / TARGET_SPACING_M).ceil();
    let at = |k: f64| {
        let sw = k * TARGET_SPACING_M;
        world.path.world(sw, world.route_d(sw))
    };
    (at(first), at(first + 1.0))
}

/// The actors within the logger's radius of the ego, as the raw format lists them
/// (vehicles, walkers, static objects), and the front vehicle: the nearest vehicle ahead
/// along the route within 1.75 m across it (distance along the route, actor index).
fn logged_actors(
    world: &World,
    ego: &VehicleState,
    s: f64,
    d: f64,
    actors: &[ActorState],
) -> (Vec<Actor>, Vec<Actor>, Vec<Actor>, Option<(f64, usize)>) {
    let z = world.origin_z;
    let (mut other_vehicles, mut walkers, mut statics) = (Vec::new(), Vec::new(), Vec::new());
    let mut front: Option<(f64, usize)> = None;
    for (i, (spec, st)) in world.actors.iter().zip(actors).enumerate() {
        let dist = ((st.pos[0] - ego.pos[0]).powi(2) + (st.pos[1] - ego.pos[1]).powi(2)).sqrt();
        if dist > LOG_RADIUS_M {
            continue;
        }
        let speed = (st.vel[0].powi(2) + st.vel[1].powi(2)).sqrt();
        let entry = Actor {
            id: spec.id,
            type_id: spec.blueprint.to_string(),
            // The original logger stores m/s in this field for vehicles; we reproduce that.
            speed_kmh: r(if spec.category == ActorKind::Walker { speed * 3.6 } else { speed }, 3),
            transform: ActorTransform {
                location: xyz(st.pos, z),
                rotation: Rotation { roll: 0.0, pitch: 0.0, yaw: r(wrap_pi(st.yaw_rad).to_degrees(), 3) },
            },
            velocity: Xyz { x: r(st.vel[0], 3), y: r(st.vel[1], 3), z: 0.0 },
            bounding_box_extent: Xyz { x: spec.extent[0], y: spec.extent[1], z: spec.extent[2] },
            extra: Map::new(),
        };
        match spec.category {
            ActorKind::Vehicle => {
                let ahead = st.s - s;
                if ahead > 0.0 && (st.d - d).abs() < 1.75 && front.is_none_or(|(best, _)| ahead < best) {
                    front = Some((ahead, i));
                }
                other_vehicles.push(entry);
            }
            ActorKind::Walker => walkers.push(entry),
            ActorKind::Static => statics.push(entry),
        }
    }
    (other_vehicles, walkers, statics, front)
}

/// `distance_to_front_vehicle` (-1 without one) and `front_vehicle_info` of the front
/// vehicle `front` ([`logged_actors`]).
fn front_vehicle(world: &World, ego: &VehicleState, actors: &[ActorState], front: Option<(f64, usize)>) -> (f64, Option<FrontVehicleInfo>) {
    let Some((_, i)) = front else { return (-1.0, None) };
    let (spec, st) = (&world.actors[i], &actors[i]);
    let dist = ((st.pos[0] - ego.pos[0]).powi(2) + (st.pos[1] - ego.pos[1]).powi(2)).sqrt();
    let speed = (st.vel[0].powi(2) + st.vel[1].powi(2)).sqrt();
    let info = FrontVehicleInfo {
        id: spec.id,
        type_id: spec.blueprint.to_string(),
        location: [r(st.pos[0], 3), r(st.pos[1], 3), r(world.origin_z, 3)],
        velocity: [r(st.vel[0], 3), r(st.vel[1], 3), 0.0],
        speed_kmh: r(speed * 3.6, 3),
        color: format!("{},{},{}", spec.color[0], spec.color[1], spec.color[2]),
    };
    (r(dist, 3), Some(info))
}

/// Traffic lights and stop signs farther than this from the ego are not logged (m).
pub const SIGNAL_RADIUS_M: f64 = 80.0;

/// The traffic lights (in their states `lights`) and stop signs within 80 m of the ego, and
/// whether each governs it (its line still ahead of the ego's front at `front_s`).
fn logged_signals(world: &World, ego: &VehicleState, front_s: f64, lights: &[LightState]) -> (Vec<TrafficLight>, Vec<StopSign>) {
    let (path, z) = (&world.path, world.origin_z);
    let traffic_lights = world
        .lights
        .iter()
        .zip(lights)
        .filter_map(|(l, state)| {
            let p = path.world(l.stop_s, l.d);
            let dist = ((p[0] - ego.pos[0]).powi(2) + (p[1] - ego.pos[1]).powi(2)).sqrt();
            (dist <= SIGNAL_RADIUS_M).then(|| TrafficLight {
                id: l.id,
                state: state.as_str().to_string(),
                location: xyz(p, z),
                distance: r(dist, 3),
                affects_ego: l.governs_ego && front_s < l.stop_s + 0.5,
            })
        })
        .collect();
    let stop_signs = world
        .stops
        .iter()
        .filter_map(|st| {
            let p = path.world(st.stop_s, st.d);
            let dist = ((p[0] - ego.pos[0]).powi(2) + (p[1] - ego.pos[1]).powi(2)).sqrt();
            (dist <= SIGNAL_RADIUS_M).then(|| StopSign {
                id: st.id,
                location: xyz(p, z),
                distance: r(dist, 3),
                affects_ego: front_s < st.stop_s + 0.5,
            })
        })
        .collect();
    (traffic_lights, stop_signs)
}

/// The boxes the camera sees: actors, traffic light heads and stop signs.
pub fn shapes_of<'a>(world: &'a World, actors: &'a [ActorState], lights: &'a [LightState]) -> impl Iterator<Item = Shape> + 'a {
    let actor_shapes = world.actors.iter().zip(actors).map(|(spec, st)| actor_shape(spec, st.pos, st.yaw_rad));
    actor_shapes.chain(signal_shapes(world, lights))
}

/// The box of actor `spec` at `pos` heading `yaw_rad`.
pub fn actor_shape(spec: &super::actors::ActorSpec, pos: crate::geometry::P2, yaw_rad: f64) -> Shape {
    Shape { center: pos, base_z: 0.0, extent: spec.extent, yaw_rad, color: spec.color }
}

/// The boxes of the traffic lights (in `lights`' states) and stop signs.
pub fn signal_shapes<'a>(world: &'a World, lights: &'a [LightState]) -> impl Iterator<Item = Shape> + 'a {
    let path = &world.path;
    let light_shapes = world.lights.iter().zip(lights).flat_map(move |(l, state)| {
        let p = path.world(l.stop_s, l.d);
        let yaw = path.heading_at(l.stop_s);
        let lamp = match state {
            LightState::Green => [40, 230, 60],
            LightState::Yellow => [250, 200, 30],
            LightState::Red => [240, 30, 30],
        };
        [
            Shape { center: p, base_z: 0.0, extent: [0.08, 0.08, 1.5], yaw_rad: yaw, color: [50, 50, 50] },
            Shape { center: p, base_z: 3.0, extent: [0.2, 0.2, 0.5], yaw_rad: yaw, color: lamp },
        ]
    });
    let stop_shapes = world.stops.iter().flat_map(move |st| {
        let p = path.world(st.stop_s, st.d);
        let yaw = path.heading_at(st.stop_s);
        [
            Shape { center: p, base_z: 0.0, extent: [0.05, 0.05, 1.0], yaw_rad: yaw, color: [120, 120, 120] },
            Shape { center: p, base_z: 2.0, extent: [0.05, 0.38, 0.38], yaw_rad: yaw, color: [200, 20, 20] },
        ]
    });
    light_shapes.chain(stop_shapes)
}
