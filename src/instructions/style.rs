//! Driving styles of a short-term instruction and the directness of its wording.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The three styles of the paper's instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// Slower, with larger gaps and gentler accelerations.
    Conservative,
    /// The driver's usual driving.
    Neutral,
    /// Faster, with shorter gaps and firmer accelerations.
    Aggressive,
}

impl Style {
    pub const ALL: [Style; 3] = [Style::Conservative, Style::Neutral, Style::Aggressive];

    pub fn as_str(self) -> &'static str {
        match self {
            Style::Conservative => "conservative",
            Style::Neutral => "neutral",
            Style::Aggressive => "aggressive",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

impl fmt::Display for Style {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How directly an instruction states its style (after Talk2Drive's degrees of implicitness).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Directness {
    /// Names the behaviour: "please drive faster".
    Explicit,
    /// States a need the behaviour follows from: "I'm running late".
    Implicit,
    /// Describes a situation the need must be inferred from: "my flight boards in twenty minutes".
    VeryImplicit,
}

impl Directness {
    pub const ALL: [Directness; 3] = [Directness::Explicit, Directness::Implicit, Directness::VeryImplicit];

    pub fn as_str(self) -> &'static str {
        match self {
            Directness::Explicit => "explicit",
            Directness::Implicit => "implicit",
            Directness::VeryImplicit => "very_implicit",
        }
    }
}
