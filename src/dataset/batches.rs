//! The dataset's tables as Arrow record batches, for callers that hand them on without
//! polars (the Python package gives them to pyarrow through Arrow's C stream interface): a
//! partitioned table's routes (all, one driver's, one route's), each partition read whole with
//! the types its Parquet file stores, `driver_id` and `route_id` appended as string columns;
//! and the small whole-dataset tables. Partitions are read in parallel, in key order.

use super::error::DatasetError;
use super::Dataset;
use arrow::array::{ArrayRef, RecordBatch, StringArray};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// Rows per batch read (a route's partition is one or a few batches).
const BATCH_ROWS: usize = 64 * 1024;

/// A table read as Arrow: its schema and batches.
#[derive(Debug, Clone)]
pub struct Batches {
    pub schema: SchemaRef,
    pub batches: Vec<RecordBatch>,
}

impl Batches {
    pub fn rows(&self) -> usize {
        self.batches.iter().map(RecordBatch::num_rows).sum()
    }
}

/// A whole Parquet file as Arrow batches.
pub fn read_file(path: &Path) -> Result<Batches, DatasetError> {
    let bad = |reason: String| DatasetError::data(path, reason);
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot open: {e}")))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| bad(e.to_string()))?
        .with_batch_size(BATCH_ROWS)
        .build()
        .map_err(|e| bad(e.to_string()))?;
    let schema = arrow::record_batch::RecordBatchReader::schema(&reader);
    let batches = reader.collect::<Result<Vec<_>, _>>().map_err(|e| bad(e.to_string()))?;
    Ok(Batches { schema, batches })
}

impl Dataset {
    /// The routes of `driver` (all when None) and `route` (all when None) in key order; an
    /// unknown driver or route fails, naming the nearest known one.
    pub fn select_routes(&self, driver: Option<&str>, route: Option<&str>) -> Result<Vec<(String, String)>, DatasetError> {
        let keys = self.route_keys()?;
        let path = self.root.join("routes.parquet");
        let known = |pick: fn(&(String, String)) -> &String| {
            let mut v: Vec<String> = keys.iter().map(|k| pick(k).clone()).collect();
            v.sort();
            v.dedup();
            v
        };
        if let Some(d) = driver {
            let drivers = known(|k| &k.0);
            if !drivers.iter().any(|x| x == d) {
                return Err(DatasetError::data(&path, format!("no driver `{d}` in the dataset{}", crate::error::nearest_names(d, &drivers))));
            }
        }
        if let Some(r) = route {
            let routes = known(|k| &k.1);
            if !routes.iter().any(|x| x == r) {
                return Err(DatasetError::data(&path, format!("no route `{r}` in the dataset{}", crate::error::nearest_names(r, &routes))));
            }
        }
        Ok(keys.into_iter().filter(|(d, r)| driver.is_none_or(|x| x == d) && route.is_none_or(|x| x == r)).collect())
    }

    /// Partitioned table `name` (`frames`, `actors`, `signals`, `images`) of the routes
    /// [`Self::select_routes`] picks, as Arrow batches with `driver_id` and `route_id` last.
    /// Routes without a partition (no actors) add no rows; when none of them has one, the
    /// schema is that of any partition of the table.
    pub fn table_batches(&self, name: &str, driver: Option<&str>, route: Option<&str>) -> Result<Batches, DatasetError> {
        let keys = self.select_routes(driver, route)?;
        let parts: Vec<Result<Option<Batches>, DatasetError>> = keys
            .par_iter()
            .map(|(d, r)| {
                let path = self.partition_path(name, d, r);
                if !path.is_file() {
                    return Ok(None);
                }
                let b = read_file(&path)?;
                Ok(Some(with_keys(b, d, r).map_err(|e| DatasetError::data(&path, e.to_string()))?))
            })
            .collect();
        let mut schema: Option<SchemaRef> = None;
        let mut batches = Vec::new();
        for (part, (d, r)) in parts.into_iter().zip(&keys) {
            let Some(part) = part? else { continue };
            match &schema {
                Some(s) if s.fields() != part.schema.fields() => {
                    return Err(DatasetError::data(
                        &self.partition_path(name, d, r),
                        format!("its columns differ from the other {name} partitions'"),
                    ));
                }
                Some(_) => {}
                None => schema = Some(part.schema.clone()),
            }
            batches.extend(part.batches);
        }
        let schema = match schema {
            Some(s) => s,
            None => self.any_partition_schema(name)?,
        };
        Ok(Batches { schema, batches })
    }

    /// `routes.parquet` or `drivers.parquet` as Arrow batches.
    pub fn file_batches(&self, file: &str) -> Result<Batches, DatasetError> {
        read_file(&self.root.join(file))
    }

    /// The schema (with the keys) of the first partition of `name` found.
    fn any_partition_schema(&self, name: &str) -> Result<SchemaRef, DatasetError> {
        for (d, r) in self.route_keys()? {
            let path = self.partition_path(name, &d, &r);
            if path.is_file() {
                let file = std::fs::File::open(&path).map_err(|e| DatasetError::data(&path, format!("cannot open: {e}")))?;
                let b = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| DatasetError::data(&path, e.to_string()))?;
                return Ok(keyed_schema(b.schema()));
            }
        }
        Err(DatasetError::data(&self.root.join(name), format!("the dataset has no `{name}` table")))
    }
}

fn keyed_schema(s: &Schema) -> SchemaRef {
    let mut fields: Vec<Field> = s.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.extend(super::KEYS.map(|k| Field::new(k, DataType::Utf8, false)));
    Arc::new(Schema::new_with_metadata(fields, s.metadata().clone()))
}

/// `b` with the partition keys appended.
fn with_keys(b: Batches, driver: &str, route: &str) -> Result<Batches, arrow::error::ArrowError> {
    let schema = keyed_schema(&b.schema);
    let batches = b
        .batches
        .into_iter()
        .map(|batch| {
            let n = batch.num_rows();
            let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
            cols.push(Arc::new(StringArray::from(vec![driver; n])));
            cols.push(Arc::new(StringArray::from(vec![route; n])));
            RecordBatch::try_new(schema.clone(), cols)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Batches { schema, batches })
}
