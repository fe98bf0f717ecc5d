//! The residual action space and the controller. The motion head's base action is a target
//! speed and a steer; the residual decoder picks one cell of a 7x7 grid of (speed scale in
//! {0.7, 0.8, ..., 1.3}) x (steer delta in {-0.3, -0.2, ..., 0.3}), as in the paper's public
//! code. The final action scales the target speed, adds the delta to the steer (clipped to
//! [-1, 1]) and turns the target speed into pedals with a first-order speed controller:
//! a = clamp((v_target - v) / time_constant, -max decel, max accel), then the vehicle
//! model's inverse powertrain (`pedals_for_accel`), clipped to [0, 1].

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

/// The longitudinal controller.
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    pub vehicle: VehicleParams,
    pub time_constant_s: f64,
}

impl Controller {
    pub fn pedals(&self, speed_mps: f64, target_mps: f64) -> (f64, f64) {
        let v = &self.vehicle;
        let a = ((target_mps - speed_mps) / self.time_constant_s).clamp(-v.max_decel_mps2, v.max_accel_mps2);
        v.pedals_for_accel(a, speed_mps)
    }

    /// The final action for base (target speed, steer) and a residual cell.
    pub fn apply(&self, speed_mps: f64, base_speed_mps: f64, base_steer: f64, cell: usize) -> Action {
        let (k, d) = decode(cell);
        let (throttle, brake) = self.pedals(speed_mps, (k * base_speed_mps).max(0.0));
        Action { throttle, brake, steer: (base_steer + d).clamp(-1.0, 1.0) }
    }

    /// The cell whose final action is nearest (d) to `target` (ties: the lowest cell).
    pub fn best_cell(&self, speed_mps: f64, base_speed_mps: f64, base_steer: f64, target: &Action) -> usize {
        (0..CELLS)
            .map(|c| (c, self.apply(speed_mps, base_speed_mps, base_steer, c).distance(target)))
            .fold((0, f64::INFINITY), |b, (c, d)| if d < b.1 { (c, d) } else { b })
            .0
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
    fn residual_scales_speed_shifts_steer_and_clips() {
        let c = Controller { vehicle: VehicleParams::default(), time_constant_s: 1.0 };
        // At 10 m/s with base 10 m/s: identity holds speed (throttle only against resistance).
        let id = c.apply(10.0, 10.0, 0.2, IDENTITY);
        let (t, b) = c.vehicle.pedals_for_accel(0.0, 10.0);
        assert_eq!((id.throttle, id.brake, id.steer), (t, b, 0.2));
        // Scale 1.3: target 13 m/s -> +3 m/s² (below the 4 m/s² limit).
        let up = c.apply(10.0, 10.0, 0.2, 6 * 7 + 3);
        assert_eq!((up.throttle, up.brake), c.vehicle.pedals_for_accel(3.0, 10.0));
        // Scale 0.7: target 7 m/s -> -3 m/s²: braking.
        let down = c.apply(10.0, 10.0, 0.2, 3);
        assert!(down.brake > 0.0 && down.throttle == 0.0);
        assert_eq!(c.apply(10.0, 10.0, 0.9, 6).steer, 1.0);
        assert_eq!(c.apply(10.0, 10.0, -0.9, 0).steer, -1.0);
        // The best cell reproduces an action the grid can express.
        let target = c.apply(10.0, 10.0, 0.0, 5 * 7 + 1);
        assert_eq!(c.best_cell(10.0, 10.0, 0.0, &target), 5 * 7 + 1);
    }
}
