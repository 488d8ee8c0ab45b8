//! The `ssr` Python package: the trained cascade, the tabletop simulator
//! and its scoring, with numpy arrays in and out.
//!
//! Built into a wheel by maturin (`pip install ./crates/ssr-py` from a
//! checkout); the compiled module is `ssr._ssr`, which `ssr/__init__.py`
//! re-exports. Every decision and render runs with the GIL released.
//!
//! ```python
//! import ssr
//!
//! cascade = ssr.Cascade.shipped()
//! scene = ssr.Scene.test("seen", 0)
//! decision = cascade.decide(scene.instruction, **scene.render_cameras())
//! assert scene.execute(decision).success
//! ```

// PyO3's macros expand to the FFI glue of the module and its classes; the
// crate's own code has no unsafe block.
#![allow(unsafe_code)]

mod arrays;
mod cascade;
mod decision;
mod errors;
mod program;
mod scene;
mod task_scene;

use pyo3::prelude::*;

pub use cascade::Cascade;
pub use decision::{Decision, DetectedObject, Pose};
pub use errors::{InvalidInput, MissingFile, Refused, SsrError};
pub use program::Program;
pub use scene::{Outcome, Scene};

/// The compiled module `ssr._ssr`.
#[pymodule]
fn _ssr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Cascade>()?;
    m.add_class::<Decision>()?;
    m.add_class::<DetectedObject>()?;
    m.add_class::<Pose>()?;
    m.add_class::<Program>()?;
    m.add_class::<Scene>()?;
    m.add_class::<Outcome>()?;
    m.add_class::<task_scene::TaskScene>()?;
    m.add("SsrError", py.get_type::<SsrError>())?;
    m.add("Refused", py.get_type::<Refused>())?;
    m.add("InvalidInput", py.get_type::<InvalidInput>())?;
    m.add("MissingFile", py.get_type::<MissingFile>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
