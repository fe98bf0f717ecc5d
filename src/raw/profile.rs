//! `profiles/<driver_id>.json`: one driver's questionnaire answers.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// Contents of a profile file. Answers are keyed by question id; their types are checked
/// against the questionnaire definition by [`crate::questionnaire::Questionnaire::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileFile {
    pub driver_id: String,
    /// Questionnaire id, e.g. `pdd-profile-v1`.
    pub questionnaire: String,
    pub answers: BTreeMap<String, Value>,
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}
