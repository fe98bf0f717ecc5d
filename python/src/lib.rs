//! `import pdd`: the native module `pdd._pdd` under the package's Python layer
//! (`python/pdd/__init__.py`), a thin layer over the library: the stages ([`stages`]), a
//! dataset's tables for pyarrow ([`dataset`]) and trained policies ([`policy`]). Errors are
//! one exception, `pdd.PddError` ([`errors`]).

mod dataset;
mod errors;
mod policy;
mod stages;

use pyo3::prelude::*;

#[pymodule]
fn _pdd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    pdd::encoders::kernels::configure_candle_threads();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PddError", m.py().get_type::<errors::PddError>())?;
    m.add_function(wrap_pyfunction!(stages::run_stage, m)?)?;
    m.add_class::<dataset::PyDataset>()?;
    m.add_class::<dataset::ArrowStream>()?;
    m.add_class::<policy::PyPolicy>()?;
    m.add_class::<policy::PyObserver>()?;
    Ok(())
}
