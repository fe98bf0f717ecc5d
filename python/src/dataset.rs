//! `pdd.Dataset`: a converted dataset's tables for pyarrow. The library reads them
//! ([`pdd::dataset::batches`]) and hands the batches over through Arrow's C stream interface:
//! pyarrow takes the Rust buffers as they are, nothing is copied through Python objects.

use crate::errors::{raise, Failure};
use arrow::ffi_stream::FFI_ArrowArrayStream;
use arrow::record_batch::RecordBatchIterator;
use pdd::dataset::batches::Batches;
use pyo3::prelude::*;
use std::path::PathBuf;

#[pyclass(module = "pdd._pdd", name = "Dataset", frozen)]
pub struct PyDataset {
    ds: pdd::dataset::Dataset,
}

/// An exported stream; Python imports it (`pyarrow.RecordBatchReader._import_from_c`) from
/// [`ArrowStream::address`], which moves its batches out, then drops this.
#[pyclass(module = "pdd._pdd", name = "ArrowStream", unsendable)]
pub struct ArrowStream {
    stream: Box<FFI_ArrowArrayStream>,
}

#[pymethods]
impl ArrowStream {
    /// The address of the `ArrowArrayStream` struct.
    fn address(&mut self) -> usize {
        std::ptr::from_mut(self.stream.as_mut()) as usize
    }
}

fn stream(b: Batches) -> ArrowStream {
    let reader = RecordBatchIterator::new(b.batches.into_iter().map(Ok), b.schema);
    ArrowStream { stream: Box::new(FFI_ArrowArrayStream::new(Box::new(reader))) }
}

#[pymethods]
impl PyDataset {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let ds = raise(py, pdd::dataset::Dataset::open(&path).map_err(Failure::from))?;
        Ok(PyDataset { ds: ds.for_stage("pdd.Dataset", None) })
    }

    #[getter]
    fn root(&self) -> PathBuf {
        self.ds.root.clone()
    }

    /// The manifest, as JSON.
    fn manifest_json(&self, py: Python<'_>) -> PyResult<String> {
        raise(py, serde_json::to_string(&self.ds.manifest).map_err(Failure::from))
    }

    /// Partitioned table `name` of the routes picked by `driver` and `route`.
    #[pyo3(signature = (name, driver=None, route=None))]
    fn table(&self, py: Python<'_>, name: &str, driver: Option<String>, route: Option<String>) -> PyResult<ArrowStream> {
        const TABLES: [&str; 4] = ["frames", "actors", "signals", "images"];
        if !TABLES.contains(&name) {
            return Err(Failure::field("name", format!("no table `{name}`: one of {}", TABLES.join(", "))).into_py(py));
        }
        let b = py.detach(|| self.ds.table_batches(name, driver.as_deref(), route.as_deref()).map_err(Failure::from));
        Ok(stream(raise(py, b)?))
    }

    /// `routes.parquet` or `drivers.parquet`.
    fn file(&self, py: Python<'_>, file: &str) -> PyResult<ArrowStream> {
        let b = py.detach(|| self.ds.file_batches(file).map_err(Failure::from));
        Ok(stream(raise(py, b)?))
    }

    /// The driver ids, sorted.
    fn driver_ids(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let keys = raise(py, self.ds.route_keys().map_err(Failure::from))?;
        let mut d: Vec<String> = keys.into_iter().map(|k| k.0).collect();
        d.dedup();
        Ok(d)
    }

    /// The driver's profile text P^m (None where the dataset has none).
    fn profile_text(&self, py: Python<'_>, driver: &str) -> PyResult<Option<String>> {
        let texts = raise(py, self.ds.profile_texts().map_err(Failure::from))?;
        match texts.get(driver) {
            Some(t) => Ok(t.clone()),
            None => {
                let names: Vec<String> = texts.keys().cloned().collect();
                let hint = pdd::error::nearest_names(driver, &names);
                Err(Failure::field("driver", format!("no driver `{driver}` in {}{hint}", self.ds.root.display())).into_py(py))
            }
        }
    }
}
