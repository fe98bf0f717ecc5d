//! The paper's style instructions: the three driving styles ([`Style`]), how directly an
//! instruction words its style ([`Directness`]), and the instruction set
//! (`src/instructions/instructions.toml`, compiled in): nine instructions per PDD scenario,
//! three per style, one per directness. The policy learns and is evaluated on them; the
//! LeRobot export writes them as episode tasks.

pub mod style;

pub use style::{Directness, Style};

use crate::error::CommonError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

const SOURCE: &str = include_str!("instructions.toml");
pub const SOURCE_NAME: &str = "src/instructions/instructions.toml";

/// One instruction of the set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Instruction {
    pub scenario: String,
    pub style: Style,
    pub directness: Directness,
    pub text: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    scenario: Vec<RawScenario>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    scenario: String,
    conservative: Vec<String>,
    neutral: Vec<String>,
    aggressive: Vec<String>,
}

/// The instruction set, checked: every PDD scenario once, 3 x 3 non-empty instructions each.
#[derive(Debug, Clone)]
pub struct InstructionSet {
    pub items: Vec<Instruction>,
}

impl InstructionSet {
    pub fn builtin() -> Self {
        Self::parse(SOURCE, SOURCE_NAME).expect("the compiled-in instruction set is checked by its tests")
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, CommonError> {
        let bad = |reason: String| crate::error::json_at(std::path::Path::new(origin), reason);
        let raw: Raw = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let mut items = Vec::new();
        let mut seen = BTreeSet::new();
        for s in raw.scenario {
            if crate::scenarios::scenario_type_of(&s.scenario).is_none() {
                return Err(bad(format!("scenario `{}` is not a PDD scenario", s.scenario)));
            }
            if !seen.insert(s.scenario.clone()) {
                return Err(bad(format!("scenario `{}` appears twice", s.scenario)));
            }
            for (style, list) in [(Style::Conservative, &s.conservative), (Style::Neutral, &s.neutral), (Style::Aggressive, &s.aggressive)] {
                if list.len() != 3 || list.iter().any(|t| t.trim().is_empty()) {
                    return Err(bad(format!(
                        "scenario `{}`, {style}: needs exactly 3 non-empty instructions (explicit, implicit, very implicit)",
                        s.scenario
                    )));
                }
                for (d, t) in Directness::ALL.into_iter().zip(list) {
                    items.push(Instruction { scenario: s.scenario.clone(), style, directness: d, text: t.trim().to_string() });
                }
            }
        }
        if let Some(missing) = crate::scenarios::ROUTES.iter().find(|r| !seen.contains(r.scenario)) {
            return Err(bad(format!("scenario `{}` has no instructions", missing.scenario)));
        }
        Ok(InstructionSet { items })
    }

    /// The instructions of a scenario (accepts Bench2Drive's `Name_N` form) in a style.
    pub fn of(&self, scenario: &str, style: Style) -> Vec<&Instruction> {
        let base = scenario.rsplit_once('_').filter(|(_, n)| n.chars().all(|c| c.is_ascii_digit())).map_or(scenario, |(b, _)| b);
        self.items.iter().filter(|i| i.scenario == base && i.style == style).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_set_has_nine_instructions_for_every_scenario() {
        let set = InstructionSet::builtin();
        assert_eq!(set.items.len(), 180);
        for r in crate::scenarios::ROUTES {
            for s in Style::ALL {
                let v = set.of(r.scenario, s);
                assert_eq!(v.iter().map(|i| i.directness).collect::<Vec<_>>(), Directness::ALL.to_vec(), "{} {s}", r.scenario);
            }
        }
        let texts: BTreeSet<&str> = set.items.iter().map(|i| i.text.as_str()).collect();
        assert_eq!(texts.len(), 180, "instructions repeat");
        assert_eq!(set.of("Accident_3", Style::Aggressive).len(), 3);
    }

    #[test]
    fn bad_sets_are_refused_with_the_reason() {
        let one = |extra: &str| {
            format!("[[scenario]]\nscenario = \"Accident\"\nconservative = [\"a\", \"b\", \"c\"]\nneutral = [\"a\", \"b\", \"c\"]\naggressive = [\"a\", \"b\"{extra}]\n")
        };
        let e = InstructionSet::parse(&one(""), "x.toml").unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("aggressive") && e.contains("exactly 3"), "{e}");
        let e = InstructionSet::parse(&one(", \"c\""), "x.toml").unwrap_err().to_string();
        assert!(e.contains("has no instructions"), "{e}");
        let e =
            InstructionSet::parse("[[scenario]]\nscenario = \"Nope\"\nconservative=[]\nneutral=[]\naggressive=[]", "x.toml").unwrap_err().to_string();
        assert!(e.contains("not a PDD scenario"), "{e}");
    }
}
