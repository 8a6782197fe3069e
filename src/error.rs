//! The library's error type: every failure names the file, field or value at fault and what
//! would have been accepted.

use std::path::PathBuf;

use crate::wfc::WfcError;

/// Everything that can go wrong while loading tiles, reading a config, generating or writing.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A RON file (tile family or config) is malformed.
    #[error("{file}:{line}:{column}: {message}")]
    Ron {
        /// The file (or `<default config>` / `<embedded tiles/...>` for built-in data).
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What ron found and expected.
        message: String,
    },
    /// A tile family is well-formed RON but describes invalid geometry or parameters.
    #[error("{file}: family `{family}`: {message}")]
    Family {
        /// The family's file.
        file: String,
        /// The family's name.
        family: String,
        /// What is wrong and what would be accepted.
        message: String,
    },
    /// A config value is out of range.
    #[error("invalid config value {field} = {value}: {expected}")]
    Config {
        /// Dotted path of the field, e.g. `overhangs.clearance`.
        field: String,
        /// The offending value as written.
        value: String,
        /// What would be accepted.
        expected: String,
    },
    /// The tile set has no tiles, or no tile fits a constraint.
    #[error("empty tile set: {0}")]
    EmptyTileSet(String),
    /// A tile name in the config does not exist in the library.
    #[error("unknown tile `{name}` in {context} (the library has {count} tiles; `terraingen tiles` lists the families)")]
    UnknownTile {
        /// The name given.
        name: String,
        /// Where it was given.
        context: String,
        /// How many tiles the library has.
        count: usize,
    },
    /// The WFC solver failed.
    #[error(transparent)]
    Wfc(#[from] WfcError),
    /// Reading a file or folder failed.
    #[error("cannot read {path}: {cause}")]
    Read {
        /// The path.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// An output format name or file extension is not one terraingen writes.
    #[error("unknown output format {given} (accepted: {accepted})")]
    UnknownFormat {
        /// What was given (a name or a path).
        given: String,
        /// What would be accepted.
        accepted: String,
    },
    /// A batch folder's manifest or parameters do not fit the requested run.
    #[error("batch folder {path}: {message}")]
    Batch {
        /// The folder or manifest file.
        path: PathBuf,
        /// What is wrong and how to proceed.
        message: String,
    },
    /// A policy (an ONNX file or a built-in name) cannot be loaded or run, or does not fit the
    /// I/O contract.
    #[error("policy {policy}: {message}")]
    Policy {
        /// The policy as given (`builtin:NAME` or a file path).
        policy: String,
        /// What is wrong and what would be accepted.
        message: String,
    },
    /// Writing an output file failed; no partial file was left behind.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A size that the user controls exceeds a documented budget; checked before allocating.
    #[error("{what} = {value} needs {needed}, over the limit of {limit}")]
    TooLarge {
        /// The input at fault (a flag, config field, file or model input).
        what: String,
        /// Its value as given.
        value: String,
        /// The size it would need (cells, bytes, elements, episodes, ...).
        needed: String,
        /// The documented limit.
        limit: String,
    },
}

/// Parses RON text (with `implicit_some`, so optional fields take a bare value) into `T`;
/// errors name `file`, line and column.
pub(crate) fn parse_ron<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T> {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|e| Error::ron(file, e))
}

/// Reads the text file `path` and parses it with `parse(text, file name for errors)`.
pub(crate) fn load_file<T>(
    path: &std::path::Path,
    parse: impl FnOnce(&str, &str) -> Result<T>,
) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|cause| Error::Read {
        path: path.to_path_buf(),
        cause,
    })?;
    parse(&text, &path.display().to_string())
}

impl Error {
    /// Converts a ron parse error into [`Error::Ron`] naming `file`.
    fn ron(file: &str, e: ron::error::SpannedError) -> Error {
        Error::Ron {
            file: file.to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        }
    }

    /// Shorthand for [`Error::Config`].
    /// Very large or small numbers are shown in exponent form (`1e-300`, not 300 digits).
    pub(crate) fn config(field: &str, value: impl std::fmt::Display, expected: &str) -> Error {
        let value = value.to_string();
        let value = match value.parse::<f64>() {
            Ok(x) if x.is_finite() && x != 0.0 && !(1e-4..1e7).contains(&x.abs()) => {
                format!("{x:e}")
            }
            _ => value,
        };
        Error::Config {
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        }
    }
}

/// Result alias for the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;
