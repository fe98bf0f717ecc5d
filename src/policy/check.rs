//! The reward table beside the drivers' own statistics: per scenario type, the spread over
//! training drivers of their mean speed over the expert's target speed, and the medians
//! over drivers of their 90th-percentile |longitudinal acceleration| and |steer|, next to
//! each style's v_pref factor, beta_long and beta_lat.

use super::context::Ctx;
use super::data::N_STATE;
use crate::instructions::Style;
use crate::scenarios::ScenarioType;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RewardCheck {
    pub scenario_type: ScenarioType,
    pub drivers: usize,
    /// 10th, 50th and 90th percentile over drivers of mean speed / mean expert target.
    pub speed_over_expert_p10_p50_p90: [f64; 3],
    pub median_p90_abs_accel_mps2: f64,
    pub median_p90_abs_steer: f64,
    /// Per style (conservative, neutral, aggressive): v_pref_factor, beta_long_mps2, beta_lat.
    pub table: BTreeMap<Style, [f64; 3]>,
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    crate::quantile::quantile_sorted(v, q)
}

pub fn reward_check(ctx: &Ctx) -> Vec<RewardCheck> {
    let f = ctx.frames;
    // (type, driver) -> (speed sum, expert sum, |accel| values, |steer| values)
    let mut acc: BTreeMap<(ScenarioType, &str), (f64, f64, Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for &i in &ctx.train {
        let r = &f.routes[f.route_of[i]];
        let e = acc.entry((r.scenario_type, r.driver.as_str())).or_default();
        e.0 += f.scene[i].speed_mps;
        e.1 += f.expert[i][0];
        let a = f.raw_state[i * N_STATE + 3] as f64;
        if a.is_finite() {
            e.2.push(a.abs());
        }
        e.3.push(f.human[i].steer.abs());
    }
    ScenarioType::ALL
        .into_iter()
        .map(|t| {
            let rows: Vec<_> = acc.iter_mut().filter(|((ty, _), _)| *ty == t).map(|(_, v)| v).collect();
            let mut ratio: Vec<f64> = rows.iter().filter(|v| v.1 > 0.0).map(|v| v.0 / v.1).collect();
            let mut a90: Vec<f64> = Vec::new();
            let mut s90: Vec<f64> = Vec::new();
            for v in rows {
                a90.push(quantile(&mut v.2, 0.9));
                s90.push(quantile(&mut v.3, 0.9));
            }
            let n = ratio.len();
            RewardCheck {
                scenario_type: t,
                drivers: n,
                speed_over_expert_p10_p50_p90: [quantile(&mut ratio, 0.1), quantile(&mut ratio, 0.5), quantile(&mut ratio, 0.9)],
                median_p90_abs_accel_mps2: quantile(&mut a90, 0.5),
                median_p90_abs_steer: quantile(&mut s90, 0.5),
                table: Style::ALL
                    .into_iter()
                    .map(|s| {
                        (s, {
                            let p = ctx.rewards.get(t, s, false);
                            [p.v_pref_factor, p.beta_long_mps2, p.beta_lat]
                        })
                    })
                    .collect(),
            }
        })
        .collect()
}
