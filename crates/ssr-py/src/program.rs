//! `ssr.Program`: an instruction read into steps (TASKS_SPEC's program),
//! or written by a caller, as the JSON of version 1.

use pyo3::prelude::*;

use crate::errors::{invalid, refused_with_words};

/// A program: the steps an instruction asks for, each one move of one
/// block (`move`) or of every block of a colour (`each`), in TASKS_SPEC's
/// JSON (`{"version": 1, "steps": [...]}`).
///
/// Read one from words with `Program.read(text)` (or `Cascade.plan`), or
/// from JSON a caller wrote with `Program.from_json(text)`; give it to
/// `Cascade.decide(program=...)`.
#[pyclass(module = "ssr", frozen, eq, from_py_object)]
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub(crate) program: ssr_language::Program,
}

#[pymethods]
impl Program {
    /// Reads an instruction worded as a person words it. Raises
    /// `ssr.Refused` (with `kind`, `message` and `words`, the words at
    /// fault as dicts of `word`, `position`, `start`, `end`) when a word is
    /// taken by no rule, or the instruction is conditional, negated,
    /// ambiguous or asks for what the reader refuses.
    #[staticmethod]
    pub fn read(text: &str) -> PyResult<Self> {
        ssr_language::read_marked(text)
            .map(|program| Self { program })
            .map_err(|r| refused_with_words(*r))
    }

    /// Reads a program from its JSON; raises `ssr.InvalidInput` naming the
    /// field at fault (`steps[0].to.of`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        ssr_language::Program::from_json(text)
            .map(|program| Self { program })
            .map_err(|e| invalid(format!("program: {e}")))
    }

    /// The program as JSON text (indented by `indent` spaces when given).
    #[pyo3(signature = (indent = None))]
    fn to_json(&self, indent: Option<usize>) -> String {
        match indent {
            None => self.program.to_json(),
            Some(_) => self.program.to_json_pretty(),
        }
    }

    /// The steps as Python dicts of the JSON format.
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let steps = self.program.to_value()["steps"].to_string();
        py.import("json")?.getattr("loads")?.call1((steps,))
    }

    /// Each step in words (`put the red block in the blue bowl`).
    #[getter]
    fn descriptions(&self) -> Vec<String> {
        self.program.steps.iter().map(|s| s.describe()).collect()
    }

    fn __len__(&self) -> usize {
        self.program.steps.len()
    }

    fn __repr__(&self) -> String {
        format!("Program({})", self.program.to_json())
    }
}
