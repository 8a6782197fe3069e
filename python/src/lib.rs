//! `terraingen._native`: the Python extension module of terraingen (PyO3, abi3). This file only
//! registers the parts, each in its own module: [`errors`] (the exception classes),
//! [`terrain`] (`Terrain`, `generate`), [`solids`] (`Terrain.solids()`), [`catalog`]
//! (`course`, `courses`, `batch`, `tiles`) and [`env`] (the training environment). The
//! Python package `terraingen` (python/terraingen/) re-exports them.

mod catalog;
mod env;
mod errors;
mod inputs;
mod solids;
mod terrain;

use pyo3::prelude::*;

/// The native part of the `terraingen` package; import `terraingen` instead.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TAGS", solids::TAGS)?;
    errors::register(m)?;
    terrain::register(m)?;
    catalog::register(m)?;
    env::register(m)?;
    Ok(())
}
