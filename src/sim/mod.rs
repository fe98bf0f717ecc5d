//! `pdd sim`'s closed loop on a logged route, for any driver.
//! [`world`] reads a route of the converted dataset (the ego's path and states, every
//! actor's box per frame, the lights and stop signs that govern the ego); [`engine`] drives
//! the ego with a [`Driver`] through the vehicle model of `pdd synth` while the other actors
//! replay their logs (or, [`reactive`], follow the ego), and records collisions (oriented
//! boxes, [`obb`]), red lights, stop signs, route completion and the timeout; [`score`]
//! turns an episode into Bench2Drive's Driving Score and success; [`camera`] is what a
//! driver that sees images sees; [`rollout`] writes an episode as a recording. The
//! simulator knows drivers only through the [`Driver`] trait: a trained policy's driver
//! lives with the policy.

pub mod camera;
pub mod engine;
pub mod error;
pub mod obb;
pub mod reactive;
pub mod rollout;
pub mod score;
pub mod world;

pub use engine::{simulate, simulate_with_camera, Driver, End, Episode, Observation, ReplayDriver, Runner, SimParams};
pub use error::SimError;
