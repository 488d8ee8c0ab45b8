//! The Python exceptions, and how each `ssr_core::Error` maps onto them.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use ssr_core::Error;

create_exception!(
    ssr,
    SsrError,
    PyException,
    "Base class of every error the ssr package raises."
);
create_exception!(
    ssr,
    Refused,
    SsrError,
    "The cascade declined to act: the instruction or the scene is not one it \
     understood. `kind` is the refusal's stable name (`ambiguous`, \
     `referent_not_found`, `low_confidence`, ...), `message` says what was \
     wrong."
);
create_exception!(
    ssr,
    InvalidInput,
    SsrError,
    "An argument, array, file or field is malformed; the message names it, \
     with what was expected and what was found."
);
create_exception!(
    ssr,
    MissingFile,
    SsrError,
    "A file the call needs (weights, an episode's images) is not where it was \
     looked for; the message lists where."
);

/// The Python exception for an `ssr` error.
pub fn to_py(error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::Refused(refusal) => Python::attach(|py| {
            let err = Refused::new_err(message.clone());
            let value = err.value(py);
            // Setting attributes on a fresh exception instance cannot fail.
            let _ = value.setattr("kind", refusal.kind());
            let _ = value.setattr("message", message);
            let _ = value.setattr("words", pyo3::types::PyList::empty(py));
            err
        }),
        Error::InvalidField { .. }
        | Error::ShapeMismatch { .. }
        | Error::InvalidArgument { .. }
        | Error::Json { .. }
        | Error::Image { .. } => InvalidInput::new_err(message),
        Error::MissingFile { .. } | Error::MissingAsset { .. } => MissingFile::new_err(message),
        _ => SsrError::new_err(message),
    }
}

/// The Python exception for an instruction the reader refused, with the
/// words at fault as `words` (dicts of `word`, `position`, `start`, `end`;
/// positions count words from 0, `start` and `end` are byte offsets).
pub fn refused_with_words(refused: ssr_language::Refused) -> PyErr {
    let marks = refused.marks.clone();
    let err = to_py(refused.into());
    Python::attach(|py| {
        let words = pyo3::types::PyList::empty(py);
        for m in &marks {
            let d = pyo3::types::PyDict::new(py);
            let _ = d.set_item("word", &m.word);
            let _ = d.set_item("position", m.position);
            let _ = d.set_item("start", m.start);
            let _ = d.set_item("end", m.end);
            let _ = words.append(d);
        }
        let _ = err.value(py).setattr("words", words);
    });
    err
}

/// An [`InvalidInput`] naming the argument.
pub fn invalid(message: impl Into<String>) -> PyErr {
    InvalidInput::new_err(message.into())
}

/// `ssr` results as Python results.
pub trait OrPyErr<T> {
    /// Maps the error with [`to_py`].
    fn py_err(self) -> PyResult<T>;
}

impl<T> OrPyErr<T> for ssr_core::Result<T> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}
