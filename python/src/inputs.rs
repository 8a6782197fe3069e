//! Turning Python arguments into the crate's inputs, as the command-line tool does with its
//! flags: the [`Config`] (a RON file path, a dict with the fields of the RON config, or the
//! default, then `grid`, `tile_size` and `overhangs` applied on top and the whole validated),
//! the tile library (`tiles=` folder or the built-in one, loaded once per process), output
//! formats and difficulty levels.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use terraingen::export::bundle::{Artifact, Format};
use terraingen::{Config, Generator, TileLibrary};

use crate::errors::{config_error, IntoPyResult};

/// The built-in library, parsed at first use and shared by every call.
static DEFAULT_LIBRARY: OnceLock<Arc<TileLibrary>> = OnceLock::new();

/// The tile library of `tiles` (a folder of family `.ron` files), or the built-in one.
/// Call without the GIL held: loading a folder parses and expands every family.
pub fn library(tiles: Option<&PathBuf>) -> terraingen::Result<Arc<TileLibrary>> {
    match tiles {
        Some(dir) => Ok(Arc::new(TileLibrary::load(dir)?)),
        None => Ok(builtin().clone()),
    }
}

/// The built-in library, parsed at first use.
fn builtin() -> &'static Arc<TileLibrary> {
    DEFAULT_LIBRARY.get_or_init(|| Arc::new(TileLibrary::default()))
}

/// The last generator made for the built-in library: its edge labels and rules depend only on
/// the connectivity settings, tile size and ground bottom, so the next call with the same ones
/// reuses them ([`Generator::for_config`]) instead of labelling every tile again.
static LAST_GENERATOR: Mutex<Option<Generator<'static>>> = Mutex::new(None);

/// A generator of `config` for the built-in library, reusing the rules of the previous call's
/// where they agree ([`LAST_GENERATOR`]): the same generator [`Generator::new`] makes. Call
/// without the GIL held.
pub fn builtin_generator(config: &Config) -> terraingen::Result<Generator<'static>> {
    let mut last = LAST_GENERATOR.lock().unwrap_or_else(|e| e.into_inner());
    let g = match last.as_ref() {
        Some(g) => g.for_config(config)?,
        None => Generator::new(builtin(), config)?,
    };
    *last = Some(g.clone());
    Ok(g)
}

/// The `config=` argument: a path to a RON file, a dict with the RON config's fields, or
/// nothing (the default config).
pub enum ConfigSource {
    /// `Config::default()`.
    Default,
    /// A RON file.
    File(PathBuf),
    /// A dict, as JSON text.
    Json(String),
}

impl ConfigSource {
    /// Reads `config` (None, a dict, or a `str`/`os.PathLike` path).
    pub fn from_py(config: Option<&Bound<'_, PyAny>>) -> PyResult<ConfigSource> {
        let Some(c) = config else {
            return Ok(ConfigSource::Default);
        };
        if c.is_none() {
            return Ok(ConfigSource::Default);
        }
        if c.is_instance_of::<PyDict>() {
            let json = c.py().import("json")?;
            let text: String = json
                .call_method1("dumps", (c,))
                .map_err(|e| {
                    config_error(format!(
                        "the config dict is not JSON-serialisable (give numbers, strings, \
                         lists, dicts, None): {e}"
                    ))
                })?
                .extract()?;
            return Ok(ConfigSource::Json(text));
        }
        if c.is_instance_of::<PyString>() || c.hasattr("__fspath__")? {
            let path: PathBuf = c.extract()?;
            return Ok(ConfigSource::File(path));
        }
        Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "config must be None, a dict or a path (str or os.PathLike), not {}",
            c.get_type().name()?
        )))
    }

    /// The config before the overrides (not yet validated).
    pub fn load(&self) -> PyResult<Config> {
        match self {
            ConfigSource::Default => Ok(Config::default()),
            ConfigSource::File(p) => Config::load(p).py(),
            ConfigSource::Json(text) => serde_json::from_str::<Config>(text).map_err(|e| {
                // the position is in the JSON text made from the dict: not the caller's
                let message = e.to_string();
                let at = format!(" at line {} column {}", e.line(), e.column());
                let message = message.strip_suffix(&at).unwrap_or(&message);
                config_error(format!("config dict: {message}"))
            }),
        }
    }
}

/// The overrides of `generate`'s keyword arguments; `None` keeps the config's value.
#[derive(Default, Clone, Copy)]
pub struct Overrides {
    /// Tiles along x and y.
    pub grid: Option<(usize, usize)>,
    /// Tile edge length, metres.
    pub tile_size: Option<f64>,
    /// `Some(false)` removes the overhangs (the CLI's `--no-overhangs`); `Some(true)` and
    /// `None` keep the config's.
    pub overhangs: Option<bool>,
}

impl Overrides {
    /// `config` with the overrides applied, validated (as the CLI's flags over `--config`).
    pub fn apply(&self, mut config: Config) -> PyResult<Config> {
        if let Some(g) = self.grid {
            config.grid = g;
        }
        if let Some(s) = self.tile_size {
            config.tile_size = s;
        }
        if self.overhangs == Some(false) {
            config.overhangs = None;
        }
        config.validate().py()?;
        Ok(config)
    }
}

/// The files of `formats`: a comma-separated string (`"obj,meta"`, `"all"`) or a sequence of
/// format names, through the crate's [`Format::parse_list`] (sorted, without repeats).
pub fn artifacts(formats: &Bound<'_, PyAny>) -> PyResult<Vec<Artifact>> {
    let list: String = if let Ok(s) = formats.cast::<PyString>() {
        s.to_cow()?.into_owned()
    } else {
        let names: Vec<String> = formats.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(
                "formats must be a string such as \"obj,meta\" or a list of format names",
            )
        })?;
        names.join(",")
    };
    let formats = Format::parse_list(&list).py()?;
    Ok(formats
        .iter()
        .flat_map(|f| f.artifacts())
        .copied()
        .collect())
}

/// The default formats of a folder export, as every CLI command: `obj,meta`.
pub const DEFAULT_FORMATS: &str = "obj,meta";

/// Checks `level` of `levels` (both given or neither).
pub fn check_level(
    level: Option<usize>,
    levels: Option<usize>,
) -> PyResult<Option<(usize, usize)>> {
    match (level, levels) {
        (None, None) => Ok(None),
        (Some(_), None) | (None, Some(_)) => Err(config_error(
            "level and levels go together: give both (level k of n, 0 <= k < n) or neither",
        )),
        (Some(k), Some(n)) => {
            if n == 0 || n > terraingen::batch::MAX_LEVELS {
                return Err(config_error(format!(
                    "invalid config value levels = {n}: 1 to {}",
                    terraingen::batch::MAX_LEVELS
                )));
            }
            if k >= n {
                return Err(config_error(format!(
                    "invalid config value level = {k}: 0 to {} (levels = {n})",
                    n - 1
                )));
            }
            Ok(Some((k, n)))
        }
    }
}
