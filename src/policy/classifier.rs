//! The instruction → style classifier: multinomial naive Bayes over lower-cased word
//! unigrams and bigrams with add-one smoothing and uniform priors. Its class posterior is the instruction
//! embedding the policy is conditioned on. Accuracy is measured leave-one-scenario-out: the
//! nine instructions of each scenario are classified by a model trained on the other 171.

use crate::instructions::{InstructionSet, Style};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// Lower-cased words (letters, digits, apostrophes) and their bigrams.
pub fn features(text: &str) -> Vec<String> {
    let words: Vec<String> = text
        .to_lowercase()
        .split(|c: char| !(c.is_alphanumeric() || c == '\''))
        .filter(|w| !w.is_empty())
        .map(|w| w.trim_matches('\'').to_string())
        .filter(|w| !w.is_empty())
        .collect();
    let mut f = words.clone();
    f.extend(words.windows(2).map(|p| format!("{} {}", p[0], p[1])));
    f
}

/// Multinomial naive Bayes over [`features`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StyleClassifier {
    /// Feature -> count per style.
    counts: BTreeMap<String, [u32; 3]>,
    totals: [u64; 3],
}

impl StyleClassifier {
    pub fn train<'a>(examples: impl IntoIterator<Item = (&'a str, Style)>) -> Self {
        let mut counts: BTreeMap<String, [u32; 3]> = BTreeMap::new();
        let mut totals = [0u64; 3];
        for (text, style) in examples {
            for f in features(text) {
                counts.entry(f).or_default()[style.index()] += 1;
                totals[style.index()] += 1;
            }
        }
        StyleClassifier { counts, totals }
    }

    /// Posterior over (conservative, neutral, aggressive). Features never seen in training
    /// are ignored; a text with none gives the uniform posterior.
    pub fn posterior(&self, text: &str) -> [f64; 3] {
        let v = self.counts.len() as f64;
        let mut logp = [0f64; 3];
        for f in features(text) {
            let Some(c) = self.counts.get(&f) else { continue };
            for s in 0..3 {
                logp[s] += ((c[s] as f64 + 1.0) / (self.totals[s] as f64 + v)).ln();
            }
        }
        let m = logp.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let e = logp.map(|l| (l - m).exp());
        let z: f64 = e.iter().sum();
        e.map(|x| x / z)
    }

    pub fn predict(&self, text: &str) -> Style {
        let p = self.posterior(text);
        // Ties go to the lower index, so they are deterministic.
        let best = (0..3).fold(0, |b, s| if p[s] > p[b] { s } else { b });
        Style::ALL[best]
    }
}

/// Held-out accuracy of the classifier on the instruction set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassifierEval {
    pub protocol: String,
    pub instructions: usize,
    pub accuracy: f64,
    pub chance: f64,
    /// Accuracy per directness level.
    pub by_directness: BTreeMap<String, f64>,
    /// confusion[true style][predicted style], in Style::ALL order.
    pub confusion: [[usize; 3]; 3],
}

/// Leave-one-scenario-out evaluation.
pub fn evaluate(set: &InstructionSet) -> ClassifierEval {
    let scenarios: BTreeSet<&str> = set.items.iter().map(|i| i.scenario.as_str()).collect();
    let mut confusion = [[0usize; 3]; 3];
    let mut per: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for held in &scenarios {
        let model = StyleClassifier::train(set.items.iter().filter(|i| i.scenario != *held).map(|i| (i.text.as_str(), i.style)));
        for i in set.items.iter().filter(|i| i.scenario == *held) {
            let got = model.predict(&i.text);
            confusion[i.style.index()][got.index()] += 1;
            let e = per.entry(i.directness.as_str().to_string()).or_default();
            e.0 += usize::from(got == i.style);
            e.1 += 1;
        }
    }
    let correct: usize = (0..3).map(|s| confusion[s][s]).sum();
    ClassifierEval {
        protocol: "leave-one-scenario-out (20 folds, 171 training / 9 test instructions each)".into(),
        instructions: set.items.len(),
        accuracy: correct as f64 / set.items.len().max(1) as f64,
        chance: 1.0 / 3.0,
        by_directness: per.into_iter().map(|(k, (c, n))| (k, c as f64 / n.max(1) as f64)).collect(),
        confusion,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn naive_bayes_matches_a_hand_computation() {
        let m = StyleClassifier::train([("slow down", Style::Conservative), ("hurry up", Style::Aggressive), ("normal pace", Style::Neutral)]);
        // Vocabulary: slow, down, slow down, hurry, up, hurry up, normal, pace, normal pace = 9;
        // 3 feature tokens per class. "slow": conservative (1+1)/(3+9), others 1/12.
        let p = m.posterior("slow");
        let (c, o) = (2.0 / 12.0, 1.0 / 12.0);
        let z = c + 2.0 * o;
        assert!((p[0] - c / z).abs() < 1e-12 && (p[1] - o / z).abs() < 1e-12 && (p[2] - o / z).abs() < 1e-12, "{p:?}");
        assert_eq!(m.predict("please hurry up"), Style::Aggressive);
        assert_eq!(m.posterior("unseen words"), [1.0 / 3.0; 3]);
    }

    #[test]
    fn held_out_accuracy_is_well_above_chance() {
        let e = evaluate(&InstructionSet::builtin());
        assert_eq!(e.instructions, 180);
        assert_eq!(e.confusion.iter().flatten().sum::<usize>(), 180);
        assert!(e.accuracy > 0.6, "{e:?}");
        assert!(e.by_directness["explicit"] >= e.by_directness["very_implicit"], "{e:?}");
    }
}
