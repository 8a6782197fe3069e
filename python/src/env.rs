//! The training environment's native part (`terraingen.gym` builds on it). A stub for now:
//! the `env` helper fills it in; `register` adds its classes and functions to the module.

use pyo3::prelude::*;

/// Adds the environment's classes and functions to the module (none yet).
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
