//! What a trained variant leaves in POLICY_DIR/VARIANT: the final weights, the training
//! history (metrics.json) and its curves (curves.svg: BC losses per epoch; GRPO mean
//! reward, KL and the residual head's held-out accuracy per chunk), and its report line.

use super::error::PolicyError;
use super::network::PolicyNet;
use super::params::Variant;
use super::train::{History, MODEL};
use super::{files, VariantReport};
use crate::error::io_at;
use crate::stats::plots::{header, line_panel};
use std::path::Path;

pub fn variant_report(v: Variant, h: &History, parameters: usize) -> VariantReport {
    let sum = |it: &mut dyn Iterator<Item = f64>| it.sum::<f64>();
    let bc_s = sum(&mut h.bc.iter().map(|e| e.seconds));
    let grpo_s = sum(&mut h.grpo.iter().map(|c| c.seconds));
    let bc_steps = sum(&mut h.bc.iter().map(|e| e.steps_per_s * e.seconds));
    let grpo_steps = h.grpo.last().map_or(0.0, |c| c.step as f64);
    VariantReport {
        variant: v,
        parameters,
        bc_seconds: bc_s,
        bc_steps_per_s: if bc_s > 0.0 { bc_steps / bc_s } else { 0.0 },
        grpo_seconds: grpo_s,
        grpo_steps_per_s: if grpo_s > 0.0 { grpo_steps / grpo_s } else { 0.0 },
        after_bc: h.bc.last().map(|e| e.heldout.clone()),
        last: h.grpo.last().map(|c| c.heldout.clone()).or_else(|| h.bc.last().map(|e| e.heldout.clone())),
    }
}

pub fn curves(v: Variant, h: &History) -> String {
    let (w, ht) = (760.0, 400.0);
    let mut s = header(&format!("Policy {}: behaviour cloning and GRPO", v.as_str()), w, ht);
    let bc = |f: &dyn Fn(&super::train::BcEpoch) -> f64| h.bc.iter().map(|e| Some(f(e))).collect::<Vec<_>>();
    let last = h.bc.last();
    line_panel(
        &mut s,
        60.0,
        "BC: losses and held-out speed RMSE (m/s)",
        "epoch",
        &[
            ("motion MSE", bc(&|e| e.motion_loss)),
            ("residual CE", bc(&|e| e.residual_loss)),
            ("held-out speed RMSE", bc(&|e| e.heldout.speed_rmse_mps)),
        ],
        &[("constant-speed baseline", last.map(|e| e.heldout.baseline_speed_rmse_mps))],
    );
    let g = |f: &dyn Fn(&super::train::GrpoChunk) -> f64| h.grpo.iter().map(|c| Some(f(c))).collect::<Vec<_>>();
    line_panel(
        &mut s,
        420.0,
        "GRPO: reward, KL, residual accuracy",
        "chunk",
        &[("mean reward", g(&|c| c.mean_reward)), ("KL to BC", g(&|c| c.kl)), ("residual accuracy", g(&|c| c.heldout.residual_accuracy))],
        &[("accuracy after BC", last.map(|e| e.heldout.residual_accuracy))],
    );
    s.push_str("</svg>\n");
    s
}

/// Final weights, metrics and curves; the checkpoint files go.
pub fn finish_variant(dir: &Path, net: &PolicyNet, h: &History) -> Result<(), PolicyError> {
    net.weights.save(&dir.join(MODEL))?;
    let path = dir.join(files::METRICS);
    crate::files::write_json(&path, h)?;
    let v = Variant::ALL.into_iter().find(|v| dir.ends_with(v.as_str())).unwrap_or(Variant::Dmw);
    let path = dir.join(files::CURVES);
    std::fs::write(&path, curves(v, h)).map_err(io_at(&path))?;
    for name in ["checkpoint.safetensors", "optimizer.safetensors", super::train::BASE_OPTIMIZER, "state.json"] {
        let _ = std::fs::remove_file(dir.join(name));
    }
    Ok(())
}
