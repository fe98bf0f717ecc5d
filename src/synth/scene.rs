//! The world of one synthetic route: road geometry, lanes, traffic lights, stop signs and
//! the scripted actors that act out its CARLA scenario. Every driver meets the same world
//! on a route (the routes are standardized, as in PDD); only their driving differs.

use super::actors::{kinds, kinds::Kind, ActorSpec, Motion, Trigger};
use crate::geometry::{Path, Segment};
use crate::rng::Rng;
use crate::scenarios::{RouteSpec, ScenarioType};

/// Width of every lane (m).
pub const LANE_WIDTH_M: f64 = 3.5;

/// One lane parallel to the route.
#[derive(Debug, Clone, Copy)]
pub struct Lane {
    /// Lateral offset of the lane centre from the ego's starting lane (m, + right).
    pub d: f64,
    /// OpenDRIVE lane id as CARLA reports it.
    pub lane_id: i64,
    /// Whether traffic in this lane drives in the route's direction.
    pub same_direction: bool,
}

/// A lane change the route requires (exits and merges).
#[derive(Debug, Clone, Copy)]
pub struct MandatoryLaneChange {
    pub target_d: f64,
    /// The driver may start looking for a gap from here (m along the route).
    pub from_s: f64,
    /// The current lane ends here.
    pub deadline_s: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct LightSpec {
    pub id: i64,
    /// Stop line (m along the route).
    pub stop_s: f64,
    /// Lateral position of the pole.
    pub d: f64,
    /// Whether this light governs the ego's approach.
    pub governs_ego: bool,
    /// Phase durations: green, yellow, red (s), and the time into the cycle at t = 0.
    pub green_s: f64,
    pub yellow_s: f64,
    pub red_s: f64,
    pub offset_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightState {
    Green,
    Yellow,
    Red,
}

impl LightState {
    /// A logged light state (`Red`, `Yellow` or `Amber` in any case); anything else (green,
    /// off, unknown) asks nothing of the ego.
    pub fn parse_logged(s: &str) -> LightState {
        if s.eq_ignore_ascii_case("red") {
            LightState::Red
        } else if s.eq_ignore_ascii_case("yellow") || s.eq_ignore_ascii_case("amber") {
            LightState::Yellow
        } else {
            LightState::Green
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            LightState::Green => "Green",
            LightState::Yellow => "Yellow",
            LightState::Red => "Red",
        }
    }
}

impl LightSpec {
    pub fn state(&self, t: f64) -> LightState {
        let cycle = self.green_s + self.yellow_s + self.red_s;
        let x = (t + self.offset_s).rem_euclid(cycle);
        if x < self.green_s {
            LightState::Green
        } else if x < self.green_s + self.yellow_s {
            LightState::Yellow
        } else {
            LightState::Red
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct StopSpec {
    pub id: i64,
    pub stop_s: f64,
    pub d: f64,
}

/// A loss of grip: a yaw-rate disturbance over a stretch of road.
#[derive(Debug, Clone, Copy)]
pub struct ControlLoss {
    pub from_s: f64,
    pub to_s: f64,
    /// Peak yaw-rate disturbance (rad/s).
    pub peak_rad_s: f64,
}

/// Everything a route's driver meets.
#[derive(Debug, Clone)]
pub struct World {
    pub path: Path,
    pub origin_z: f64,
    pub lanes: Vec<Lane>,
    /// Lane used to pass a blocked ego lane, if any.
    pub bypass_d: Option<f64>,
    pub mandatory: Option<MandatoryLaneChange>,
    pub speed_limit_kmh: f64,
    /// `[from, to]` along the route where the ego is inside a junction.
    pub junction: Option<(f64, f64)>,
    pub lights: Vec<LightSpec>,
    pub stops: Vec<StopSpec>,
    pub actors: Vec<ActorSpec>,
    pub control_loss: Option<ControlLoss>,
    pub start_speed_mps: f64,
    pub time_limit_s: f64,
}

impl World {
    /// The lane whose centre is nearest to lateral offset `d`.
    pub fn lane_at(&self, d: f64) -> &Lane {
        self.lanes.iter().min_by(|a, b| (a.d - d).abs().total_cmp(&(b.d - d).abs())).expect("every world has a lane")
    }

    pub fn in_junction(&self, s: f64) -> bool {
        self.junction.is_some_and(|(a, b)| s >= a && s <= b)
    }

    /// Lateral offset of the route itself at `s` (it moves to the target lane of a required lane change).
    pub fn route_d(&self, s: f64) -> f64 {
        match self.mandatory {
            Some(m) if s >= m.deadline_s - 25.0 => m.target_d,
            _ => 0.0,
        }
    }
}

struct Builder {
    rng: Rng,
    next_id: i64,
    scale: f64,
    actors: Vec<ActorSpec>,
}

impl Builder {
    /// A straight segment, its length scaled with the route's duration.
    fn straight(&self, length_m: f64) -> Segment {
        Segment::Straight { length_m: length_m * self.scale }
    }

    fn actor(&mut self, kind: Kind, motion: Motion, trigger: Trigger) {
        const PALETTE: [[u8; 3]; 8] =
            [[200, 30, 30], [30, 60, 170], [230, 230, 230], [25, 25, 25], [120, 120, 125], [200, 160, 40], [40, 120, 60], [150, 40, 110]];
        let color = match kind.blueprint {
            "vehicle.dodge.charger_police_2020" => [20, 20, 60],
            "vehicle.ford.ambulance" => [240, 240, 240],
            "vehicle.carlamotors.firetruck" => [210, 20, 20],
            "static.prop.constructioncone" | "static.prop.trafficwarning" => [255, 120, 0],
            "walker.pedestrian.0012" => [70, 90, 150],
            _ => *self.rng.choose(&PALETTE),
        };
        self.next_id += 1;
        self.actors.push(ActorSpec {
            id: self.next_id,
            blueprint: kind.blueprint,
            category: kind.category,
            extent: kind.extent,
            color,
            motion,
            trigger,
        });
    }

    /// A flow of vehicles in lane `d` at `speed`, starting at the given positions (m, scaled).
    fn flow(&mut self, d: f64, speed: f64, starts: &[f64]) {
        for &s0 in starts {
            let kind = *self.rng.choose(&[kinds::SEDAN, kinds::HATCH, kinds::SUV, kinds::SEDAN, kinds::VAN]);
            let jitter = self.rng.range(-2.0, 2.0);
            self.actor(kind, Motion::Lane { s0: s0 * self.scale + jitter, d, speed }, Trigger::Always);
        }
    }

    /// Vehicles crossing the route at `s`, entering from `d0` at `speed`, at the given times.
    fn crossing_flow(&mut self, kinds: &[Kind], s: f64, d0: f64, speed: f64, times: &[f64]) {
        for (i, &t) in times.iter().enumerate() {
            let jitter = self.rng.range(-0.3, 0.3);
            self.actor(kinds[i % kinds.len()], Motion::Cross { s, d0, d1: -d0, speed }, Trigger::Time((t * self.scale.sqrt() + jitter).max(0.0)));
        }
    }
}

fn two_lanes_left() -> Vec<Lane> {
    vec![Lane { d: 0.0, lane_id: -2, same_direction: true }, Lane { d: -LANE_WIDTH_M, lane_id: -1, same_direction: true }]
}

fn two_way() -> Vec<Lane> {
    vec![Lane { d: 0.0, lane_id: -1, same_direction: true }, Lane { d: -LANE_WIDTH_M, lane_id: 1, same_direction: false }]
}

/// Builds the world of `route` (index `index` in the route table) for `seed`.
pub fn build(route: &RouteSpec, index: usize, seed: u64, duration_scale: f64) -> World {
    let mut rng = Rng::stream(seed, &[Rng::label("scene"), index as u64]);
    let origin = [rng.range(-3000.0, 3000.0).round(), rng.range(-3000.0, 3000.0).round()];
    let yaw0 = *rng.choose(&[0.0, 90.0, 180.0, -90.0]) + rng.range(-1.0, 1.0);
    let origin_z = rng.range(0.0, 12.0).round();
    let mut b = Builder {
        rng: Rng::stream(seed, &[Rng::label("actors"), index as u64]),
        next_id: 100 * index as i64,
        scale: duration_scale,
        actors: Vec::new(),
    };
    let lid = 1000 + 10 * index as i64;
    let l = match route.scenario_type {
        ScenarioType::Overtaking => overtaking(route, &mut b),
        ScenarioType::Merging => merging(route, &mut b, lid),
        ScenarioType::EmergencyBrake => emergency_brake(route, &mut b),
        ScenarioType::TrafficSign => traffic_sign(route, &mut b, lid),
    };
    let path = Path::from_segments(origin, yaw0, &l.segments, 0.5);
    let time_limit_s = path.length() / 2.5 + 40.0;
    World {
        path,
        origin_z,
        lanes: l.lanes,
        bypass_d: l.bypass_d,
        mandatory: l.mandatory,
        speed_limit_kmh: l.limit,
        junction: l.junction,
        lights: l.lights,
        stops: l.stops,
        actors: b.actors,
        control_loss: l.control_loss,
        start_speed_mps: l.start_speed_mps,
        time_limit_s,
    }
}

/// A route's road and controls, as its scenario lays them out.
struct Layout {
    segments: Vec<Segment>,
    limit: f64,
    lanes: Vec<Lane>,
    bypass_d: Option<f64>,
    mandatory: Option<MandatoryLaneChange>,
    junction: Option<(f64, f64)>,
    lights: Vec<LightSpec>,
    stops: Vec<StopSpec>,
    control_loss: Option<ControlLoss>,
    start_speed_mps: f64,
}

impl Layout {
    /// Two lanes in the driving direction, the left one free for passing; no junction,
    /// controls or special events.
    fn new(segments: Vec<Segment>, limit: f64) -> Self {
        Layout {
            segments,
            limit,
            lanes: two_lanes_left(),
            bypass_d: Some(-LANE_WIDTH_M),
            mandatory: None,
            junction: None,
            lights: Vec::new(),
            stops: Vec::new(),
            control_loss: None,
            start_speed_mps: 0.0,
        }
    }
}

/// A traffic light at `stop_s` (governing the ego or not) with its cycle.
/// A junction arc (not scaled: turns keep their geometry).
fn turn(angle_deg: f64, radius_m: f64) -> Segment {
    Segment::Arc { angle_deg, radius_m }
}

fn light_spec(id: i64, stop_s: f64, governs: bool, green: f64, offset: f64) -> LightSpec {
    LightSpec { id, stop_s, d: 5.0, governs_ego: governs, green_s: green, yellow_s: 3.0, red_s: 14.0, offset_s: offset }
}

/// Overtaking routes: an obstacle in the ego lane, passed through the next lane.
fn overtaking(route: &RouteSpec, b: &mut Builder) -> Layout {
    let k = b.scale;
    let w = LANE_WIDTH_M;
    match route.scenario {
        "Accident" => {
            let l = Layout::new(vec![b.straight(60.0), turn(15.0, 120.0), b.straight(110.0)], 60.0);
            let s = 75.0 * k;
            b.actor(kinds::POLICE, Motion::Fixed { s, d: 0.3, yaw_deg: 0.0 }, Trigger::Always);
            b.actor(kinds::SEDAN, Motion::Fixed { s: s + 7.0, d: 0.2, yaw_deg: 12.0 }, Trigger::Always);
            b.actor(kinds::HATCH, Motion::Fixed { s: s + 13.0, d: 0.6, yaw_deg: -10.0 }, Trigger::Always);
            b.flow(-w, 10.0, &[-45.0, -10.0, 40.0, 110.0]);
            l
        }
        "ParkedObstacle" => {
            let l = Layout::new(vec![b.straight(190.0)], 50.0);
            b.actor(kinds::VAN, Motion::Fixed { s: 85.0 * k, d: 0.5, yaw_deg: 0.0 }, Trigger::Always);
            b.flow(-w, 9.5, &[-50.0, -15.0, 60.0]);
            l
        }
        "ConstructionObstacle" => {
            let l = Layout::new(vec![b.straight(70.0), turn(-20.0, 150.0), b.straight(110.0)], 50.0);
            let s = 80.0 * k;
            b.actor(kinds::WARNING, Motion::Fixed { s: s - 3.0, d: 0.2, yaw_deg: 0.0 }, Trigger::Always);
            for i in 0..7 {
                b.actor(kinds::CONE, Motion::Fixed { s: s + 3.0 * i as f64, d: 1.3 - 0.25 * i as f64, yaw_deg: 0.0 }, Trigger::Always);
            }
            b.flow(-w, 9.0, &[-40.0, 0.0, 70.0]);
            l
        }
        "HazardAtSideLane" => {
            let l = Layout::new(vec![b.straight(210.0)], 50.0);
            for off in [0.0, 6.0] {
                b.actor(kinds::BICYCLE, Motion::Lane { s0: 55.0 * k + off, d: 0.9, speed: 3.0 }, Trigger::Always);
            }
            b.flow(-w, 9.0, &[-60.0, 20.0]);
            l
        }
        "VehicleOpensDoorTwoWays" => {
            let mut l = Layout::new(vec![b.straight(190.0)], 40.0);
            l.lanes = two_way();
            let s = 85.0 * k;
            b.actor(kinds::SEDAN, Motion::Fixed { s, d: 1.9, yaw_deg: 0.0 }, Trigger::Always);
            b.actor(kinds::PEDESTRIAN, Motion::Cross { s: s - 1.0, d0: 1.5, d1: 1.0, speed: 0.4 }, Trigger::EgoWithin { gap_m: 25.0, delay_s: 0.0 });
            b.flow(-w, -9.0, &[150.0, 200.0, 420.0]);
            l
        }
        other => unreachable!("scenario {other} is missing from the scene table"),
    }
}

/// Merging routes: flows to merge into or cross.
fn merging(route: &RouteSpec, b: &mut Builder, lid: i64) -> Layout {
    let k = b.scale;
    let w = LANE_WIDTH_M;
    match route.scenario {
        "CrossingBicycleFlow" => {
            let mut l = Layout::new(vec![b.straight(50.0), turn(90.0, 9.0), b.straight(70.0)], 30.0);
            l.bypass_d = None;
            l.junction = Some((46.0 * k, 46.0 * k + 22.0));
            let s = 50.0 * k + 14.1 + 4.0;
            b.crossing_flow(&[kinds::BICYCLE], s, -30.0, 4.5, &[4.0, 6.5, 9.0, 13.0, 15.0, 20.0]);
            l
        }
        "EnterActorFlow" => {
            let mut l = Layout::new(vec![b.straight(150.0)], 50.0);
            l.bypass_d = None;
            l.junction = Some((58.0 * k, 58.0 * k + 20.0));
            l.lights.push(light_spec(lid, 56.0 * k, true, 60.0, 0.0));
            l.lights.push(light_spec(lid + 1, 56.0 * k + 20.0, false, 17.0, 20.0));
            let s = 68.0 * k;
            b.crossing_flow(&[kinds::POLICE, kinds::AMBULANCE, kinds::FIRETRUCK], s, -70.0, 13.0, &[3.0, 5.0, 7.5, 11.0, 13.0]);
            l
        }
        "HighwayExit" => {
            let mut l = Layout::new(vec![b.straight(150.0), turn(25.0, 100.0), b.straight(80.0)], 90.0);
            l.lanes = vec![Lane { d: 0.0, lane_id: -1, same_direction: true }, Lane { d: w, lane_id: -2, same_direction: true }];
            l.bypass_d = None;
            l.mandatory = Some(MandatoryLaneChange { target_d: w, from_s: 30.0 * k, deadline_s: 150.0 * k });
            b.flow(w, 17.0, &[-70.0, -30.0, 15.0, 60.0, 115.0, 170.0]);
            b.flow(0.0, 21.0, &[90.0]);
            l.start_speed_mps = 16.0;
            l
        }
        "InterurbanActorFlow" => {
            let mut l = Layout::new(vec![b.straight(60.0), turn(-90.0, 12.0), b.straight(70.0)], 60.0);
            l.bypass_d = None;
            l.lanes = two_way();
            l.junction = Some((56.0 * k, 56.0 * k + 26.0));
            b.crossing_flow(
                &[kinds::SEDAN, kinds::SUV, kinds::TRUCK, kinds::HATCH],
                60.0 * k + 7.0,
                -80.0,
                16.0,
                &[2.0, 4.5, 6.0, 9.0, 12.5, 14.0, 18.0],
            );
            l
        }
        "MergerIntoSlowTraffic" => {
            let mut l = Layout::new(vec![turn(-10.0, 200.0), b.straight(175.0)], 50.0);
            l.bypass_d = None;
            l.mandatory = Some(MandatoryLaneChange { target_d: -w, from_s: 25.0 * k, deadline_s: 115.0 * k });
            let starts: Vec<f64> = [0.0, 12.0, 22.0, 38.0, 49.0, 64.0, 76.0, 93.0, 104.0, 122.0, 135.0].to_vec();
            b.flow(-w, 4.0, &starts);
            l
        }
        other => unreachable!("scenario {other} is missing from the scene table"),
    }
}

/// Emergency-brake routes: something appears in front of the ego.
fn emergency_brake(route: &RouteSpec, b: &mut Builder) -> Layout {
    let k = b.scale;
    let w = LANE_WIDTH_M;
    match route.scenario {
        "BlockedIntersection" => {
            let mut l = Layout::new(vec![b.straight(50.0), turn(90.0, 10.0), b.straight(90.0)], 40.0);
            l.bypass_d = None;
            l.lanes = two_way();
            l.junction = Some((46.0 * k, 46.0 * k + 24.0));
            let s = 50.0 * k + 15.7 + 12.0;
            b.actor(kinds::SUV, Motion::Lane { s0: s, d: 0.0, speed: 6.0 }, Trigger::EgoWithin { gap_m: 12.0, delay_s: 6.0 });
            l
        }
        "DynamicObjectCrossing" => {
            let mut l = Layout::new(vec![b.straight(180.0)], 40.0);
            l.bypass_d = None;
            l.lanes = two_way();
            let s = 80.0 * k;
            b.actor(kinds::VAN, Motion::Fixed { s: s - 3.0, d: 3.1, yaw_deg: 0.0 }, Trigger::Always);
            b.actor(kinds::PEDESTRIAN, Motion::Cross { s: s + 1.0, d0: 3.4, d1: -9.0, speed: 1.7 }, Trigger::EgoWithin { gap_m: 24.0, delay_s: 0.0 });
            b.flow(-w, -9.0, &[230.0]);
            l
        }
        "ParkingCutIn" => {
            let mut l = Layout::new(vec![b.straight(180.0)], 40.0);
            l.bypass_d = None;
            l.lanes = two_way();
            for s in [48.0, 60.0, 86.0] {
                let kind = *b.rng.choose(&[kinds::SEDAN, kinds::HATCH]);
                b.actor(kind, Motion::Fixed { s: s * k, d: 3.0, yaw_deg: 0.0 }, Trigger::Always);
            }
            b.actor(
                kinds::SEDAN,
                Motion::CutIn { s0: 73.0 * k, d0: 3.0, d1: 0.0, speed_before: 0.0, speed_after: 6.0, lat_speed: 1.0 },
                Trigger::EgoWithin { gap_m: 22.0, delay_s: 0.0 },
            );
            l
        }
        "StaticCutIn" => {
            let mut l = Layout::new(vec![b.straight(190.0)], 50.0);
            l.bypass_d = None;
            let q: Vec<f64> = (0..9).map(|i| 40.0 * k + 8.0 * i as f64).collect();
            for (i, &s) in q.iter().enumerate() {
                if i == 5 {
                    b.actor(
                        kinds::HATCH,
                        Motion::CutIn { s0: s, d0: -w, d1: 0.0, speed_before: 0.0, speed_after: 5.0, lat_speed: 1.2 },
                        Trigger::EgoWithin { gap_m: 26.0, delay_s: 0.0 },
                    );
                } else {
                    let kind = *b.rng.choose(&[kinds::SEDAN, kinds::SUV, kinds::VAN]);
                    b.actor(kind, Motion::Fixed { s, d: -w, yaw_deg: 0.0 }, Trigger::Always);
                }
            }
            l
        }
        "ControlLoss" => {
            let mut l = Layout::new(vec![b.straight(60.0), turn(10.0, 200.0), b.straight(120.0)], 60.0);
            l.control_loss = Some(ControlLoss { from_s: 65.0 * k, to_s: 65.0 * k + 24.0, peak_rad_s: 0.3 });
            // A slow van ahead: passed or followed as the driver's style decides.
            b.actor(kinds::VAN, Motion::Lane { s0: 20.0 * k, d: 0.0, speed: 8.5 }, Trigger::Always);
            b.flow(-w, 14.0, &[-30.0, 50.0]);
            l
        }
        other => unreachable!("scenario {other} is missing from the scene table"),
    }
}

/// Traffic-sign routes: junction turns at lights or stop signs, with crossing traffic.
fn traffic_sign(route: &RouteSpec, b: &mut Builder, lid: i64) -> Layout {
    let k = b.scale;
    let w = LANE_WIDTH_M;
    match route.scenario {
        "SignalizedJunctionLeftTurn" | "NonSignalizedJunctionLeftTurn" => {
            let mut l = Layout::new(vec![b.straight(55.0), turn(-90.0, 11.0), b.straight(65.0)], 40.0);
            l.bypass_d = None;
            l.lanes = two_way();
            let a = 55.0 * k;
            l.junction = Some((a - 2.0, a + 17.3 + 4.0));
            if route.scenario.starts_with("Signalized") {
                l.lights.push(light_spec(lid, a - 2.0, true, 7.0, 0.0));
                l.lights.push(light_spec(lid + 1, a + 12.0, false, 14.0, 10.0));
                b.crossing_flow(&[kinds::SEDAN, kinds::SUV], a + 9.0, -60.0, 10.0, &[9.0, 12.0, 26.0, 29.0]);
            } else {
                l.stops.push(StopSpec { id: lid + 5, stop_s: a - 2.0, d: 4.5 });
                b.crossing_flow(&[kinds::SEDAN, kinds::VAN, kinds::HATCH], a + 9.0, -60.0, 11.0, &[4.0, 8.0, 9.5, 14.0, 19.0]);
            }
            l
        }
        "NonSignalizedJunctionRightTurn" | "SignalizedJunctionRightTurn" => {
            let mut l = Layout::new(vec![b.straight(55.0), turn(90.0, 9.0), b.straight(65.0)], 40.0);
            l.bypass_d = None;
            l.lanes = two_way();
            let a = 55.0 * k;
            l.junction = Some((a - 2.0, a + 14.1 + 4.0));
            if route.scenario.starts_with("Signalized") {
                l.lights.push(light_spec(lid, a - 2.0, true, 5.0, 0.0));
                l.lights.push(light_spec(lid + 1, a + 10.0, false, 14.0, 10.0));
                b.crossing_flow(&[kinds::SEDAN, kinds::TRUCK], a + 6.0, -60.0, 10.0, &[8.0, 11.0, 24.0]);
                b.actor(kinds::PEDESTRIAN, Motion::Cross { s: a + 14.1 + 3.0, d0: 6.0, d1: -9.0, speed: 1.3 }, Trigger::Time(10.0));
            } else {
                l.stops.push(StopSpec { id: lid + 5, stop_s: a - 2.0, d: 4.5 });
                b.crossing_flow(&[kinds::SUV, kinds::SEDAN], a + 6.0, -60.0, 11.0, &[3.0, 7.0, 12.5, 17.0]);
            }
            l
        }
        "VanillaNonSignalizedTurn" => {
            let mut l = Layout::new(vec![b.straight(50.0), turn(90.0, 10.0), b.straight(70.0)], 30.0);
            l.bypass_d = None;
            l.lanes = two_way();
            let a = 50.0 * k;
            l.junction = Some((a - 2.0, a + 15.7 + 4.0));
            b.actor(kinds::HATCH, Motion::Lane { s0: 22.0 * k, d: 0.0, speed: 7.5 }, Trigger::Time(1.0));
            b.crossing_flow(&[kinds::SEDAN], a + 6.0, -60.0, 10.0, &[6.0, 15.0]);
            b.flow(-w, -8.0, &[200.0]);
            l
        }
        other => unreachable!("scenario {other} is missing from the scene table"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenarios::ROUTES;

    #[test]
    fn every_route_builds_and_its_actors_have_unique_ids() {
        for (i, r) in ROUTES.iter().enumerate() {
            let w = build(r, i, 1, 1.0);
            assert!(w.path.length() > 100.0, "{}", r.scenario);
            let mut ids: Vec<i64> = w.actors.iter().map(|a| a.id).collect();
            ids.sort();
            ids.dedup();
            assert_eq!(ids.len(), w.actors.len(), "{}", r.scenario);
            assert!(w.lanes.iter().any(|l| l.d == 0.0));
        }
    }

    #[test]
    fn light_cycles_through_its_phases() {
        let l = LightSpec { id: 1, stop_s: 0.0, d: 0.0, governs_ego: true, green_s: 5.0, yellow_s: 3.0, red_s: 14.0, offset_s: 0.0 };
        assert_eq!(l.state(0.0), LightState::Green);
        assert_eq!(l.state(6.0), LightState::Yellow);
        assert_eq!(l.state(10.0), LightState::Red);
        assert_eq!(l.state(22.5), LightState::Green);
    }
}
