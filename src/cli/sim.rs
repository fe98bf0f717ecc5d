//! `pdd sim`: one closed-loop episode on a logged route, driven by the replayed human
//! controls or by a trained policy variant.

use anyhow::{Context, Result};
use clap::Args;
use pdd::policy::context::Condition;
use pdd::policy::instructions::InstructionSet;
use pdd::policy::load::LoadedPolicy;
use pdd::policy::{Style, Variant};
use pdd::sim::policy_driver::PolicyDriver;
use pdd::sim::{simulate, world, ReplayDriver, SimParams};
use pdd::stats::scan::Dataset;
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
    /// A trained policy folder; without it the logged controls are replayed (open loop).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// The policy variant to drive.
    #[arg(long, value_enum, default_value = "dmw")]
    variant: Variant,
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
    /// Print the episode summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn sim_cmd(a: SimArgs) -> Result<i32> {
    let ds = Dataset::open(&a.dataset)?;
    let mut route = world::load(&ds, &a.driver, &a.route).with_context(|| format!("{}/{}", a.driver, a.route))?;
    let (p, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    let mut instruction_text = None;
    let policy = a.policy.as_ref().map(|dir| LoadedPolicy::load(dir, a.variant).context("policy")).transpose()?;
    if let Some(size) = policy.as_ref().and_then(LoadedPolicy::image_size) {
        route = route.with_camera(&ds, size).context("the policy reads the camera")?;
    }
    let episode = match &policy {
        None => simulate(&route, &mut ReplayDriver, &p, &veh),
        Some(policy) => {
            let z = match &a.embeddings {
                Some(e) => pdd::augment::read_embeddings(e)?,
                None => Default::default(),
            };
            let instruction = a.style.map(|s| {
                let set = InstructionSet::builtin();
                let list = set.of(&route.scenario, s);
                anyhow::ensure!(a.directness < list.len(), "--directness is 0, 1 or 2");
                Ok((s, list[a.directness].text.clone()))
            });
            let instruction = instruction.transpose()?;
            instruction_text = instruction.as_ref().map(|i| i.1.clone());
            let cond = policy
                .condition(&z, &Condition { driver: a.condition.clone().unwrap_or_else(|| a.driver.clone()), instruction })
                .context("conditioning (dmw and vanilla need --embeddings)")?;
            let mut d = PolicyDriver::new(policy, cond);
            let e = simulate(&route, &mut d, &p, &veh);
            if let Some(err) = d.error {
                anyhow::bail!("the policy failed to decide: {err}");
            }
            e
        }
    };
    if let Some(out) = &a.out {
        std::fs::write(out, serde_json::to_vec_pretty(&episode)?).with_context(|| out.display().to_string())?;
    }
    let summary = serde_json::json!({
        "driver": episode.driver, "route": episode.route, "scenario": route.scenario,
        "driven_by": a.policy.as_ref().map_or("human replay".to_string(), |_| format!("policy {}", a.variant.as_str())),
        "instruction": instruction_text,
        "end": episode.end, "route_completion": episode.route_completion, "driving_score": episode.driving_score,
        "success": episode.success, "sim_time_s": episode.sim_time_s, "infractions": episode.infractions,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}/{} ({}) driven by {}: {:?} after {:.1} s, route completion {:.3}, DS {:.1}, {}",
            episode.driver,
            episode.route,
            route.scenario,
            summary["driven_by"].as_str().unwrap_or(""),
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
