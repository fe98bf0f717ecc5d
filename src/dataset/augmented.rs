//! `augmented.parquet`, the counter-driver actions of `pdd augment`: per frame of a driver's
//! route, the counter-driver, the original and augmented throttle, brake and steer, and the
//! route's scale per component. Written by augmentation, read by the policy and the export.

use super::columns::{f64_col, i64_col, str_col};
use super::error::DatasetError;
use arrow::array::{ArrayRef, Float64Array, Int64Array, StringArray};
use arrow::record_batch::RecordBatch;
use std::path::Path;
use std::sync::Arc;

pub const AUGMENTED_FILE: &str = "augmented.parquet";
/// The action components, in column order, with their ranges.
pub const ACTIONS: [(&str, f64, f64); 3] = [("throttle", 0.0, 1.0), ("brake", 0.0, 1.0), ("steer", -1.0, 1.0)];

/// One augmented frame.
#[derive(Debug, Clone, PartialEq)]
pub struct AugmentedRow {
    pub driver_id: String,
    pub counter_driver_id: String,
    pub route_id: String,
    pub frame: i64,
    /// The driver's (throttle, brake, steer); None where the log has none.
    pub original: [Option<f64>; 3],
    /// The augmented action.
    pub augmented: [Option<f64>; 3],
    /// The route's scale per component.
    pub scale: [f64; 3],
}

/// Writes `dir/augmented.parquet`.
pub fn write(dir: &Path, rows: &[AugmentedRow]) -> Result<(), DatasetError> {
    let text = |f: &dyn Fn(&AugmentedRow) -> &str| -> ArrayRef { Arc::new(rows.iter().map(|r| Some(f(r))).collect::<StringArray>()) };
    let mut cols: Vec<(String, ArrayRef)> = vec![
        ("driver_id".into(), text(&|r| &r.driver_id)),
        ("counter_driver_id".into(), text(&|r| &r.counter_driver_id)),
        ("route_id".into(), text(&|r| &r.route_id)),
        ("frame".into(), Arc::new(rows.iter().map(|r| r.frame).collect::<Int64Array>())),
    ];
    let col = |v: Vec<Option<f64>>| -> ArrayRef { Arc::new(v.into_iter().collect::<Float64Array>()) };
    let (mut originals, mut augmented, mut scales) = (Vec::new(), Vec::new(), Vec::new());
    for (c, (name, _, _)) in ACTIONS.iter().enumerate() {
        originals.push((name.to_string(), col(rows.iter().map(|r| r.original[c]).collect())));
        augmented.push((format!("aug_{name}"), col(rows.iter().map(|r| r.augmented[c]).collect())));
        scales.push((format!("scale_{name}"), col(rows.iter().map(|r| Some(r.scale[c])).collect())));
    }
    cols.extend(originals.into_iter().chain(augmented).chain(scales));
    let batch = RecordBatch::try_from_iter(cols).map_err(|e| DatasetError::data(&dir.join(AUGMENTED_FILE), e.to_string()))?;
    crate::convert::write::write_parquet(dir, AUGMENTED_FILE, &batch).map_err(|e| DatasetError::data(&dir.join(AUGMENTED_FILE), e.to_string()))?;
    Ok(())
}

/// Reads `dir/augmented.parquet`.
pub fn read(dir: &Path) -> Result<Vec<AugmentedRow>, DatasetError> {
    let path = crate::files::expect_file(dir, AUGMENTED_FILE, &format!("the output folder of `pdd augment` ({AUGMENTED_FILE})"))?;
    let df = super::tables::read_file(&path)?;
    let (d, u, r) = (str_col(&df, "driver_id")?, str_col(&df, "counter_driver_id")?, str_col(&df, "route_id")?);
    let frames = i64_col(&df, "frame")?;
    let get = |prefix: &str| -> Result<Vec<Vec<Option<f64>>>, DatasetError> {
        ACTIONS.iter().map(|(n, _, _)| f64_col(&df, &format!("{prefix}{n}"))).collect()
    };
    let (orig, aug, scale) = (get("")?, get("aug_")?, get("scale_")?);
    Ok((0..df.height())
        .map(|i| AugmentedRow {
            driver_id: d[i].clone(),
            counter_driver_id: u[i].clone(),
            route_id: r[i].clone(),
            frame: frames[i].unwrap_or(-1),
            original: [0, 1, 2].map(|c| orig[c][i]),
            augmented: [0, 1, 2].map(|c| aug[c][i]),
            scale: [0, 1, 2].map(|c| scale[c][i].unwrap_or(f64::NAN)),
        })
        .collect())
}
