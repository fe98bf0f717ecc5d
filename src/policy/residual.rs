//! The residual action space and the controllers. The base action is the motion head's
//! target speed and a geometric steer (pure pursuit towards the route target point); the
//! residual decoder picks one cell of a 7x7 grid of (speed scale in {0.7, 0.8, ..., 1.3}) x
//! (steer delta in {-0.3, -0.2, ..., 0.3}), as in the paper's public code. The final action scales the target speed, adds the delta to the steer (clipped to
//! [-1, 1]) and turns the target speed into pedals with a first-order speed controller:
//! a = clamp((v_target - v) / time_constant, -max decel, comfort accel), then the vehicle
//! model's inverse powertrain (`pedals_for_accel`), clipped to [0, 1]. With an acceleration
//! gain g the speed scale k also scales the comfort acceleration, by 1 + g·(k − 1)
//! ([`Controller::at_scale`]): a launch reaches the comfort limit whatever the target, so
//! without it every cell accelerates alike where drivers differ most.

use crate::kinematics::VehicleParams;

pub const SIDE: usize = 7;
pub const CELLS: usize = SIDE * SIDE;
/// Speed scale 1.0 and steer delta 0.0.
pub const IDENTITY: usize = 3 * SIDE + 3;

/// Speed scale and steer delta of a cell (cell = speed index x 7 + steer index).
pub fn decode(cell: usize) -> (f64, f64) {
    assert!(cell < CELLS, "residual cell {cell} out of range");
    let (i, j) = (cell / SIDE, cell % SIDE);
    ((7 + i) as f64 / 10.0, (j as f64 - 3.0) / 10.0)
}

/// Target points nearer than this are passed over for the next one (m).
pub const MIN_LOOKAHEAD_M: f64 = 4.0;

/// The point pure pursuit steers to ([`pursuit_steer`]): the target point, or the next one
/// when the first is nearer than [`MIN_LOOKAHEAD_M`] (or unknown); None when neither is known.
pub fn pursued(target: [f64; 2], next: [f64; 2]) -> Option<[f64; 2]> {
    let ok = |t: [f64; 2]| t.iter().all(|v| v.is_finite());
    if ok(target) && target[0] * target[0] + target[1] * target[1] >= MIN_LOOKAHEAD_M * MIN_LOOKAHEAD_M {
        Some(target)
    } else if ok(next) {
        Some(next)
    } else {
        ok(target).then_some(target)
    }
}

/// The geometric part of the base steer: pure pursuit towards the route target point (the
/// next one when the first is nearer than [`MIN_LOOKAHEAD_M`]), both in the ego frame (x
/// forward, y to the right): curvature 2y / (x² + y²), through the vehicle model's
/// curvature-to-steer map. Unknown targets give 0.
pub fn pursuit_steer(vehicle: &VehicleParams, target: [f64; 2], next: [f64; 2]) -> f64 {
    pursued(target, next).map_or(0.0, |t| steer_towards(vehicle, t))
}

/// Pure pursuit's steer towards one point of the ego frame ([`pursuit_steer`]'s second
/// half, for a point already chosen by [`pursued`]); a point at the ego gives 0.
pub fn steer_towards(vehicle: &VehicleParams, t: [f64; 2]) -> f64 {
    let d2 = t[0] * t[0] + t[1] * t[1];
    if d2 < 1e-6 {
        return 0.0;
    }
    vehicle.steer_for_curvature(2.0 * t[1] / d2)
}

/// The geometric steers of a decision ([`pursuit_steer`]): towards the route target points,
/// and towards the hold points (the ego's lane held: the safety layer's steer where the lane
/// the policy moves into has no gap, [`super::gap`]); with the road's direction in the ego's
/// frame (rad, positive to the right), which the safety layer turns the actors' boxes by,
/// how far ahead the hold point lies (m along the ego's heading; NaN: unknown), beyond which
/// the safety layer takes the lane held along the road's direction ([`super::gap::lane_y`]),
/// and where the lane held ends (m from the ego's centre; NaN: it goes on, or unknown), which
/// it stops before while the ego holds that lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pursuit {
    pub route: f64,
    pub hold: f64,
    pub road_yaw_rad: f64,
    pub hold_m: f64,
    pub lane_end_m: f64,
}

impl Pursuit {
    /// The route's pursuit steer, the lane held by the same, the road along the ego, no hold
    /// point known, no lane end.
    pub fn along(route: f64) -> Self {
        Pursuit { route, hold: route, road_yaw_rad: 0.0, hold_m: f64::NAN, lane_end_m: f64::NAN }
    }
}

/// The final steer of a base steer and a residual's steer delta (clipped to [−1, 1]).
pub fn steer_with(base_steer: f64, delta: f64) -> f64 {
    (base_steer + delta).clamp(-1.0, 1.0)
}

/// A (throttle, brake, steer) command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Action {
    pub throttle: f64,
    pub brake: f64,
    pub steer: f64,
}

impl Action {
    /// The action distance d of the alignment reward: L1 over (throttle, brake, steer).
    pub fn distance(&self, o: &Action) -> f64 {
        (self.throttle - o.throttle).abs() + (self.brake - o.brake).abs() + (self.steer - o.steer).abs()
    }
}

/// The longitudinal controller: a = clamp((v_target − v) / τ, −the vehicle's largest
/// deceleration, the comfort acceleration), through the inverse powertrain.
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    pub vehicle: VehicleParams,
    pub time_constant_s: f64,
    /// The largest acceleration it asks for (m/s²; never above the vehicle's).
    pub comfort_accel_mps2: f64,
    /// How much a residual speed scale k scales the comfort acceleration: by
    /// 1 + accel_gain·(k − 1) (0: not at all).
    pub accel_gain: f64,
}

impl Controller {
    /// The controller a policy's config describes, on the default vehicle.
    pub fn of(cfg: &super::params::PolicyConfig) -> Self {
        Controller {
            vehicle: VehicleParams::default(),
            time_constant_s: cfg.controller_time_constant_s,
            comfort_accel_mps2: cfg.comfort_accel_mps2,
            accel_gain: cfg.residual_accel_gain,
        }
    }

    /// The controller a residual speed scale `k` drives with: the comfort acceleration times
    /// 1 + accel_gain·(k − 1), at least a tenth of it (the target speed is scaled by the
    /// caller).
    pub fn at_scale(&self, k: f64) -> Controller {
        let f = (1.0 + self.accel_gain * (k - 1.0)).max(0.1);
        Controller { comfort_accel_mps2: self.comfort_accel_mps2 * f, ..*self }
    }

    pub fn pedals(&self, speed_mps: f64, target_mps: f64) -> (f64, f64) {
        let v = &self.vehicle;
        let a = ((target_mps - speed_mps) / self.time_constant_s).clamp(-v.max_decel_mps2, self.comfort_accel_mps2.min(v.max_accel_mps2));
        v.pedals_for_accel(a, speed_mps)
    }

    /// The final action for base (target speed, steer) and a residual cell.
    pub fn apply(&self, speed_mps: f64, base_speed_mps: f64, base_steer: f64, cell: usize) -> Action {
        self.apply_scaled(speed_mps, base_speed_mps, base_steer, decode(cell), f64::INFINITY)
    }

    /// The final action for a speed scale and steer delta `(k, d)` (a cell's, or their mean
    /// under the residual distribution), the commanded speed bounded by `limit_mps`.
    pub fn apply_scaled(&self, speed_mps: f64, base_speed_mps: f64, base_steer: f64, (k, d): (f64, f64), limit_mps: f64) -> Action {
        let (throttle, brake) = self.at_scale(k).pedals(speed_mps, (k * base_speed_mps).max(0.0).min(limit_mps));
        Action { throttle, brake, steer: steer_with(base_steer, d) }
    }

    /// The cell whose final action is nearest (d) to `target` (ties: the lowest cell).
    pub fn best_cell(&self, speed_mps: f64, base_speed_mps: f64, base_steer: f64, target: &Action) -> usize {
        (0..CELLS)
            .map(|c| (c, self.apply(speed_mps, base_speed_mps, base_steer, c).distance(target)))
            .fold((0, f64::INFINITY), |b, (c, d)| if d < b.1 { (c, d) } else { b })
            .0
    }
}

/// Below this reference speed (m/s) the speed distance is taken relative to it.
pub const SPEED_FLOOR_MPS: f64 = 2.0;

/// What a driver did at a frame, as the residual is aligned with it: its action, and the
/// speed it reached a horizon later (or, for a counter-driver action, would have reached
/// holding it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverTarget {
    pub action: Action,
    pub speed_mps: f64,
    /// The driver's speed scale over the route ([`super::context::route_scales`]; 1 where
    /// unknown).
    pub route_scale: f64,
}

/// Above this brake pedal a driver's frame is aligned by its own speed target even under the
/// route target: where the driver brakes (for a light turning amber, a leader, a stop) the
/// situation, not the driver's cruising preference, sets the speed.
pub const ROUTE_BRAKE_THRESHOLD: f64 = 0.05;

/// The route-scale distance of cell `cell` around a base steer to a driver's target:
/// |the cell's speed scale − the driver's route scale| + |final steer − the driver's|.
pub fn scale_distance(base_steer: f64, cell: usize, t: &DriverTarget) -> f64 {
    let (k, d) = decode(cell);
    (k - t.route_scale).abs() + (steer_with(base_steer, d) - t.action.steer).abs()
}

/// The cell of least `distance`; ties go to the cell nearest the identity.
pub fn nearest_cell(distance: impl Fn(usize) -> f64) -> usize {
    let off = |c: usize| {
        let (k, d) = decode(c);
        (k - 1.0).abs() + d.abs()
    };
    (0..CELLS).map(|c| (c, distance(c) + 1e-9 * off(c))).fold((IDENTITY, f64::INFINITY), |b, (c, d)| if d < b.1 { (c, d) } else { b }).0
}

/// How a cell is compared with a driver's target: the ego's speed now, the look-ahead
/// and the control interval the command is re-applied at (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Horizon {
    pub speed_mps: f64,
    pub horizon_s: f64,
    pub dt_s: f64,
}

impl Controller {
    /// The speed reached from `speed_mps` after `horizon_s`, commanding `target_mps` with the
    /// controller re-applied every `dt_s` through the vehicle model.
    pub fn speed_after(&self, speed_mps: f64, target_mps: f64, horizon_s: f64, dt_s: f64) -> f64 {
        let steps = (horizon_s / dt_s).round().max(1.0) as usize;
        let mut v = speed_mps;
        for _ in 0..steps {
            let (throttle, brake) = self.pedals(v, target_mps);
            v = (v + self.vehicle.accel_from_pedals(throttle, brake, v) * dt_s).max(0.0);
        }
        v
    }

    /// The speed distance of cell `cell` around base (speed, steer) to a driver's target:
    /// |the speed the cell's command reaches after the horizon − the driver's| /
    /// max(the driver's, [`SPEED_FLOOR_MPS`]) + |final steer − the driver's|. Over a horizon,
    /// so that one frame's pedal pulse does not decide the cell.
    pub fn speed_distance(&self, h: Horizon, base_speed_mps: f64, base_steer: f64, cell: usize, t: &DriverTarget) -> f64 {
        let (k, d) = decode(cell);
        let steer = steer_with(base_steer, d);
        let reached = self.at_scale(k).speed_after(h.speed_mps, (k * base_speed_mps).max(0.0), h.horizon_s, h.dt_s);
        (reached - t.speed_mps).abs() / t.speed_mps.max(SPEED_FLOOR_MPS) + (steer - t.action.steer).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_decodes_exactly_as_specified() {
        let scales = [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3];
        let deltas = [-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3];
        for (i, s) in scales.iter().enumerate() {
            for (j, d) in deltas.iter().enumerate() {
                assert_eq!(decode(i * 7 + j), (*s, *d));
            }
        }
        assert_eq!(decode(IDENTITY), (1.0, 0.0));
        assert_eq!(CELLS, 49);
    }

    #[test]
    fn pursuit_steers_towards_the_target_point() {
        let v = VehicleParams::default();
        assert_eq!(pursuit_steer(&v, [10.0, 0.0], [20.0, 0.0]), 0.0);
        // 10 m ahead, 1 m to the right: curvature 2 / 101, a right turn.
        let s = pursuit_steer(&v, [10.0, 1.0], [20.0, 3.0]);
        assert!((s - v.steer_for_curvature(2.0 / 101.0)).abs() < 1e-12 && s > 0.0);
        // Too near: the next point is used; unknown: 0.
        assert_eq!(pursuit_steer(&v, [1.0, 1.0], [10.0, -1.0]), v.steer_for_curvature(-2.0 / 101.0));
        assert_eq!(pursuit_steer(&v, [f64::NAN, 0.0], [f64::NAN, 0.0]), 0.0);
    }

    #[test]
    fn residual_scales_speed_shifts_steer_and_clips() {
        let c = Controller { vehicle: VehicleParams::default(), time_constant_s: 1.0, comfort_accel_mps2: 4.0, accel_gain: 0.0 };
        // At 10 m/s with base 10 m/s: identity holds speed (throttle only against resistance).
        let id = c.apply(10.0, 10.0, 0.2, IDENTITY);
        let (t, b) = c.vehicle.pedals_for_accel(0.0, 10.0);
        assert_eq!((id.throttle, id.brake, id.steer), (t, b, 0.2));
        // Scale 1.3: target 13 m/s -> +3 m/s² (below the 4 m/s² limit); a comfort limit of
        // 2 m/s² caps it, and leaves braking alone.
        let up = c.apply(10.0, 10.0, 0.2, 6 * 7 + 3);
        assert_eq!((up.throttle, up.brake), c.vehicle.pedals_for_accel(3.0, 10.0));
        let comfort = Controller { comfort_accel_mps2: 2.0, ..c };
        assert_eq!(comfort.pedals(10.0, 13.0), c.vehicle.pedals_for_accel(2.0, 10.0));
        assert_eq!(comfort.pedals(10.0, 4.0), c.vehicle.pedals_for_accel(-6.0, 10.0));
        // Scale 0.7: target 7 m/s -> -3 m/s²: braking.
        let down = c.apply(10.0, 10.0, 0.2, 3);
        assert!(down.brake > 0.0 && down.throttle == 0.0);
        assert_eq!(c.apply(10.0, 10.0, 0.9, 6).steer, 1.0);
        assert_eq!(c.apply(10.0, 10.0, -0.9, 0).steer, -1.0);
        // The best cell reproduces an action the grid can express.
        let target = c.apply(10.0, 10.0, 0.0, 5 * 7 + 1);
        assert_eq!(c.best_cell(10.0, 10.0, 0.0, &target), 5 * 7 + 1);
    }

    #[test]
    fn the_speed_target_picks_the_cell_that_reaches_the_driver_s_speed() {
        let c = Controller { vehicle: VehicleParams::default(), time_constant_s: 1.0, comfort_accel_mps2: 2.0, accel_gain: 0.0 };
        let t = |speed_mps: f64, steer: f64| DriverTarget { action: Action { throttle: 0.3, brake: 0.0, steer }, speed_mps, route_scale: 1.0 };
        let h = Horizon { speed_mps: 10.0, horizon_s: 1.0, dt_s: 0.2 };
        // The speed target's cell: the least speed distance, ties (cells whose commands reach
        // the same speed) to the cell nearest the identity.
        let best = |h: Horizon, base: f64, steer: f64, t: &DriverTarget| nearest_cell(|k| c.speed_distance(h, base, steer, k, t));
        // Cruising at the base's 10 m/s: the identity keeps it; each cell's command reaches
        // its own speed, so a driver who reached what a cell reaches gets that cell.
        assert!((c.speed_after(10.0, 10.0, 1.0, 0.2) - 10.0).abs() < 1e-9);
        let reach = |k: f64| c.speed_after(10.0, k * 10.0, 1.0, 0.2);
        for (i, k) in [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3].into_iter().enumerate() {
            assert_eq!(best(h, 10.0, 0.05, &t(reach(k), 0.15)), i * SIDE + 4, "scale {k}");
        }
        assert!(reach(0.7) < reach(1.0) && reach(1.0) < reach(1.3));
        // Beyond the grid: its edge.
        assert_eq!(decode(best(h, 10.0, 0.0, &t(20.0, 0.0))).0, 1.3);
        // At rest behind a base at rest: every scale commands 0 m/s, the identity is kept.
        let rest = Horizon { speed_mps: 0.0, ..h };
        assert_eq!(best(rest, 0.0, 0.0, &t(0.0, 0.0)), IDENTITY);
        assert!((c.speed_distance(h, 10.0, 0.0, IDENTITY, &t(12.0, 0.0)) - (12.0 - reach(1.0)) / 12.0).abs() < 1e-12);
    }

    #[test]
    fn the_acceleration_gain_lets_a_launch_tell_the_speed_rows_apart() {
        let fixed = Controller { vehicle: VehicleParams::default(), time_constant_s: 1.0, comfort_accel_mps2: 2.0, accel_gain: 0.0 };
        let scaled = Controller { accel_gain: 1.0, ..fixed };
        // From rest towards a base target of 10 m/s every row asks for more than the limit:
        // without the gain all rows launch alike; with it row k launches at 2k m/s².
        let launch = |c: &Controller, cell: usize| {
            let a = c.apply(0.0, 10.0, 0.0, cell);
            c.vehicle.accel_from_pedals(a.throttle, a.brake, 0.0)
        };
        let (slow, fast) = (IDENTITY - 3 * SIDE, IDENTITY + 3 * SIDE);
        assert!((launch(&fixed, slow) - launch(&fixed, fast)).abs() < 1e-9);
        for (cell, want) in [(slow, 1.4), (IDENTITY, 2.0), (fast, 2.6)] {
            assert!((launch(&scaled, cell) - want).abs() < 1e-6, "cell {cell}: {} against {want}", launch(&scaled, cell));
        }
        // The identity row is the controller itself; braking is never scaled; a strong gain
        // keeps a tenth of the limit.
        assert_eq!(scaled.at_scale(1.0).comfort_accel_mps2, 2.0);
        assert_eq!(scaled.apply(10.0, 5.0, 0.0, slow), fixed.apply(10.0, 5.0, 0.0, slow));
        assert!((Controller { accel_gain: 5.0, ..fixed }.at_scale(0.7).comfort_accel_mps2 - 0.2).abs() < 1e-12);
        // The speed target sees it: a driver who gained 1.4 m/s in the second from rest is
        // the 0.7 row's, one who gained 2.6 the 1.3 row's.
        let h = Horizon { speed_mps: 0.0, horizon_s: 1.0, dt_s: 0.2 };
        let t = |speed_mps: f64| DriverTarget { action: Action { throttle: 0.5, brake: 0.0, steer: 0.0 }, speed_mps, route_scale: 1.0 };
        let best = |c: &Controller, v: f64| decode(nearest_cell(|k| c.speed_distance(h, 10.0, 0.0, k, &t(v)))).0;
        assert_eq!((best(&scaled, 1.4), best(&scaled, 2.6)), (0.7, 1.3));
        assert_eq!((best(&fixed, 1.4), best(&fixed, 2.6)), (1.0, 1.0));
    }

    #[test]
    fn the_route_target_picks_the_driver_s_scale_row_whatever_the_frame() {
        let t = |route_scale: f64, steer: f64| DriverTarget { action: Action { throttle: 0.0, brake: 0.7, steer }, speed_mps: 3.0, route_scale };
        for (i, k) in [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3].into_iter().enumerate() {
            // Between two rows the nearer wins; the steer column is the one nearest the driver's.
            assert_eq!(nearest_cell(|c| scale_distance(0.05, c, &t(k + 0.03, 0.15))), i * SIDE + 4, "scale {k}");
        }
        assert_eq!(decode(nearest_cell(|c| scale_distance(0.0, c, &t(1.6, 0.0)))), (1.3, 0.0), "beyond the grid: its edge");
        assert_eq!(nearest_cell(|c| scale_distance(0.0, c, &t(1.0, 0.0))), IDENTITY);
        assert!((scale_distance(0.0, IDENTITY, &t(0.88, 0.1)) - 0.22).abs() < 1e-12);
    }
}
