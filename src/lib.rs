//! pdd: a toolkit for the Personalized Driving Dataset (PDD) of "Drive My Way".
//!
//! Layers, bottom-up; each imports only the layers below it (and nothing in a layer imports
//! a module of the same layer that imports it back):
//! - floor 1, the vocabulary: [`raw`] (the raw format), [`record`] (the normalized frame
//!   record and the actor kind), [`questionnaire`], [`scenarios`], [`geometry`],
//!   [`kinematics`], [`rng`], [`ego_state`] (the ego-state features models share), [`quantile`],
//!   [`instructions`] (the driving styles and the paper's style instructions), [`b2d`] (Bench2Drive's metrics), and the plumbing every stage shares: [`error`],
//!   [`files`], [`staging`], [`checksum`]
//! - floor 2, the data: [`synth`] (the synthetic PDD generator), [`convert`] (raw into
//!   Parquet: the dataset's writer and format), then [`dataset`] (every reader of the
//!   dataset and of the stage artifacts other stages read)
//! - floor 3, analysis: [`stats`] (statistics and the paper's driving metrics), [`split`]
//!   (ID/OOD drivers, train/test routes), [`cluster`] (drivers clustered by behaviour),
//!   [`augment`] (counter-driver augmentation), [`export`] (training shards), [`encoders`]
//!   (the contrastive profile encoder and route processor, user embeddings)
//! - floor 4: [`align`] (the Alignment Score of the roll-out datasets it is given), [`sim`]
//!   (the closed loop: worlds, the [`sim::Driver`] trait, infractions, Driving Score; it knows
//!   no policy)
//! - floor 5: [`policy`] (the downstream personalized policy: the instruction classifier, style-aware
//!   rewards, behaviour cloning and GRPO; its driver in the simulator; its closed-loop
//!   evaluation)
//! - floor 6: [`study`] (the paper's user studies: clips, a blind balanced design, a simulated
//!   panel, the ratings scored), then [`pipeline`] (every stage from one config, and the report)
//!
//! The `pdd` binary's command line (clap, progress bars, `--json`, exit codes, anyhow) sits
//! on top and only calls the stages' `run` functions.

pub mod align;
pub mod augment;
pub mod b2d;
pub mod checksum;
pub mod cluster;
pub mod convert;
pub mod dataset;
pub mod ego_state;
pub mod encoders;
pub mod error;
pub mod export;
pub mod files;
pub mod geometry;
pub mod instructions;
pub mod kinematics;
pub mod pipeline;
pub mod policy;
pub mod quantile;
pub mod questionnaire;
pub mod raw;
pub mod record;
pub mod rng;
pub mod scenarios;
pub mod sim;
pub mod split;
pub mod staging;
pub mod stats;
pub mod study;
pub mod synth;
