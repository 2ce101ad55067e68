//! # autoreach-python
//!
//! The Python extension `autoreach._autoreach` (Jamone et al. 2012 for
//! Python users; docs/python.md):
//!
//! - `learners`: `Rfwr`, `Lwpr` and `Issgpr` with numpy arrays in and out, batched
//!   calls that release the GIL, and the same save files as Rust.
//! - `runtime`: `run(body, ...)` drives a robot written in Python (an
//!   object with `info()`, `sense()`, `act(command)`) with the Rust
//!   lifelong loop, writing the same `trials.csv` / `summary.json` as the
//!   command line.

use pyo3::prelude::*;

mod body;
mod learners;
mod runtime;

/// The extension module.
#[pymodule]
fn _autoreach(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    learners::register(m)?;
    runtime::register(m)?;
    Ok(())
}
