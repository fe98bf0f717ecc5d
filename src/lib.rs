//! pdd: a toolkit for the Personalized Driving Dataset (PDD) of "Drive My Way".
//!
//! Layers, bottom-up (each imports only those below it):
//! - floor 1: [`raw`] (the raw format), [`record`] (the normalized frame record),
//!   [`questionnaire`], [`scenarios`], [`geometry`], [`kinematics`], [`rng`], [`staging`], [`checksum`], [`artifact`] (splits and artifact metadata),
//!   [`b2d`] (Bench2Drive's metrics)
//! - floor 2: [`synth`] (the synthetic PDD generator), [`convert`] (raw into Parquet)
//! - floor 3: [`stats`] (statistics and driving metrics over the dataset), [`split`] (ID/OOD drivers, train/test routes),
//!   [`cluster`] (drivers clustered by behaviour), [`align`] (Alignment Score of roll-outs),
//!   [`export`] (training shards for PyTorch), [`augment`] (counter-driver augmentation),
//!   [`encoders`] (the contrastive profile encoder and route processor, user embeddings)
//! - floor 4: [`policy`] (the downstream personalized policy: instructions, style-aware
//!   rewards, behaviour cloning and GRPO)
//! - floor 5: [`sim`] (closed-loop log replay: collisions, infractions, Driving Score)
//! - floor 6: [`pipeline`] (every stage from one config, and the report)

pub mod align;
pub mod artifact;
pub mod augment;
pub mod b2d;
pub mod checksum;
pub mod cluster;
pub mod convert;
pub mod encoders;
pub mod export;
pub mod geometry;
pub mod kinematics;
pub mod pipeline;
pub mod policy;
pub mod questionnaire;
pub mod raw;
pub mod record;
pub mod rng;
pub mod scenarios;
pub mod sim;
pub mod split;
pub mod staging;
pub mod stats;
pub mod synth;
