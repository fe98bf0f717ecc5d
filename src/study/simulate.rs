//! `pdd study simulate`: a panel of simulated evaluators who answer every question of their
//! assignment by the driving metrics of the clips (from `key.json`), so that the whole study
//! runs end to end without people; its answers are marked simulated, and every report of
//! them says so.
//!
//! The rule. Each evaluator e has a personal offset b_e ~ N(0, bias); a rating is
//! round(10·j + b_e + ε), ε ~ N(0, noise), clamped to 0–10, where the judgement j ∈ [0, 1] is:
//! - alignment: exp(−d²/2), d² the mean over the features of ((x − r)/s)², x the clip's
//!   feature relative to its route (mean and top speed, RMS acceleration and jerk as ratios
//!   to the route's means over every driver who logged it, the share of hard braking as the
//!   difference), r its mean over the trial's reference clips, s its standard deviation over
//!   every reference clip of the study (at least a tenth of its mean magnitude);
//! - instruction: with ρ = (v − v̄)/v̄, v the clip's mean speed and v̄ that of the trial's
//!   clips: conservative 1/(1 + e^{ρ/0.05}), aggressive 1/(1 + e^{−ρ/0.05}), neutral
//!   exp(−(ρ/0.1)²);
//! - efficiency, comfort and smoothness: ½·v/v_max + ½·exp(−a_rms/2 m/s²), v_max the
//!   highest mean speed among the trial's clips;
//! - safety: ½·(1 − min(1, 10·h)) + ½·(1 − exp(−g/5 m)), h the share of hard braking and g
//!   the smallest gap to an actor ahead in the lane (the second half is ½ without one).

use super::answers::{self, Answer, SIMULATED};
use super::clip::ClipFeatures;
use super::design::{Assignment, ClipKey, Key, ShownTrial};
use super::error::StudyError;
use super::params::{Criterion, SimulateParams, RATING_MAX};
use super::{ASSIGNMENT, KEY};
use crate::error::ParamError;
use crate::rng::Rng;
use serde::Serialize;

/// The alignment rule's features of a clip, relative to its route: the speeds, RMS
/// acceleration and jerk as ratios to the route's means over all its drivers, the share of
/// hard braking as the difference (raw where the route's means are unknown).
fn vector(key: &Key, k: &ClipKey) -> [f64; 5] {
    let f = &k.features;
    let raw = [f.mean_speed_mps, f.max_speed_mps, f.accel_rms_mps2, f.jerk_rms_mps3, f.hard_brake_share];
    let Some(m) = key.route_means.get(&k.route) else { return raw };
    let ratio = |x: f64, m: f64| if m > 1e-6 { x / m } else { x };
    [
        ratio(raw[0], m.mean_speed_mps),
        ratio(raw[1], m.max_speed_mps),
        ratio(raw[2], m.accel_rms_mps2),
        ratio(raw[3], m.jerk_rms_mps3),
        raw[4] - m.hard_brake_share,
    ]
}

/// What the simulation wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulateReport {
    pub evaluators: usize,
    pub answers: usize,
    pub file: String,
}

/// The judgement j ∈ [0, 1] of clip `clip` of `trial` on `c` (see the module's rule).
pub fn judgement(key: &Key, scale: &[f64; 5], trial: &ShownTrial, clip: &str, c: Criterion) -> f64 {
    let feat = |id: &str| key.clip(id).map(|k| &k.features);
    let Some(x) = feat(clip) else { return 0.5 };
    let trial_clips: Vec<&ClipFeatures> = trial.clips.iter().filter_map(|s| feat(&s.clip)).collect();
    match c {
        Criterion::Alignment => {
            let refs: Vec<[f64; 5]> = trial.references.iter().filter_map(|r| key.clip(&r.clip)).map(|k| vector(key, k)).collect();
            if refs.is_empty() {
                return 0.5;
            }
            let Some(xv) = key.clip(clip).map(|k| vector(key, k)) else { return 0.5 };
            let d2 = (0..5)
                .map(|k| {
                    let r = refs.iter().map(|v| v[k]).sum::<f64>() / refs.len() as f64;
                    ((xv[k] - r) / scale[k]).powi(2)
                })
                .sum::<f64>()
                / 5.0;
            (-d2 / 2.0).exp()
        }
        Criterion::Instruction => {
            let mean = trial_clips.iter().map(|f| f.mean_speed_mps).sum::<f64>() / trial_clips.len().max(1) as f64;
            let rho = if mean > 1e-6 { (x.mean_speed_mps - mean) / mean } else { 0.0 };
            let style = key.clip(clip).and_then(|k| k.style.clone()).unwrap_or_default();
            match style.as_str() {
                "conservative" => 1.0 / (1.0 + (rho / 0.05).exp()),
                "aggressive" => 1.0 / (1.0 + (-rho / 0.05).exp()),
                _ => (-(rho / 0.1).powi(2)).exp(),
            }
        }
        Criterion::Efficiency => {
            let v_max = trial_clips.iter().map(|f| f.mean_speed_mps).fold(1e-6, f64::max);
            0.5 * (x.mean_speed_mps / v_max).min(1.0) + 0.5 * (-x.accel_rms_mps2 / 2.0).exp()
        }
        Criterion::Safety => {
            let gap = x.min_gap_m.map_or(0.5, |g| 1.0 - (-g / 5.0).exp());
            0.5 * (1.0 - (10.0 * x.hard_brake_share).min(1.0)) + 0.5 * gap
        }
    }
}

/// The features' spread over every reference clip of the study (the alignment rule's s).
pub fn reference_scale(key: &Key) -> [f64; 5] {
    let refs: Vec<[f64; 5]> = key.clips.iter().filter(|c| c.role == super::design::Role::Reference).map(|c| vector(key, c)).collect();
    let mut out = [1.0; 5];
    for (k, o) in out.iter_mut().enumerate() {
        let n = refs.len() as f64;
        let mean = refs.iter().map(|v| v[k]).sum::<f64>() / n.max(1.0);
        let sd = if refs.len() >= 2 { (refs.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
        *o = sd.max(0.1 * mean.abs()).max(1e-3);
    }
    out
}

pub fn run(p: &SimulateParams) -> Result<SimulateReport, StudyError> {
    p.check()?;
    let key: Key = crate::files::read_json_in(&p.study, KEY, "a study folder made by `pdd study clips`")?;
    let plan: Assignment = crate::files::read_json_in(&p.study, ASSIGNMENT, "a study folder made by `pdd study clips`")?;
    let n = p.evaluators.unwrap_or(plan.evaluators.len());
    if n > plan.evaluators.len() {
        return Err(ParamError::new("evaluators", format!("{n}: the study has {} evaluators", plan.evaluators.len())).into());
    }
    let out = p.study.join(SIMULATED);
    crate::staging::refuse_existing(&out, p.force)?;
    let seed = p.seed.unwrap_or(plan.seed);
    let scale = reference_scale(&key);
    let mut all = Vec::new();
    for (e, ev) in plan.evaluators.iter().take(n).enumerate() {
        let bias = p.bias * Rng::stream(seed, &[Rng::label("panel-bias"), e as u64]).normal();
        let mut noise = Rng::stream(seed, &[Rng::label("panel-noise"), e as u64]);
        for t in &ev.trials {
            for c in &t.clips {
                for &crit in key.design.criteria() {
                    let j = judgement(&key, &scale, t, &c.clip, crit);
                    let r = (10.0 * j + bias + p.noise * noise.normal()).round().clamp(0.0, f64::from(RATING_MAX));
                    all.push(Answer {
                        evaluator: ev.evaluator.clone(),
                        trial: t.trial.clone(),
                        clip: c.clip.clone(),
                        criterion: crit,
                        rating: r as u8,
                        simulated: true,
                        received_unix_s: None,
                    });
                }
            }
        }
    }
    let tmp = p.study.join(format!("{SIMULATED}.partial"));
    let _ = std::fs::remove_file(&tmp);
    answers::append(&tmp, &all)?;
    std::fs::rename(&tmp, &out).map_err(crate::error::io_at(&out))?;
    Ok(SimulateReport { evaluators: n, answers: all.len(), file: out.display().to_string() })
}
