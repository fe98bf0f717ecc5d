//! The driving style of each exported episode, for `--instructions SOURCE`: the driver's
//! self-rated style (`questionnaire`), the log's mean speed ranked among the drivers of its
//! route (`behaviour`), or a CSV file of styles by driver or by (driver, route). The
//! episode's task then carries an instruction of that style from the paper's set.

use crate::dataset::columns::{f64_col, str_col};
use crate::dataset::tables::AnswerColumn;
use crate::dataset::{keys, Dataset, PolarsContext};
use crate::export::params::{StyleSource, Wording};
use crate::export::ExportError;
use crate::instructions::{Directness, InstructionSet, Style};
use polars::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The questionnaire item `questionnaire` reads.
pub const SELF_RATED: &str = "self_rated_style";
/// The fewest drivers of a route that `behaviour` ranks.
pub const MIN_RANKED: usize = 3;

/// Styles by driver and by (driver, route); a route's style wins over its driver's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Styles {
    by_driver: BTreeMap<String, Style>,
    by_route: BTreeMap<(String, String), Style>,
}

impl Styles {
    pub fn read(ds: &Dataset, source: &StyleSource) -> Result<Styles, ExportError> {
        match source {
            StyleSource::Questionnaire => questionnaire(ds),
            StyleSource::Behaviour => behaviour(ds),
            StyleSource::File(path) => file(path),
        }
    }

    pub fn of(&self, driver: &str, route: &str) -> Option<Style> {
        self.by_route.get(&(driver.to_string(), route.to_string())).or_else(|| self.by_driver.get(driver)).copied()
    }

    /// The drivers and `driver/route` pairs given a style that none of `exported` is (a typo
    /// in a style file, or a log this export leaves out).
    pub fn unmatched(&self, exported: &[(String, String)]) -> Vec<String> {
        let drivers: std::collections::BTreeSet<&str> = exported.iter().map(|(d, _)| d.as_str()).collect();
        let mut out: Vec<String> = self.by_driver.keys().filter(|d| !drivers.contains(d.as_str())).cloned().collect();
        out.extend(self.by_route.keys().filter(|k| !exported.contains(k)).map(|(d, r)| format!("{d}/{r}")));
        out
    }
}

/// Episodes by the style of their instruction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InstructionCounts {
    pub source: String,
    pub directness: Wording,
    /// Style -> episodes.
    pub episodes: BTreeMap<String, u64>,
    /// Episodes whose driver (or route) has no style in the source, or whose scenario is
    /// unknown: their task is the scenario alone.
    pub episodes_without: u64,
    /// A style file's drivers and `driver/route` pairs that no exported episode is.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub unmatched: Vec<String>,
}

impl InstructionCounts {
    pub fn new(source: &StyleSource, directness: Wording, styles: &Styles, exported: &[(String, String)]) -> Self {
        InstructionCounts {
            source: source.name(),
            directness,
            episodes: Style::ALL.iter().map(|s| (s.to_string(), 0)).collect(),
            episodes_without: 0,
            unmatched: if matches!(source, StyleSource::File(_)) { styles.unmatched(exported) } else { Vec::new() },
        }
    }

    /// One more episode, of `style` or without one.
    pub fn count(&mut self, style: Option<Style>) {
        match style {
            Some(s) => *self.episodes.entry(s.to_string()).or_default() += 1,
            None => self.episodes_without += 1,
        }
    }
}

/// An episode's task: `base` (its scenario) and, given a style, that style's instruction for
/// the scenario in the wording asked for, with the style it got.
pub fn instructed_task(base: String, scenario: &str, style: Option<Style>, directness: Directness, set: &InstructionSet) -> (String, Option<Style>) {
    match style.and_then(|s| set.of(scenario, s).into_iter().find(|i| i.directness == directness)) {
        Some(i) => (format!("{base}: {}", i.text), Some(i.style)),
        None => (base, None),
    }
}

/// The style of a 1-7 self-rating (1 very cautious, 7 very assertive).
pub fn style_of_rating(rating: f64) -> Option<Style> {
    match rating {
        r if (1.0..3.5).contains(&r) => Some(Style::Conservative),
        r if (3.5..4.5).contains(&r) => Some(Style::Neutral),
        r if (4.5..=7.0).contains(&r) => Some(Style::Aggressive),
        _ => None,
    }
}

/// The style of the `rank`-th slowest (from 0) of `n` drivers: the lowest third of the ranks
/// is conservative, the highest third aggressive.
pub fn style_of_rank(rank: usize, n: usize) -> Style {
    Style::ALL[(3 * rank / n.max(1)).min(2)]
}

fn questionnaire(ds: &Dataset) -> Result<Styles, ExportError> {
    let answers = ds.answers()?;
    let path = ds.root.join("drivers.parquet");
    let Some((_, column)) = answers.columns.iter().find(|(q, _)| q == SELF_RATED) else {
        return Err(ExportError::Data {
            path,
            reason: format!("--instructions questionnaire needs the answers to `{SELF_RATED}`, and no driver has one"),
        });
    };
    let AnswerColumn::Number(ratings) = column else {
        return Err(ExportError::Data { path, reason: format!("`{SELF_RATED}` is not a numeric answer") });
    };
    let by_driver = answers.drivers.iter().zip(ratings).filter_map(|(d, r)| Some((d.clone(), style_of_rating((*r)?)?))).collect();
    Ok(Styles { by_driver, by_route: BTreeMap::new() })
}

fn behaviour(ds: &Dataset) -> Result<Styles, ExportError> {
    let frames = ds.root.join("frames");
    let df = ds.table("frames")?.group_by(keys()).agg([col("speed_mps").mean().alias("mean_speed_mps")]).collect().at(&frames)?;
    let (d, r, v) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, f64_col(&df, "mean_speed_mps")?);
    let mut by_route_id: BTreeMap<&str, Vec<(f64, &str)>> = BTreeMap::new();
    for i in 0..df.height() {
        if let Some(speed) = v[i].filter(|x| x.is_finite()) {
            by_route_id.entry(r[i].as_str()).or_default().push((speed, d[i].as_str()));
        }
    }
    let mut by_route = BTreeMap::new();
    for (route, mut drivers) in by_route_id {
        if drivers.len() < MIN_RANKED {
            continue;
        }
        drivers.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(b.1)));
        let n = drivers.len();
        for (rank, (_, driver)) in drivers.into_iter().enumerate() {
            by_route.insert((driver.to_string(), route.to_string()), style_of_rank(rank, n));
        }
    }
    Ok(Styles { by_driver: BTreeMap::new(), by_route })
}

/// `driver_id,style` or `driver_id,route_id,style`, with that header; blank lines skipped.
fn file(path: &Path) -> Result<Styles, ExportError> {
    let text = std::fs::read_to_string(path).map_err(crate::error::io_at(path))?;
    let bad = |line: usize, reason: String| ExportError::Data { path: path.to_path_buf(), reason: format!("line {line}: {reason}") };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(bad(1, "empty file; expected the header driver_id,style or driver_id,route_id,style".into()));
    };
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let with_route = match columns.as_slice() {
        ["driver_id", "style"] => false,
        ["driver_id", "route_id", "style"] => true,
        _ => return Err(bad(header_line, format!("header `{header}`: expected driver_id,style or driver_id,route_id,style"))),
    };
    let mut styles = Styles::default();
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != columns.len() || cells.iter().any(|c| c.is_empty()) {
            return Err(bad(n, format!("`{line}`: expected {} non-empty values", columns.len())));
        }
        let raw = cells[cells.len() - 1];
        let style = Style::parse(raw).ok_or_else(|| bad(n, format!("style `{raw}`: expected conservative, neutral or aggressive")))?;
        let driver = cells[0].to_string();
        let previous =
            if with_route { styles.by_route.insert((driver, cells[1].to_string()), style) } else { styles.by_driver.insert(driver, style) };
        if previous.is_some() {
            return Err(bad(n, format!("`{line}`: a second style for the same {}", if with_route { "driver and route" } else { "driver" })));
        }
    }
    Ok(styles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_fall_in_thirds_and_ratings_in_three_bands() {
        let got: Vec<Style> = (0..6).map(|r| style_of_rank(r, 6)).collect();
        use Style::*;
        assert_eq!(got, [Conservative, Conservative, Neutral, Neutral, Aggressive, Aggressive]);
        assert_eq!((0..3).map(|r| style_of_rank(r, 3)).collect::<Vec<_>>(), [Conservative, Neutral, Aggressive]);
        let bands: Vec<Option<Style>> = [0.0, 1.0, 3.0, 4.0, 5.0, 7.0, 8.0].into_iter().map(style_of_rating).collect();
        assert_eq!(bands, [None, Some(Conservative), Some(Conservative), Some(Neutral), Some(Aggressive), Some(Aggressive), None]);
    }

    #[test]
    fn a_style_file_is_read_by_route_before_driver_and_bad_lines_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        std::fs::write(&p, "driver_id,route_id,style\nD01,R01,aggressive\n\nD01,R02,neutral\n").unwrap();
        let s = file(&p).unwrap();
        assert_eq!((s.of("D01", "R01"), s.of("D01", "R02"), s.of("D01", "R03")), (Some(Style::Aggressive), Some(Style::Neutral), None));
        std::fs::write(&p, "driver_id,style\nD01,conservative\nD02,wild\n").unwrap();
        let e = file(&p).unwrap_err().to_string();
        assert!(e.contains("s.csv") && e.contains("line 3") && e.contains("`wild`"), "{e}");
        std::fs::write(&p, "\ndriver,style\n").unwrap();
        assert!(file(&p).unwrap_err().to_string().contains("line 2: header"));
        std::fs::write(&p, "driver_id,style\nD01,neutral\nD01,aggressive\n").unwrap();
        assert!(file(&p).unwrap_err().to_string().contains("line 3"));
    }
}
