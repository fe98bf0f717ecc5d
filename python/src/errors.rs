//! The one exception of the package, `pdd.PddError`, and how a library error becomes one: its
//! message is the CLI's (the error and its causes, each once, joined by `: `), with the
//! parameter (`field`) and the path it names where the error names them.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;

pyo3::create_exception!(
    _pdd,
    PddError,
    PyException,
    "A pdd stage, dataset read or policy call failed; `field` and `path` name the parameter and the file when the error does."
);

/// A failure, ready to become a [`PddError`] once the GIL is held again.
#[derive(Debug, Clone)]
pub struct Failure {
    pub message: String,
    pub field: Option<String>,
    pub path: Option<String>,
}

impl Failure {
    pub fn new(message: impl Into<String>) -> Self {
        Failure { message: message.into(), field: None, path: None }
    }

    pub fn field(field: &str, message: impl Into<String>) -> Self {
        Failure { message: message.into(), field: Some(field.to_string()), path: None }
    }

    /// The CLI's rendering of `e` and its causes.
    pub fn of(e: &(dyn std::error::Error + 'static)) -> Self {
        let mut message = String::new();
        let mut param = None;
        let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
        while let Some(c) = cause {
            if param.is_none() {
                param = c.downcast_ref::<pdd::error::ParamError>().cloned();
            }
            let m = c.to_string();
            if !m.is_empty() && !message.contains(&m) {
                if !message.is_empty() {
                    message.push_str(": ");
                }
                message.push_str(&m);
            }
            cause = c.source();
        }
        let field = param.as_ref().map(|p| p.field.clone()).or_else(|| pdd::error::ParamError::field_in(&message));
        let path = param.and_then(|p| p.path).map(|p| p.display().to_string());
        Failure { message, field, path }
    }

    pub fn into_py(self, py: Python<'_>) -> PyErr {
        let err = PddError::new_err(self.message);
        let value = err.value(py);
        let _ = value.setattr("field", self.field);
        let _ = value.setattr("path", self.path);
        err
    }
}

impl<E: std::error::Error + 'static> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::of(&e)
    }
}

/// A [`Failure`] as the Python exception.
pub fn raise<T>(py: Python<'_>, r: Result<T, Failure>) -> PyResult<T> {
    r.map_err(|f| f.into_py(py))
}
