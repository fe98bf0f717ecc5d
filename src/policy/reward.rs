//! The style-aware reward (the paper's eq. for R) and its parameter table
//! (`data/rewards.toml`, compiled in, or a user's file of the same shape), checked against
//! per-style upper bounds when loaded, and the kinematic roll-out of one action (its
//! command held for a short horizon) that gives the speed, acceleration and TTC the
//! reward reads.

use super::error::PolicyError;
use crate::instructions::Style;
use crate::kinematics::VehicleParams;
use crate::scenarios::ScenarioType;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

const SOURCE: &str = include_str!("data/rewards.toml");
pub const SOURCE_NAME: &str = "src/policy/data/rewards.toml";
/// DMW-Vanilla's fixed (w_s, w_e, w_c).
pub const VANILLA_WEIGHTS: [f64; 3] = [0.35, 0.35, 0.30];

/// The parameters of R for one (scenario type, style).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardParams {
    pub w_s: f64,
    pub w_e: f64,
    pub w_c: f64,
    /// Minimum TTC that counts as safe.
    pub beta_safety_s: f64,
    /// v_pref as a factor of the expert's target speed.
    pub v_pref_factor: f64,
    pub alpha_per_mps: f64,
    /// |steer| limit of the comfort term.
    pub beta_lat: f64,
    /// |longitudinal acceleration| limit of the comfort term.
    pub beta_long_mps2: f64,
}

impl RewardParams {
    fn values(&self) -> [(&'static str, f64); 8] {
        [
            ("w_s", self.w_s),
            ("w_e", self.w_e),
            ("w_c", self.w_c),
            ("beta_safety_s", self.beta_safety_s),
            ("v_pref_factor", self.v_pref_factor),
            ("alpha_per_mps", self.alpha_per_mps),
            ("beta_lat", self.beta_lat),
            ("beta_long_mps2", self.beta_long_mps2),
        ]
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    bounds: BTreeMap<Style, RewardParams>,
    row: Vec<RawRow>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRow {
    scenario_type: ScenarioType,
    style: Style,
    w_s: f64,
    w_e: f64,
    w_c: f64,
    beta_safety_s: f64,
    v_pref_factor: f64,
    alpha_per_mps: f64,
    beta_lat: f64,
    beta_long_mps2: f64,
}

impl RawRow {
    fn params(&self) -> RewardParams {
        RewardParams {
            w_s: self.w_s,
            w_e: self.w_e,
            w_c: self.w_c,
            beta_safety_s: self.beta_safety_s,
            v_pref_factor: self.v_pref_factor,
            alpha_per_mps: self.alpha_per_mps,
            beta_lat: self.beta_lat,
            beta_long_mps2: self.beta_long_mps2,
        }
    }
}

/// The checked table: one row per (scenario type, style).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RewardTable {
    pub bounds: BTreeMap<Style, RewardParams>,
    #[serde(serialize_with = "rows_as_list")]
    pub rows: BTreeMap<(ScenarioType, Style), RewardParams>,
}

/// JSON has no tuple keys: rows are written as a list of {scenario_type, style, params}.
fn rows_as_list<S: serde::Serializer>(rows: &BTreeMap<(ScenarioType, Style), RewardParams>, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    #[derive(Serialize)]
    struct Row<'a> {
        scenario_type: ScenarioType,
        style: Style,
        #[serde(flatten)]
        params: &'a RewardParams,
    }
    let mut seq = s.serialize_seq(Some(rows.len()))?;
    for ((t, st), p) in rows {
        seq.serialize_element(&Row { scenario_type: *t, style: *st, params: p })?;
    }
    seq.end()
}

impl RewardTable {
    pub fn builtin() -> Self {
        Self::parse(SOURCE, SOURCE_NAME).expect("the compiled-in reward table is checked by its tests")
    }

    pub fn read(path: &std::path::Path) -> Result<Self, PolicyError> {
        let text = std::fs::read_to_string(path).map_err(crate::error::io_at(path))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, PolicyError> {
        let bad = |reason: String| PolicyError::Table { path: origin.into(), reason };
        let raw: RawTable = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        for s in Style::ALL {
            if !raw.bounds.contains_key(&s) {
                return Err(bad(format!("no [bounds.{s}]")));
            }
        }
        let mut rows = BTreeMap::new();
        for r in raw.row {
            let (ty, style, params) = (r.scenario_type, r.style, r.params());
            let at = format!("row ({ty}, {style})");
            let bound = raw.bounds[&style];
            for ((name, v), (_, b)) in params.values().into_iter().zip(bound.values()) {
                if !v.is_finite() || v < 0.0 {
                    return Err(bad(format!("{at}: {name} = {v} must be a non-negative number")));
                }
                if v > b {
                    return Err(bad(format!("{at}: {name} = {v} exceeds the {style} upper bound {b}")));
                }
            }
            let sum = params.w_s + params.w_e + params.w_c;
            if (sum - 1.0).abs() > 1e-9 {
                return Err(bad(format!("{at}: w_s + w_e + w_c = {sum}, must be 1")));
            }
            if rows.insert((ty, style), params).is_some() {
                return Err(bad(format!("{at} appears twice")));
            }
        }
        for t in ScenarioType::ALL {
            let mut prev: Option<(Style, RewardParams)> = None;
            for s in Style::ALL {
                let p = *rows.get(&(t, s)).ok_or_else(|| bad(format!("no row ({t}, {s})")))?;
                if let Some((ps, q)) = prev {
                    if !(p.v_pref_factor > q.v_pref_factor && p.w_e > q.w_e && p.beta_safety_s < q.beta_safety_s) {
                        return Err(bad(format!("({t}): from {ps} to {s}, v_pref_factor and w_e must rise and beta_safety_s must fall")));
                    }
                }
                prev = Some((s, p));
            }
        }
        Ok(RewardTable { bounds: raw.bounds, rows })
    }

    /// The parameters for a scenario type and style; `vanilla` keeps the thresholds and
    /// replaces the weights by DMW-Vanilla's fixed ones.
    pub fn get(&self, t: ScenarioType, s: Style, vanilla: bool) -> RewardParams {
        let mut p = self.rows[&(t, s)];
        if vanilla {
            [p.w_s, p.w_e, p.w_c] = VANILLA_WEIGHTS;
        }
        p
    }
}

/// What the reward needs to know of the logged scene at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    pub speed_mps: f64,
    /// The expert's target speed, or the speed limit where the frame has none.
    pub reference_speed_mps: f64,
    /// Distance to the front vehicle and its speed, when there is one.
    pub front: Option<(f64, f64)>,
}

/// The result of holding an action for one control interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub speed_mps: f64,
    pub accel_mps2: f64,
    /// None: not closing in on a front vehicle (or none), which counts as safe.
    pub ttc_s: Option<f64>,
    pub steer: f64,
}

/// One step of the vehicle model from the logged scene; the front vehicle keeps its speed.
pub fn one_step(vehicle: &VehicleParams, scene: &Scene, throttle: f64, brake: f64, steer: f64, dt: f64) -> Outcome {
    let v0 = scene.speed_mps;
    let a = vehicle.accel_from_pedals(throttle, brake, v0);
    let v1 = (v0 + a * dt).max(0.0);
    let ttc_s = scene.front.and_then(|(gap, vf)| {
        let gap1 = gap - (0.5 * (v0 + v1) - vf) * dt;
        if gap1 <= 0.0 {
            Some(0.0)
        } else {
            crate::record::ttc_s(gap1, v1 - vf)
        }
    });
    Outcome { speed_mps: v1, accel_mps2: (v1 - v0) / dt, ttc_s, steer }
}

/// The action's command held for `steps` control intervals: pedals from `pedals(speed)`
/// each interval (the speed controller tracking the commanded target), the front vehicle
/// at constant speed. Speed: at the end; acceleration: the largest in magnitude; TTC: the
/// smallest (None when never closing in).
pub fn rollout(vehicle: &VehicleParams, scene: &Scene, pedals: impl Fn(f64) -> (f64, f64), steer: f64, dt: f64, steps: usize) -> Outcome {
    let mut s = *scene;
    let mut out = Outcome { speed_mps: s.speed_mps, accel_mps2: 0.0, ttc_s: None, steer };
    for _ in 0..steps.max(1) {
        let (t, b) = pedals(s.speed_mps);
        let o = one_step(vehicle, &s, t, b, steer, dt);
        if o.accel_mps2.abs() > out.accel_mps2.abs() {
            out.accel_mps2 = o.accel_mps2;
        }
        out.ttc_s = match (out.ttc_s, o.ttc_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let front = s.front.map(|(gap, vf)| (gap - (0.5 * (s.speed_mps + o.speed_mps) - vf) * dt, vf));
        s = Scene { speed_mps: o.speed_mps, front, ..s };
        out.speed_mps = o.speed_mps;
    }
    out
}

/// The three terms of R, unweighted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Terms {
    pub safety: f64,
    pub efficiency: f64,
    pub comfort: f64,
}

pub fn terms(p: &RewardParams, scene: &Scene, o: &Outcome) -> Terms {
    let v_pref = p.v_pref_factor * scene.reference_speed_mps;
    Terms {
        safety: f64::from(o.ttc_s.is_none_or(|t| t >= p.beta_safety_s)),
        efficiency: (-p.alpha_per_mps * (o.speed_mps - v_pref).abs()).exp(),
        comfort: f64::from(o.steer.abs() < p.beta_lat && o.accel_mps2.abs() < p.beta_long_mps2),
    }
}

/// R = w_s·safety + w_e·efficiency + w_c·comfort.
pub fn reward(p: &RewardParams, scene: &Scene, o: &Outcome) -> f64 {
    let t = terms(p, scene, o);
    p.w_s * t.safety + p.w_e * t.efficiency + p.w_c * t.comfort
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_table_loads_and_orders_the_styles() {
        let t = RewardTable::builtin();
        assert_eq!(t.rows.len(), 12);
        for ty in ScenarioType::ALL {
            let (c, a) = (t.get(ty, Style::Conservative, false), t.get(ty, Style::Aggressive, false));
            assert!(a.w_e > c.w_e && a.v_pref_factor > c.v_pref_factor && a.beta_safety_s < c.beta_safety_s);
            let v = t.get(ty, Style::Aggressive, true);
            assert_eq!([v.w_s, v.w_e, v.w_c], VANILLA_WEIGHTS);
            assert_eq!(v.beta_safety_s, a.beta_safety_s);
        }
    }

    #[test]
    fn bounds_and_sums_are_enforced() {
        let over = SOURCE.replacen("v_pref_factor = 1.10", "v_pref_factor = 1.30", 1);
        let e = RewardTable::parse(&over, "r.toml").unwrap_err().to_string();
        assert!(e.contains("r.toml") && e.contains("(overtaking, aggressive)") && e.contains("upper bound 1.2"), "{e}");
        let sum = SOURCE.replacen("w_c = 0.30\nbeta_safety_s = 4.0", "w_c = 0.20\nbeta_safety_s = 4.0", 1);
        let e = RewardTable::parse(&sum, "r.toml").unwrap_err().to_string();
        assert!(e.contains("must be 1"), "{e}");
        let order = SOURCE.replacen("v_pref_factor = 0.90", "v_pref_factor = 0.70", 1);
        let e = RewardTable::parse(&order, "r.toml").unwrap_err().to_string();
        assert!(e.contains("must rise"), "{e}");
    }

    #[test]
    fn reward_matches_hand_computed_cases_for_each_style() {
        let t = RewardTable::builtin();
        let scene = Scene { speed_mps: 10.0, reference_speed_mps: 10.0, front: Some((30.0, 5.0)) };
        // Speed 10 m/s, front 30 m ahead at 5 m/s: TTC 6 s, accel 1 m/s², steer 0.1.
        let o = Outcome { speed_mps: 10.0, accel_mps2: 1.0, ttc_s: Some(6.0), steer: 0.1 };
        let ty = ScenarioType::Overtaking;
        // conservative: v_pref 7.5, alpha 0.5: e^-1.25; TTC 6 >= 4; |steer| .1 < .15, 1 < 1.5.
        let want_c = 0.5 + 0.2 * (-1.25f64).exp() + 0.3;
        // neutral: v_pref 9: e^-0.5; safe; comfortable.
        let want_n = 0.4 + 0.3 * (-0.5f64).exp() + 0.3;
        // aggressive: v_pref 11: e^-0.5; safe; comfortable.
        let want_a = 0.3 + 0.5 * (-0.5f64).exp() + 0.2;
        for (s, want) in [(Style::Conservative, want_c), (Style::Neutral, want_n), (Style::Aggressive, want_a)] {
            let got = reward(&t.get(ty, s, false), &scene, &o);
            assert!((got - want).abs() < 1e-12, "{s}: {got} vs {want}");
        }
        // TTC 3 s: unsafe for conservative (4 s) and neutral (3 s is >= 3: safe), safe for aggressive.
        let close = Outcome { ttc_s: Some(3.0), ..o };
        assert_eq!(terms(&t.get(ty, Style::Conservative, false), &scene, &close).safety, 0.0);
        assert_eq!(terms(&t.get(ty, Style::Neutral, false), &scene, &close).safety, 1.0);
        // Hard acceleration breaks comfort for conservative only.
        let hard = Outcome { accel_mps2: 2.0, ..o };
        assert_eq!(terms(&t.get(ty, Style::Conservative, false), &scene, &hard).comfort, 0.0);
        assert_eq!(terms(&t.get(ty, Style::Aggressive, false), &scene, &hard).comfort, 1.0);
        // No front vehicle is safe.
        let free = Outcome { ttc_s: None, ..o };
        assert_eq!(terms(&t.get(ty, Style::Conservative, false), &scene, &free).safety, 1.0);
    }

    #[test]
    fn one_step_rolls_the_vehicle_model_forward() {
        let veh = VehicleParams::default();
        let scene = Scene { speed_mps: 10.0, reference_speed_mps: 10.0, front: Some((12.0, 4.0)) };
        let o = one_step(&veh, &scene, 0.0, 0.5, 0.2, 0.2);
        let a = veh.accel_from_pedals(0.0, 0.5, 10.0);
        assert!((o.speed_mps - (10.0 + 0.2 * a)).abs() < 1e-12 && (o.accel_mps2 - a).abs() < 1e-9);
        let gap = 12.0 - (0.5 * (10.0 + o.speed_mps) - 4.0) * 0.2;
        assert!((o.ttc_s.unwrap() - gap / (o.speed_mps - 4.0)).abs() < 1e-12);
        assert_eq!(o.steer, 0.2);
        // A one-interval roll-out is the one step; longer ones keep the worst TTC and accel.
        assert_eq!(rollout(&veh, &scene, |_| (0.0, 0.5), 0.2, 0.2, 1), o);
        let r = rollout(&veh, &scene, |v| if v > 9.0 { (1.0, 0.0) } else { (0.0, 0.0) }, 0.0, 0.2, 5);
        let mut v = 10.0;
        let mut worst: f64 = 0.0;
        for _ in 0..5 {
            let (t, b) = if v > 9.0 { (1.0, 0.0) } else { (0.0, 0.0) };
            let v1 = (v + veh.accel_from_pedals(t, b, v) * 0.2).max(0.0);
            worst = if ((v1 - v) / 0.2f64).abs() > worst.abs() { (v1 - v) / 0.2 } else { worst };
            v = v1;
        }
        assert!((r.speed_mps - v).abs() < 1e-12 && (r.accel_mps2 - worst).abs() < 1e-9, "{r:?}");
        assert!(r.ttc_s.unwrap() < o.ttc_s.unwrap());
        // Already touching: TTC 0.
        assert_eq!(one_step(&veh, &Scene { front: Some((0.5, 0.0)), ..scene }, 1.0, 0.0, 0.0, 0.2).ttc_s, Some(0.0));
    }
}
