//! `terraingen.tiles()`, `terraingen.course()`, `terraingen.courses()` and
//! `terraingen.batch()`: the tile library listing, benchmark courses and batch runs, as the
//! command-line tool's `tiles --json`, `course` and `batch` commands.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::IntoPyResult;
use crate::inputs;

/// The tile library's families and their tile counts: `{"total": 1570, "families": {"flat":
/// 25, ...}}`, what `terraingen tiles --json` prints. `tiles` is a folder of family files
/// replacing the built-in library.
#[pyfunction]
#[pyo3(signature = (tiles = None))]
fn tiles<'py>(py: Python<'py>, tiles: Option<PathBuf>) -> PyResult<Bound<'py, PyDict>> {
    let library = py.detach(|| inputs::library(tiles.as_ref())).py()?;
    let families = PyDict::new(py);
    for f in library.families() {
        families.set_item(&f.name, f.count)?;
    }
    let out = PyDict::new(py);
    out.set_item("total", library.len())?;
    out.set_item("families", families)?;
    Ok(out)
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tiles, m)?)?;
    Ok(())
}
