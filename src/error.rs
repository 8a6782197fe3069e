//! The library's error type: every failure names the file, field or value at fault and what
//! would have been accepted. Wrapped I/O errors are kept as the error's
//! [`source`](std::error::Error::source), so a caller printing the chain (`anyhow`'s `{:#}`)
//! sees the path first and the operating system's reason after it.
//!
//! This module also owns reading input files ([`MAX_INPUT_BYTES`]): only regular files are
//! read, so a FIFO or a device given as a config or tile family is refused instead of blocking
//! or filling memory.

use std::path::PathBuf;

use crate::wfc::WfcError;

pub mod family;
#[cfg(feature = "eval")]
pub mod policy;

pub use family::{FamilyErrorKind, FootprintProblem, HeightsProblem};

/// Everything that can go wrong while loading tiles, reading a config, generating or writing.
///
/// New variants may be added in minor releases, so a `match` needs a wildcard arm.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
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
    /// A tile family is well-formed RON but describes invalid geometry or parameters; `kind`
    /// says what, for a caller to match. The text ends with the kind's text (which holds
    /// that of the expression error behind [`FamilyErrorKind::Expression`]), so this error
    /// has no [`source`](std::error::Error::source) of its own: match `kind` to reach it.
    #[error("{file}: family `{family}`: {kind}")]
    Family {
        /// The family's file.
        file: String,
        /// The family's name.
        family: String,
        /// What is wrong and what would be accepted.
        kind: Box<FamilyErrorKind>,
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
    /// The numbers given to [`crate::Heightfield::new`] do not make a valid heightfield; the
    /// kind says which condition they break.
    #[error(transparent)]
    Heightfield(crate::solid::HeightfieldError),
    /// Reading a file or folder failed (the cause is the error's source). A path that is not
    /// a regular file (a FIFO, a device, a socket) gives a cause of kind
    /// [`std::io::ErrorKind::InvalidInput`] saying what it is.
    #[error("cannot read {path}")]
    Read {
        /// The path.
        path: PathBuf,
        /// The cause.
        #[source]
        cause: std::io::Error,
    },
    /// The union of the solids could not be built (`--formats union` or `sdf`).
    #[error("cannot build the union of the solids: {0}")]
    Union(String),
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
    /// I/O contract; `kind` says which, for a caller to match.
    #[cfg(feature = "eval")]
    #[error("policy {policy}: {at}{kind}")]
    Policy {
        /// The policy as given (`builtin:NAME` or a file path).
        policy: String,
        /// Where in an evaluation it failed (empty at load; boxed to keep `Error` small).
        at: Box<policy::PolicyAt>,
        /// What is wrong and what would be accepted.
        #[source]
        kind: policy::PolicyErrorKind,
    },
    /// Writing an output file failed; no partial file was left behind (the cause is the
    /// error's source).
    #[error("cannot write {path}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The cause.
        #[source]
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

/// Largest input file (config, tile family, course or eval parameters) read: 16 MiB. The
/// built-in families are a few kilobytes each, so this only stops a wrong path (a disk image,
/// a log) from being read into memory.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// What kind of non-regular file `meta` describes, for error messages.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if meta.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

/// Reads the text of the regular file `path`, at most [`MAX_INPUT_BYTES`] long. A FIFO,
/// device, socket or folder is refused before it is opened (opening a FIFO would block), and
/// the size is checked both before and while reading (a file that grows is cut off, not read
/// to the end).
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    use std::io::Read as _;
    let read_err = |cause| Error::Read {
        path: path.to_path_buf(),
        cause,
    };
    let meta = std::fs::metadata(path).map_err(read_err)?;
    if !meta.is_file() {
        return Err(read_err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "it is {}; terraingen reads only regular files",
                file_kind(&meta)
            ),
        )));
    }
    let too_large = |size: u64| {
        Error::too_large(
            &path.display().to_string(),
            "an input file",
            format!("{size} bytes"),
            format!("{MAX_INPUT_BYTES} bytes (16 MiB) per input file"),
        )
    };
    if meta.len() > MAX_INPUT_BYTES {
        return Err(too_large(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(read_err)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(read_err)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        read_err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// Reads the text file `path` (see [`read_text`]) and parses it with
/// `parse(text, file name for errors)`.
pub(crate) fn load_file<T>(
    path: &std::path::Path,
    parse: impl FnOnce(&str, &str) -> Result<T>,
) -> Result<T> {
    let text = read_text(path)?;
    parse(&text, &path.display().to_string())
}

impl Error {
    /// The message followed by the messages of its sources (the `io::Error` behind a read or a
    /// write, the tract error behind a policy), separated by `: `: the whole story in one line,
    /// as the command-line tool prints it.
    ///
    /// ```
    /// use std::io::Write as _;
    /// let e = terraingen::export::write_atomic("/nonexistent/dir/x.obj", |w| w.write_all(b"x"))
    ///     .unwrap_err();
    /// assert!(e.report().starts_with("cannot write /nonexistent/dir/x.obj: "));
    /// ```
    pub fn report(&self) -> String {
        let mut text = self.to_string();
        let mut source = std::error::Error::source(self);
        while let Some(s) = source {
            text.push_str(": ");
            text.push_str(&s.to_string());
            source = s.source();
        }
        text
    }

    /// Shorthand for [`Error::TooLarge`]: `what` (a field, flag or file) with `value` needs
    /// `needed`, over `limit`.
    pub(crate) fn too_large(
        what: &str,
        value: impl std::fmt::Display,
        needed: impl std::fmt::Display,
        limit: impl std::fmt::Display,
    ) -> Error {
        Error::TooLarge {
            what: what.to_string(),
            value: value.to_string(),
            needed: needed.to_string(),
            limit: limit.to_string(),
        }
    }

    /// Converts a ron parse error into [`Error::Ron`] naming `file`.
    fn ron(file: &str, e: ron::error::SpannedError) -> Error {
        Error::Ron {
            file: file.to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        }
    }

    /// The same error with `prefix.` in front of the field it names ([`Error::Config`] and
    /// [`Error::TooLarge`]; others unchanged): a nested config's error names its full path,
    /// `terrains.overhangs.density` instead of `overhangs.density`.
    // only the evaluation harness (and tests) use it
    #[cfg(any(feature = "eval", test))]
    pub(crate) fn under(self, prefix: &str) -> Error {
        match self {
            Error::Config {
                field,
                value,
                expected,
            } => Error::Config {
                field: format!("{prefix}.{field}"),
                value,
                expected,
            },
            Error::TooLarge {
                what,
                value,
                needed,
                limit,
            } => Error::TooLarge {
                what: format!("{prefix}.{what}"),
                value,
                needed,
                limit,
            },
            e => e,
        }
    }

    /// Shorthand for [`Error::Config`].
    /// Very large or small numbers are shown in exponent form (`1e-300`, not 300 digits).
    pub(crate) fn config(field: &str, value: impl std::fmt::Display, expected: &str) -> Error {
        let value = value.to_string();
        let value = match value.parse::<f64>() {
            Ok(x) => number(x, value),
            _ => value,
        };
        Error::Config {
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        }
    }
}

/// Checks that `x` is finite and greater than 0; the error names `field` and shows `x` as
/// given.
pub(crate) fn positive<T: Copy + Into<f64> + std::fmt::Display>(field: &str, x: T) -> Result<()> {
    let v: f64 = x.into();
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::config(field, x, "a finite number greater than 0"))
    }
}

/// Checks that `x` is finite and at least 0.
pub(crate) fn non_negative(field: &str, x: f64) -> Result<()> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(field, x, "a finite number of at least 0"))
    }
}

/// Checks that `x` is finite and at most `max`, after a lower-bound check by the caller; the
/// error says `at most {max} {unit}`.
pub(crate) fn at_most(field: &str, x: f64, max: f64, unit: &str) -> Result<()> {
    if x.is_finite() && x <= max {
        Ok(())
    } else {
        Err(Error::config(field, x, &format!("at most {max} {unit}")))
    }
}

/// Checks a `(low, high)` range: both finite, `min_lo <= low <= high <= max_hi`.
pub(crate) fn range(field: &str, r: (f64, f64), min_lo: f64, max_hi: f64) -> Result<()> {
    if r.0.is_finite() && r.1.is_finite() && r.0 >= min_lo && r.0 <= r.1 && r.1 <= max_hi {
        Ok(())
    } else {
        let [lo, hi] = [r.0, r.1].map(|x| number(x, x.to_string()));
        Err(Error::config(
            field,
            format!("({lo}, {hi})"),
            &format!("(low, high) with {min_lo} <= low <= high <= {max_hi}, both finite"),
        ))
    }
}

/// `text` (the display of `x`), or `x` in exponent form when it is very large or small
/// (`1e-300`, not 300 digits).
fn number(x: f64, text: String) -> String {
    if x.is_finite() && x != 0.0 && !(1e-4..1e7).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        text
    }
}

/// Result alias for the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;
