//! `ratings.json`, what `pdd study score` makes of a user study's answers: per criterion,
//! the mean, standard deviation and count of the ratings of each method (overall, per
//! driver, per scenario type and per instruction style) and the raters' agreement
//! (Krippendorff's alpha). Read here for the evaluation's and the report's Ratings column.

use super::error::DatasetError;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const RATINGS_FILE: &str = "ratings.json";

/// The ratings of one group of clips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatingGroup {
    pub method: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driver: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_type: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub style: Option<String>,
    /// On the 0–10 scale.
    pub mean: f64,
    /// Sample standard deviation; none for a single rating.
    pub std: Option<f64>,
    pub n: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriterionRatings {
    /// `alignment`, `instruction`, `efficiency` or `safety`.
    pub criterion: String,
    /// Krippendorff's alpha (interval), over the clips rated by at least two evaluators;
    /// none where no clip was, or the ratings do not vary at all.
    pub alpha: Option<f64>,
    pub methods: Vec<RatingGroup>,
    pub by_driver: Vec<RatingGroup>,
    pub by_scenario_type: Vec<RatingGroup>,
    pub by_style: Vec<RatingGroup>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ratings {
    /// `alignment` or `instruction`.
    pub design: String,
    /// Ratings counted (the last of an evaluator's answers for one clip and criterion).
    pub ratings: usize,
    /// Of them, given by `pdd study simulate` rather than by people.
    pub simulated: usize,
    pub evaluators: usize,
    /// Answers refused (file, line, why).
    pub rejected: Vec<String>,
    pub criteria: Vec<CriterionRatings>,
}

impl Ratings {
    /// Reads STUDY_DIR/ratings.json.
    pub fn read(study: &Path) -> Result<Self, DatasetError> {
        let path = crate::files::expect_file(study, RATINGS_FILE, "a study folder scored by `pdd study score`")?;
        Ok(crate::files::read_json(&path)?)
    }

    /// The mean rating of `method` on `criterion`, with its count.
    pub fn of(&self, criterion: &str, method: &str) -> Option<&RatingGroup> {
        self.criteria.iter().find(|c| c.criterion == criterion)?.methods.iter().find(|g| g.method == method)
    }
}

/// A study's ratings as an evaluation report carries them: the study folder and its ratings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRatings {
    pub study: String,
    pub ratings: Ratings,
}

impl StudyRatings {
    pub fn read(study: &Path) -> Result<Self, DatasetError> {
        Ok(StudyRatings { study: study.display().to_string(), ratings: Ratings::read(study)? })
    }
}

/// The rating a row of the evaluation's tables gets from the studies: for the source
/// `source` (`human-replay`, `dmw/none`, `dmw/aggressive`, ...) without an instruction, the
/// alignment ratings of the method of that name (`dmw` stands for `dmw/none`); with a style,
/// the instruction design's "follows the instruction" ratings of the variant under that
/// style. `driver` narrows to one conditioning driver. The group and whether any rating of
/// it is simulated.
pub fn rating_of<'a>(studies: &'a [StudyRatings], source: &str, driver: Option<&str>) -> Option<(&'a RatingGroup, bool)> {
    let (variant, style) = source.split_once('/').unwrap_or((source, "none"));
    for s in studies {
        let r = &s.ratings;
        let simulated = r.simulated > 0;
        let criterion = if style == "none" { "alignment" } else { "instruction" };
        let Some(c) = r.criteria.iter().find(|c| c.criterion == criterion) else { continue };
        let hit = match (style, driver) {
            ("none", None) => c.methods.iter().find(|g| g.method == source || g.method == variant),
            ("none", Some(d)) => c.by_driver.iter().find(|g| (g.method == source || g.method == variant) && g.driver.as_deref() == Some(d)),
            (st, None) => c.by_style.iter().find(|g| g.method == variant && g.style.as_deref() == Some(st)),
            (_, Some(_)) => None,
        };
        if let Some(g) = hit {
            return Some((g, simulated));
        }
    }
    None
}
