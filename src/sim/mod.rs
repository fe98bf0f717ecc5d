//! `pdd sim`'s closed loop, for any driver, in one of two worlds ([`scene`]): the log
//! replay of a recorded route ([`world`] reads it from the converted dataset: the ego's path
//! and states, every actor's box per frame, the lights and stop signs that govern the ego;
//! the other actors replay their logs or, [`reactive`], follow the ego), or, on a synthetic
//! PDD, the route's scene simulated again around the ego ([`synthetic`]). [`engine`] drives
//! the ego with a [`Driver`] through the vehicle model of `pdd synth` ([`params`]: how) and records collisions
//! (oriented boxes, [`obb`]), red lights, stop signs, route completion, the timeout and
//! Bench2Drive's route criteria ([`criteria`]); [`score`] turns an episode into
//! Bench2Drive's Driving Score and success; [`camera`] is what a driver that sees images
//! sees on a recorded route; [`rollout`] writes an episode as a recording; [`models`] puts
//! synth's expert or a driver's own style model at the wheel. The simulator knows other
//! drivers only through the [`Driver`] trait: a trained policy's driver lives with the
//! policy.

pub mod camera;
pub mod criteria;
pub mod engine;
pub mod error;
pub mod models;
pub mod obb;
pub mod params;
pub mod reactive;
pub mod rollout;
pub mod scene;
pub mod score;
pub mod synthetic;
pub mod world;

pub use engine::{run_episode, simulate, simulate_with_camera, Driver, Episode, Observation, ReplayDriver, Runner};
pub use error::SimError;
pub use params::{End, SimParams};
pub use scene::{Scene, Situation, WorldChoice, WorldKind, WorldRoute};
