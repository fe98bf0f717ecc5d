//! `pdd sim`: one closed-loop episode on a route, in the log replay or the synthetic world,
//! driven by the replayed human controls, synth's expert, a driver's own model or a
//! trained policy variant.

use anyhow::{Context, Result};
use clap::Args;
use pdd::policy::drive::{self, DriveParams, Wheel};
use pdd::policy::{Style, Variant};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SimArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// The driver whose logged route is replayed.
    #[arg(long)]
    driver: String,
    /// The route (R01 ... R20).
    #[arg(long)]
    route: String,
    /// Who drives: replay (the logged controls), expert (synth's expert), driver:ID (that
    /// driver's own latent style model) or policy [default: policy with --policy, else replay].
    #[arg(long)]
    wheel: Option<Wheel>,
    /// The world: auto (the synthetic world on a synthetic PDD, else the log replay), replay
    /// or synthetic.
    #[arg(long, value_enum, default_value = "auto")]
    world: pdd::sim::WorldChoice,
    /// The noise seed of a driver's own model [default: the dataset's seed, which drives the
    /// logged episode again].
    #[arg(long)]
    seed: Option<u64>,
    /// A trained policy folder.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// The policy variant to drive.
    #[arg(long, value_enum, default_value = "dmw")]
    variant: Variant,
    /// Drive the variant's base alone (the identity residual), as `pdd policy eval`'s
    /// base-alone row does.
    #[arg(long)]
    base_alone: bool,
    /// EMB_DIR of `pdd encoders embed` (dmw and vanilla read z_p from it).
    #[arg(long)]
    embeddings: Option<PathBuf>,
    /// Condition on this driver's profile [default: --driver].
    #[arg(long)]
    condition: Option<String>,
    /// A style instruction from the instruction set for the route's scenario.
    #[arg(long, value_enum)]
    style: Option<Style>,
    /// Which of the style's three instructions: 0 explicit, 1 implicit, 2 very implicit.
    #[arg(long, default_value_t = 0)]
    directness: usize,
    /// Write the episode (metrics, infractions and the per-frame trace) as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the policy's trace here (JSON): the route's points and, every frame, the world, the
    /// observation (as `pdd.Policy.decide` reads it) and the decision.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Write every step's camera frame here, `{step:05}.png` at the camera's resolution (what
    /// the image policy's thumbnail was made from); a synthetic PDD's re-rendered camera only.
    #[arg(long, value_name = "DIR")]
    trace_camera: Option<PathBuf>,
    #[arg(long, value_name = "DIR", help = pdd::convert::source_root::HELP)]
    source_root: Option<PathBuf>,
    /// Print the episode summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn sim_cmd(a: SimArgs) -> Result<i32> {
    let p = DriveParams {
        dataset: a.dataset,
        driver: a.driver,
        route: a.route,
        wheel: a.wheel,
        world: a.world,
        seed: a.seed,
        policy: a.policy,
        variant: a.variant,
        base_alone: a.base_alone,
        embeddings: a.embeddings,
        condition: a.condition,
        style: a.style,
        directness: a.directness,
        sim: pdd::sim::SimParams::default(),
        source_root: a.source_root,
        trace: a.trace,
        trace_camera: a.trace_camera,
    };
    let r = drive::run(&p)?;
    let episode = &r.episode;
    if let Some(out) = &a.out {
        std::fs::write(out, serde_json::to_vec_pretty(episode)?).with_context(|| out.display().to_string())?;
    }
    let summary = serde_json::json!({
        "driver": episode.driver, "route": episode.route, "scenario": r.scenario,
        "driven_by": r.driven_by, "world": r.world, "instruction": r.instruction,
        "end": episode.end, "route_completion": episode.route_completion, "driving_score": episode.driving_score,
        "success": episode.success, "sim_time_s": episode.sim_time_s, "infractions": episode.infractions,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}/{} ({}, {} world) driven by {}: {:?} after {:.1} s, route completion {:.3}, DS {:.1}, {}",
            episode.driver,
            episode.route,
            r.scenario,
            r.world.as_str(),
            r.driven_by,
            episode.end,
            episode.sim_time_s,
            episode.route_completion,
            100.0 * episode.driving_score,
            if episode.success { "success" } else { "no success" }
        );
        for i in &episode.infractions {
            println!("  {:?} at {:.1} s{}", i.kind, i.time_s, i.with_id.map_or(String::new(), |id| format!(" (id {id})")));
        }
    }
    Ok(0)
}
