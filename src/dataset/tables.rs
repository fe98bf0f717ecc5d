//! The dataset's tables: the Hive-partitioned per-route tables scanned lazily with their
//! partition keys as string columns, one route's partition read whole, and the small
//! `routes.parquet` and `drivers.parquet` (with its questionnaire answers, [`Answers`]).

use super::columns::{opt_str_col, str_col};
use super::error::{DatasetError, PolarsContext};
use super::Dataset;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// A whole Parquet file, lazily.
pub fn scan_file(path: &Path) -> Result<LazyFrame, DatasetError> {
    LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default()).at(path)
}

/// A whole Parquet file, read.
pub fn read_file(path: &Path) -> Result<DataFrame, DatasetError> {
    scan_file(path)?.collect().at(path)
}

impl Dataset {
    /// A partitioned table (`frames`, `actors`, `signals`, `images`) of every route, with
    /// `driver_id` and `route_id`.
    pub fn table(&self, name: &str) -> Result<LazyFrame, DatasetError> {
        let dir = self.root.join(name);
        let hive_schema = Schema::from_iter([Field::new("driver_id".into(), DataType::String), Field::new("route_id".into(), DataType::String)]);
        let args = ScanArgsParquet {
            hive_options: HiveOptions { enabled: Some(true), hive_start_idx: 0, schema: Some(Arc::new(hive_schema)), try_parse_dates: false },
            ..Default::default()
        };
        let pattern = format!("{}/**/*.parquet", dir.display());
        LazyFrame::scan_parquet(PlRefPath::from(pattern.as_str()), args).at(&dir)
    }

    /// [`Self::table`] restricted to the routes of `drivers`.
    pub fn table_of_drivers(&self, name: &str, drivers: &[String]) -> Result<LazyFrame, DatasetError> {
        let ids: Vec<&str> = drivers.iter().map(String::as_str).collect();
        Ok(self.table(name)?.filter(col("driver_id").is_in(lit(Series::new("d".into(), ids)).implode(false), false)))
    }

    /// One route's partition of `table` in frame order; `None` when the route has none (a
    /// route without actors has no actors file).
    pub fn route_table(&self, table: &str, driver: &str, route: &str) -> Result<Option<DataFrame>, DatasetError> {
        let path = self.partition_path(table, driver, route);
        if !path.is_file() {
            return Ok(None);
        }
        Ok(Some(scan_file(&path)?.sort(["frame"], SortMultipleOptions::default()).collect().at(&path)?))
    }

    /// `routes.parquet`: one row per (driver, route).
    pub fn routes(&self) -> Result<LazyFrame, DatasetError> {
        scan_file(&self.root.join("routes.parquet"))
    }

    /// `drivers.parquet`: one row per driver.
    pub fn drivers(&self) -> Result<LazyFrame, DatasetError> {
        scan_file(&self.root.join("drivers.parquet"))
    }

    /// The (driver, route) pairs of `routes.parquet`, sorted.
    pub fn route_keys(&self) -> Result<Vec<(String, String)>, DatasetError> {
        let path = self.root.join("routes.parquet");
        let df = self.routes()?.select([col("driver_id"), col("route_id")]).collect().at(&path)?;
        let mut keys: Vec<(String, String)> = str_col(&df, "driver_id")?.into_iter().zip(str_col(&df, "route_id")?).collect();
        keys.sort();
        Ok(keys)
    }

    /// Fails, naming `stage` and the action columns, where routes have no actions
    /// (`action_source` = `none` in routes.parquet: logs without a control key, converted
    /// without `--derive-actions`). Datasets from before that column pass.
    pub fn require_actions(&self, stage: &str) -> Result<(), DatasetError> {
        let path = self.root.join("routes.parquet");
        let mut routes = self.routes()?;
        if !routes.collect_schema().at(&path)?.contains("action_source") {
            return Ok(());
        }
        let df = routes.filter(col("action_source").eq(lit("none"))).select([col("driver_id"), col("route_id")]).collect().at(&path)?;
        if df.height() == 0 {
            return Ok(());
        }
        let keys: Vec<String> = str_col(&df, "driver_id")?.into_iter().zip(str_col(&df, "route_id")?).map(|(d, r)| format!("{d}/{r}")).collect();
        let shown = keys.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
        Err(DatasetError::NoActions { dataset: self.root.clone(), stage: stage.into(), routes: keys.len(), examples: shown })
    }

    /// The (driver, route) keys whose scenario is unknown (null: roll-outs converted without
    /// route.json, `--scenario` or `--routes`).
    pub fn unknown_scenarios(&self) -> Result<std::collections::BTreeSet<(String, String)>, DatasetError> {
        let path = self.root.join("routes.parquet");
        let df = self.routes()?.filter(col("scenario").is_null()).select([col("driver_id"), col("route_id")]).collect().at(&path)?;
        Ok(str_col(&df, "driver_id")?.into_iter().zip(str_col(&df, "route_id")?).collect())
    }

    /// Each driver's profile text P^m (None where drivers.parquet has none).
    pub fn profile_texts(&self) -> Result<BTreeMap<String, Option<String>>, DatasetError> {
        let path = self.root.join("drivers.parquet");
        let df = self.drivers()?.select([col("driver_id"), col("profile_text")]).collect().at(&path)?;
        Ok(str_col(&df, "driver_id")?.into_iter().zip(opt_str_col(&df, "profile_text")?).collect())
    }

    /// The questionnaire answers of `drivers.parquet`, one column per question, typed as
    /// the questionnaire stored them.
    pub fn answers(&self) -> Result<Answers, DatasetError> {
        let path = self.root.join("drivers.parquet");
        let df = read_file(&path)?;
        let drivers = str_col(&df, "driver_id")?;
        let mut columns = Vec::new();
        for c in df.columns() {
            let name = c.name().to_string();
            if ["driver_id", "questionnaire", "profile_text"].contains(&name.as_str()) {
                continue;
            }
            let values = match c.dtype() {
                DataType::List(_) => {
                    let list = c.list().at(&path)?;
                    let mut rows = Vec::new();
                    for row in list.amortized_iter() {
                        rows.push(match row {
                            Some(r) => Some(r.as_ref().str().at(&path)?.iter().flatten().map(String::from).collect()),
                            None => None,
                        });
                    }
                    AnswerColumn::Choices(rows)
                }
                DataType::String => AnswerColumn::Choice(opt_str_col(&df, &name)?),
                d if d.is_primitive_numeric() => AnswerColumn::Number(super::columns::f64_col(&df, &name)?),
                other => return Err(DatasetError::data(&path, format!("column {name}: unexpected type {other} for an answer"))),
            };
            columns.push((name, values));
        }
        Ok(Answers { drivers, columns })
    }
}

/// The questionnaire answers of every driver of `drivers.parquet` (None: unanswered).
#[derive(Debug, Clone, PartialEq)]
pub struct Answers {
    pub drivers: Vec<String>,
    /// (question id, each driver's answer, in `drivers`' order).
    pub columns: Vec<(String, AnswerColumn)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum AnswerColumn {
    /// Integer and Likert answers.
    Number(Vec<Option<f64>>),
    /// Single-choice and free-text answers.
    Choice(Vec<Option<String>>),
    /// Multiple-choice answers.
    Choices(Vec<Option<Vec<String>>>),
}
