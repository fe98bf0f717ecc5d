//! `pdd sim`: closed-loop log-replay simulation of a logged route.
//! [`world`] reads a route of the converted dataset (the ego's path and states, every
//! actor's box per frame, the lights and stop signs that govern the ego); [`engine`] drives
//! the ego with a [`engine::Driver`] through the vehicle model of `pdd synth` while the
//! other actors replay their logs, and records collisions (oriented boxes, [`obb`]), red
//! lights, stop signs, route completion and the timeout; [`score`] turns an episode into
//! Bench2Drive's Driving Score and success; [`policy_driver`] puts a trained `pdd policy`
//! variant at the wheel.

pub mod camera;
pub mod engine;
pub mod errors;
pub mod obb;
pub mod policy_driver;
pub mod reactive;
pub mod rollout;
pub mod score;
pub mod world;

pub use engine::{simulate, Driver, End, Episode, Observation, ReplayDriver, Runner, SimParams};
pub use errors::SimError;
