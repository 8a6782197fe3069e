//! The Python exception classes and the mapping from the crate's [`terraingen::Error`] to them.
//!
//! Every class derives from `terraingen.TerrainGenError`, itself a `ValueError`; each crate
//! error kind has its own subclass (the table is [`class_of`]), and the exception's message
//! is the crate's whole error chain ([`terraingen::Error::report`]), the line the command-line
//! tool prints after `error: `. `IoError` (a file could not be read or written) is also an
//! `OSError`.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use terraingen::Error;

pyo3::create_exception!(
    terraingen,
    TerrainGenError,
    PyValueError,
    "Base class of every error terraingen raises (a `ValueError`); the message is the crate's \
     whole error chain."
);
pyo3::create_exception!(
    terraingen,
    ConfigError,
    TerrainGenError,
    "A config value is out of range, or a config dict has an unknown field or a value of the \
     wrong type."
);
pyo3::create_exception!(
    terraingen,
    ParseError,
    TerrainGenError,
    "A RON file (a config or a tile family) is malformed; the message names file, line and \
     column."
);
pyo3::create_exception!(
    terraingen,
    TilesError,
    TerrainGenError,
    "The tile set is empty or no tile fits a constraint, or a tile name is unknown."
);
pyo3::create_exception!(
    terraingen,
    FamilyError,
    TilesError,
    "A tile family file is well-formed but describes invalid geometry or parameters."
);
pyo3::create_exception!(
    terraingen,
    SolverError,
    TerrainGenError,
    "The Wave Function Collapse solver found no solution (unsatisfiable constraints or search \
     budget exhausted)."
);
pyo3::create_exception!(
    terraingen,
    HeightfieldError,
    TerrainGenError,
    "The numbers of a heightfield solid are inconsistent."
);
pyo3::create_exception!(
    terraingen,
    ExportError,
    TerrainGenError,
    "An output format name or file extension is not one terraingen writes."
);
pyo3::create_exception!(
    terraingen,
    BatchError,
    TerrainGenError,
    "A batch folder holds a batch made with other parameters, or its manifest is unusable."
);
pyo3::create_exception!(
    terraingen,
    PolicyError,
    TerrainGenError,
    "A policy (an ONNX file or a built-in name) cannot be loaded or run."
);
pyo3::create_exception!(
    terraingen,
    TooLargeError,
    TerrainGenError,
    "A size the caller controls exceeds a documented budget (checked before allocating)."
);

/// `terraingen.IoError(TerrainGenError, OSError)`, made at first use (two bases, which
/// `create_exception!` does not do).
static IO_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The `IoError` class: reading or writing a file or folder failed.
pub fn io_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    IO_ERROR
        .get_or_try_init(py, || {
            let bases = PyTuple::new(
                py,
                [
                    py.get_type::<TerrainGenError>().into_any(),
                    py.get_type::<PyOSError>().into_any(),
                ],
            )?;
            let namespace = PyDict::new(py);
            namespace.set_item("__module__", "terraingen")?;
            namespace.set_item(
                "__doc__",
                "Reading or writing a file or folder failed (also an OSError); the message \
                 names the path and the operating system's reason.",
            )?;
            let class = py
                .get_type::<PyType>()
                .call1(("IoError", bases, namespace))?;
            Ok(class.cast_into::<PyType>()?.unbind())
        })
        .map(|t| t.bind(py))
}

/// The Python class for a crate error.
fn class_of<'py>(py: Python<'py>, e: &Error) -> PyResult<Bound<'py, PyType>> {
    Ok(match e {
        Error::Config { .. } => py.get_type::<ConfigError>(),
        Error::Ron { .. } => py.get_type::<ParseError>(),
        Error::Family { .. } => py.get_type::<FamilyError>(),
        Error::EmptyTileSet(_) | Error::UnknownTile { .. } => py.get_type::<TilesError>(),
        Error::Wfc(_) => py.get_type::<SolverError>(),
        Error::Heightfield(_) => py.get_type::<HeightfieldError>(),
        Error::Read { .. } | Error::Write { .. } => io_error_type(py)?.clone(),
        Error::UnknownFormat { .. } => py.get_type::<ExportError>(),
        Error::Batch { .. } => py.get_type::<BatchError>(),
        Error::Policy { .. } => py.get_type::<PolicyError>(),
        Error::TooLarge { .. } => py.get_type::<TooLargeError>(),
        _ => py.get_type::<TerrainGenError>(),
    })
}

/// The Python exception for a crate error: its class by kind, its message the whole chain.
pub fn to_py(e: Error) -> PyErr {
    Python::attach(|py| match class_of(py, &e) {
        Ok(class) => PyErr::from_type(class, e.report()),
        Err(failed) => failed,
    })
}

/// Shorthand: a crate result as a Python result.
pub trait IntoPyResult<T> {
    /// Maps the error with [`to_py`].
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for terraingen::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// A `ConfigError` with `message` (for bad arguments the crate never sees, such as a config
/// dict that does not deserialise).
pub fn config_error(message: impl Into<String>) -> PyErr {
    ConfigError::new_err(message.into())
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TerrainGenError", py.get_type::<TerrainGenError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("ParseError", py.get_type::<ParseError>())?;
    m.add("TilesError", py.get_type::<TilesError>())?;
    m.add("FamilyError", py.get_type::<FamilyError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    m.add("HeightfieldError", py.get_type::<HeightfieldError>())?;
    m.add("IoError", io_error_type(py)?)?;
    m.add("ExportError", py.get_type::<ExportError>())?;
    m.add("BatchError", py.get_type::<BatchError>())?;
    m.add("PolicyError", py.get_type::<PolicyError>())?;
    m.add("TooLargeError", py.get_type::<TooLargeError>())?;
    Ok(())
}
