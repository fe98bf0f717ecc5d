//! A study's design: its trials (what one page shows: the reference clips and the clips rated
//! on it), the key that unblinds them (`key.json`, never shown to evaluators) and the
//! balanced, seeded assignment of trials to evaluators (`assignment.json`).
//!
//! Balance: the trials, in a seeded order, go to evaluators `(i·k + j) mod E` for
//! `j < k` (k raters per trial, E evaluators), so every evaluator gets ⌊T·k/E⌋ or ⌈T·k/E⌉
//! trials and no trial is rated twice by one evaluator. Within a trial, the rated clips start
//! from a seeded order and are rotated by one place per evaluator and per trial (a Latin
//! square), so each method shows in each place about equally often. Each evaluator's trials
//! come in their own seeded order.

use super::clip::ClipFeatures;
use super::params::{Criterion, Design};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Whether a clip is a reference (the driver's own log, shown above the trial) or rated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    Reference,
    Rated,
}

/// What a clip shows, for unblinding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClipKey {
    pub clip: String,
    pub role: Role,
    /// The method (rated clips).
    pub method: Option<String>,
    /// The driver the clip stands for: the conditioning driver of a roll-out, the reference
    /// driver of a reference.
    pub driver: String,
    /// Whose drive it is: the logged driver of a log (another driver's, for `other-driver`).
    pub drove: String,
    pub route: String,
    pub scenario: String,
    pub scenario_type: String,
    /// The instruction's style (instruction design).
    pub style: Option<String>,
    /// The dataset it was read from.
    pub dataset: String,
    /// Played this many times faster than real time.
    pub speedup: u32,
    pub frames: usize,
    /// Drawn with the front camera beside the top-down view.
    pub camera: bool,
    pub features: ClipFeatures,
}

/// One page of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub trial: String,
    pub driver: String,
    pub route: String,
    /// The method every clip of the trial comes from (instruction design).
    pub method: Option<String>,
    pub references: Vec<String>,
    /// The rated clips, in the design's order (methods, or styles).
    pub clips: Vec<String>,
}

/// `key.json`: the design, every clip and every trial, unblinded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Key {
    pub design: Design,
    pub criteria: Vec<Criterion>,
    pub methods: Vec<String>,
    pub clips: Vec<ClipKey>,
    pub trials: Vec<Trial>,
    /// Trials left out, and why (a roll-out or log the input lacks).
    pub skipped: Vec<String>,
    /// Every shown route's features averaged over all the drivers who logged it: what the
    /// simulated panel judges a drive against.
    pub route_means: BTreeMap<String, RouteMeans>,
}

/// A route's features averaged over the drivers who logged it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteMeans {
    pub drivers: usize,
    pub mean_speed_mps: f64,
    pub max_speed_mps: f64,
    pub accel_rms_mps2: f64,
    pub jerk_rms_mps3: f64,
    pub hard_brake_share: f64,
}

impl RouteMeans {
    pub fn of(features: &[ClipFeatures]) -> Self {
        let n = features.len().max(1) as f64;
        let m = |f: &dyn Fn(&ClipFeatures) -> f64| features.iter().map(f).sum::<f64>() / n;
        RouteMeans {
            drivers: features.len(),
            mean_speed_mps: m(&|f| f.mean_speed_mps),
            max_speed_mps: m(&|f| f.max_speed_mps),
            accel_rms_mps2: m(&|f| f.accel_rms_mps2),
            jerk_rms_mps3: m(&|f| f.jerk_rms_mps3),
            hard_brake_share: m(&|f| f.hard_brake_share),
        }
    }
}

impl Key {
    pub fn clip(&self, id: &str) -> Option<&ClipKey> {
        self.clips.iter().find(|c| c.clip == id)
    }
}

/// A clip as one evaluator is shown it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShownClip {
    pub clip: String,
    /// The instruction the drive was given (instruction design), shown with the clip.
    pub instruction: Option<String>,
    /// It plays this many times faster than real time (said beside it).
    pub speedup: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShownTrial {
    pub trial: String,
    pub references: Vec<ShownClip>,
    pub clips: Vec<ShownClip>,
}

impl ShownTrial {
    /// Whether `clip` is shown in this trial (rated or as a reference).
    pub fn shows(&self, clip: &str) -> bool {
        self.clips.iter().chain(&self.references).any(|c| c.clip == clip)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorPlan {
    /// `E01`, `E02`, ...
    pub evaluator: String,
    /// The secret part of the evaluator's link.
    pub token: String,
    pub trials: Vec<ShownTrial>,
}

/// `assignment.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    pub design: Design,
    pub seed: u64,
    pub raters_per_trial: usize,
    pub evaluators: Vec<EvaluatorPlan>,
}

impl Assignment {
    pub fn by_token(&self, token: &str) -> Option<&EvaluatorPlan> {
        // Compared in full (every byte), not stopping at the first difference.
        self.evaluators
            .iter()
            .find(|e| e.token.len() == token.len() && e.token.bytes().zip(token.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0)
    }

    pub fn evaluator(&self, name: &str) -> Option<&EvaluatorPlan> {
        self.evaluators.iter().find(|e| e.evaluator == name)
    }
}

/// An opaque name derived from the study's secret: 20 hex digits of SHA-256.
pub fn opaque(secret: &str, what: &str) -> String {
    crate::checksum::sha256_hex(format!("pdd-study\0{secret}\0{what}").as_bytes())[..20].to_string()
}

/// 128 bits from the operating system's randomness (std's randomly keyed hasher, drawn
/// afresh four times, and the clock), as hex.
pub fn fresh_secret() -> String {
    use std::hash::{BuildHasher, Hasher};
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    (0..4u64)
        .map(|k| {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u64(k);
            h.write_u128(now);
            format!("{:08x}", h.finish() as u32)
        })
        .collect()
}

/// The evaluator's name.
pub fn evaluator_name(i: usize) -> String {
    format!("E{:02}", i + 1)
}

/// The balanced assignment of `trials` to `evaluators`, `raters` per trial; `shown` gives a
/// clip as evaluators see it (its instruction and speed-up).
pub fn assign(trials: &[Trial], evaluators: usize, raters: usize, seed: u64, secret: &str, shown: &dyn Fn(&str) -> ShownClip) -> Assignment {
    let mut order: Vec<usize> = (0..trials.len()).collect();
    Rng::stream(seed, &[Rng::label("study-trials")]).shuffle(&mut order);
    let mut given: Vec<Vec<(usize, usize)>> = vec![Vec::new(); evaluators];
    for (i, &t) in order.iter().enumerate() {
        for j in 0..raters {
            let e = (i * raters + j) % evaluators;
            given[e].push((t, i));
        }
    }
    let plans = given
        .into_iter()
        .enumerate()
        .map(|(e, mut mine)| {
            Rng::stream(seed, &[Rng::label("study-order"), e as u64]).shuffle(&mut mine);
            let shown = mine
                .into_iter()
                .map(|(t, i)| {
                    let tr = &trials[t];
                    let mut clips = tr.clips.clone();
                    Rng::stream(seed, &[Rng::label("study-clips"), Rng::label(&tr.trial)]).shuffle(&mut clips);
                    if !clips.is_empty() {
                        let n = clips.len();
                        clips.rotate_left((e + i) % n);
                    }
                    ShownTrial {
                        trial: tr.trial.clone(),
                        references: tr.references.iter().map(|c| shown(c)).collect(),
                        clips: clips.iter().map(|c| shown(c)).collect(),
                    }
                })
                .collect();
            let name = evaluator_name(e);
            EvaluatorPlan {
                token: opaque(secret, &format!("token:{name}")) + &opaque(secret, &format!("token2:{name}"))[..12],
                evaluator: name,
                trials: shown,
            }
        })
        .collect();
    Assignment { design: Design::Alignment, seed, raters_per_trial: raters, evaluators: plans }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trials(n: usize, m: usize) -> Vec<Trial> {
        (0..n)
            .map(|t| Trial {
                trial: format!("t{t}"),
                driver: "D".into(),
                route: format!("R{t}"),
                method: None,
                references: vec![],
                clips: (0..m).map(|k| format!("t{t}c{k}")).collect(),
            })
            .collect()
    }

    fn plain(c: &str) -> ShownClip {
        ShownClip { clip: c.into(), instruction: None, speedup: 1 }
    }

    #[test]
    fn every_trial_gets_its_raters_and_the_load_is_even() {
        let t = trials(7, 4);
        let a = assign(&t, 5, 3, 1, "s", &plain);
        let mut per_trial: BTreeMap<String, Vec<String>> = BTreeMap::new();
        for e in &a.evaluators {
            for s in &e.trials {
                per_trial.entry(s.trial.clone()).or_default().push(e.evaluator.clone());
            }
        }
        assert_eq!(per_trial.len(), 7);
        for (trial, raters) in &per_trial {
            let distinct: std::collections::BTreeSet<_> = raters.iter().collect();
            assert_eq!((raters.len(), distinct.len()), (3, 3), "{trial}");
        }
        let loads: Vec<usize> = a.evaluators.iter().map(|e| e.trials.len()).collect();
        assert!(loads.iter().all(|&l| l == 7 * 3 / 5 || l == 7 * 3 / 5 + 1), "{loads:?}");
        assert_eq!(loads.iter().sum::<usize>(), 21);
    }

    #[test]
    fn places_are_balanced_and_the_assignment_is_seeded() {
        // 4 evaluators rating every one of 8 trials of 4 clips: each clip's method (its
        // index) shows in each place 8 times over the 32 pages.
        let t = trials(8, 4);
        let a = assign(&t, 4, 4, 3, "s", &plain);
        let mut places = [[0usize; 4]; 4];
        for e in &a.evaluators {
            for s in &e.trials {
                for (place, c) in s.clips.iter().enumerate() {
                    places[c.clip.chars().last().unwrap().to_digit(10).unwrap() as usize][place] += 1;
                }
            }
        }
        assert!(places.iter().flatten().all(|&n| n == 8), "{places:?}");
        assert_eq!(a, assign(&t, 4, 4, 3, "s", &plain));
        assert_ne!(a.evaluators[0].trials, assign(&t, 4, 4, 4, "s", &plain).evaluators[0].trials);
        // Tokens: from the secret, distinct, long.
        let b = assign(&t, 4, 4, 3, "other", &plain);
        assert_ne!(a.evaluators[0].token, b.evaluators[0].token);
        assert_eq!(a.evaluators[0].token.len(), 32);
        assert!(a.by_token(&a.evaluators[2].token).is_some_and(|e| e.evaluator == "E03"));
        assert!(a.by_token("nope").is_none());
        assert_ne!(fresh_secret(), fresh_secret());
    }
}
