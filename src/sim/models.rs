//! synth's own driver models at the wheel of the synthetic world: the expert (its plan at
//! the ego's state, as logged beside every driver) and a driver's latent style model (with
//! its perception delay and its noise stream), which on the dataset's seed drives the
//! driver's logged episode again. Both need the synthetic world; on a recorded route they
//! brake.

use super::engine::{Driver, Observation};
use crate::kinematics::Pedals;
use crate::synth::driver::Driver as StyleModel;

const BRAKE: Pedals = Pedals { throttle: 0.0, brake: 1.0, steer: 0.0 };

/// The expert at the wheel.
pub struct ExpertDriver;

impl Driver for ExpertDriver {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        o.scene.closed_loop().map_or(BRAKE, |cl| cl.expert().pedals)
    }
}

/// A driver's latent style model at the wheel, perceiving with its reaction delay.
pub struct StyleDriver {
    model: StyleModel,
    delay_s: f64,
}

impl StyleDriver {
    /// `model` with its perception delay `delay_s` ([`super::synthetic::SyntheticRoute::driver_model`]).
    pub fn new(model: StyleModel, delay_s: f64) -> Self {
        StyleDriver { model, delay_s }
    }
}

impl Driver for StyleDriver {
    fn act(&mut self, o: &Observation<'_>) -> Pedals {
        let Some(cl) = o.scene.closed_loop() else { return BRAKE };
        let delay_frames = (self.delay_s / cl.dt).round() as usize;
        let seen = cl.views_delayed(delay_frames);
        let lights = cl.lights_at((cl.t_s() - self.delay_s).max(0.0));
        self.model.decide(cl.world, &cl.vehicle, cl.dt, &cl.ego_view(), &seen, &lights).pedals
    }
}
