//! `terraingen.tiles()`, `terraingen.course()`, `terraingen.courses()`,
//! `terraingen.batch()`, `terraingen.batch_seed()` and `terraingen.merge()`: the tile library
//! listing, benchmark courses and batch runs, as the command-line tool's `tiles --json`,
//! `course`, `batch` and `merge` commands (the same files, byte for byte).

use std::path::PathBuf;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use terraingen::batch::{merge_manifests, terrain_seed, Batch, BatchSpec, Shard};
use terraingen::courses::{
    Background, Course, CourseBuilder, CourseKind, CourseParams, CourseSpec,
};
use terraingen::export::bundle::{Artifact, ExportOptions};

use crate::errors::{config_error, to_py, IntoPyResult};
use crate::inputs::{self, ConfigSource, Overrides};
use crate::terrain::{PyTerrain, Recipe};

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

/// A kind or background name through the crate's parser (the error lists what is accepted).
fn parse_named<T: std::str::FromStr>(text: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    text.parse::<T>().map_err(|e| config_error(e.to_string()))
}

/// `params=`: a course params RON file, or the defaults.
fn course_params(params: Option<&PathBuf>) -> PyResult<CourseParams> {
    match params {
        Some(p) => CourseParams::load(p).py(),
        None => Ok(CourseParams::default()),
    }
}

/// The spec of `course --kind K --value V [--second S] [--background B] [--seed N]`.
fn course_spec(
    kind: CourseKind,
    value: f64,
    second: Option<f64>,
    background: Background,
    seed: u64,
) -> CourseSpec {
    if kind == CourseKind::Procedural {
        // its seed is its terrain's; a fractional index is refused by check_spec
        CourseSpec {
            value,
            ..CourseSpec::procedural(value.max(0.0) as usize)
        }
    } else {
        CourseSpec {
            kind,
            value,
            background,
            seed,
            second,
        }
    }
}

/// Builds one benchmark course, the terrain `terraingen course --kind KIND --value VALUE
/// [--second SECOND] [--background BACKGROUND] [--seed SEED] [--params FILE] [--tiles DIR]`
/// writes (its `save` writes the same files; the default file stem is the course's name,
/// such as `obstacle_0.20`).
///
/// `kind` is one of `overhanging`, `obstacle`, `combined`, `tilted_pitch`, `tilted_roll`,
/// `narrow_opening`, `procedural` (see `courses()`); `value` is the clearance, height or
/// width in metres (the held-out terrain's index for `procedural`); `second` the plate's
/// angle (radians) or the opening's height, required for the tilted kinds and
/// `narrow_opening`. `background` is `"flat"` or `"rough"` (WFC ground from `seed`). The
/// course's start and goal are the terrain's `spawns` and `goals`, its record
/// `Terrain.course`.
#[pyfunction]
#[pyo3(signature = (kind, value, second = None, background = "flat", seed = 0, params = None, tiles = None))]
#[allow(clippy::too_many_arguments)]
fn course(
    py: Python<'_>,
    kind: &str,
    value: f64,
    second: Option<f64>,
    background: &str,
    seed: u64,
    params: Option<PathBuf>,
    tiles: Option<PathBuf>,
) -> PyResult<PyTerrain> {
    let kind: CourseKind = parse_named(kind)?;
    let background: Background = parse_named(background)?;
    let params = course_params(params.as_ref())?;
    let spec = course_spec(kind, value, second, background, seed);
    params.check_spec(&spec).py()?;
    let course = py
        .detach(|| -> terraingen::Result<Course> {
            let library = inputs::library(tiles.as_ref())?;
            CourseBuilder::new(&library, &params)?.build(&spec)
        })
        .map_err(to_py)?;
    let info = course.info();
    let recipe = Recipe::Course {
        spec,
        params,
        tiles,
    };
    Ok(PyTerrain::new(course.terrain, course.config, Some(info)).with_recipe(recipe))
}

/// The course kinds `which` names: `"all"`, `"paper"` (the paper's three), one kind, or a
/// list of kinds.
fn kinds(which: &Bound<'_, PyAny>) -> PyResult<Vec<CourseKind>> {
    let names: Vec<String> = if let Ok(s) = which.cast::<PyString>() {
        let s = s.to_cow()?;
        match s.trim().to_ascii_lowercase().as_str() {
            "all" => return Ok(CourseKind::ALL.to_vec()),
            "paper" => return Ok(CourseKind::PAPER.to_vec()),
            _ => s.split(',').map(|k| k.trim().to_string()).collect(),
        }
    } else {
        which.extract().map_err(|_| {
            PyTypeError::new_err("which must be \"all\", \"paper\", a kind or a list of kinds")
        })?
    };
    names.iter().map(|n| parse_named(n)).collect()
}

/// The benchmark courses of `which` (`"all"`: every grid, 73 with the default params;
/// `"paper"`: the paper's three sweeps, 30; a kind or a list of kinds), in the order
/// `terraingen course --all` writes and `terraingen eval --courses` runs them: a list of
/// dicts `{"kind", "value", "second" (None for the kinds without one), "background",
/// "seed", "name"}`; `terraingen.course(**spec)` builds one (drop `"name"`).
#[pyfunction]
#[pyo3(signature = (which = None, background = "flat", seed = 0, params = None))]
fn courses<'py>(
    py: Python<'py>,
    which: Option<&Bound<'py, PyAny>>,
    background: &str,
    seed: u64,
    params: Option<PathBuf>,
) -> PyResult<Bound<'py, PyList>> {
    let kinds = match which {
        Some(w) if !w.is_none() => kinds(w)?,
        _ => CourseKind::ALL.to_vec(),
    };
    let background: Background = parse_named(background)?;
    let params = course_params(params.as_ref())?;
    let out = PyList::empty(py);
    for spec in terraingen::courses::specs(&params, &kinds, background, seed) {
        let d = PyDict::new(py);
        d.set_item("kind", spec.kind.name())?;
        d.set_item("value", spec.value)?;
        d.set_item("second", spec.second)?;
        d.set_item("background", spec.background.name())?;
        d.set_item("seed", spec.seed)?;
        d.set_item("name", spec.name())?;
        out.append(d)?;
    }
    Ok(out)
}

/// The files a writer of many terrains writes (`formats`, None: [`inputs::DEFAULT_FORMATS`])
/// and the export options of its keyword arguments (MJCF names off, as the CLI's default).
fn export_inputs(
    py: Python<'_>,
    formats: Option<&Bound<'_, PyAny>>,
    resolution: f32,
    voxel_size: f32,
    y_up: bool,
) -> PyResult<(Vec<Artifact>, ExportOptions)> {
    let artifacts = match formats {
        Some(f) if !f.is_none() => inputs::artifacts(f)?,
        _ => inputs::artifacts(&PyString::new(py, inputs::DEFAULT_FORMATS).into_any())?,
    };
    let options = ExportOptions {
        resolution,
        voxel_size,
        y_up,
        ..ExportOptions::default()
    };
    Ok((artifacts, options))
}

/// Builds and writes every course of `which` (as `courses()`) into the folder `out`, with
/// its `manifest.json`, all or nothing: exactly what `terraingen course --all [--kind K]
/// [--formats F] [--background B] [--seed N] [--params FILE] [--tiles DIR] --out OUT`
/// writes (default formats `obj,meta`; `which` may also name several kinds). Courses are
/// built in parallel with the GIL released. Returns the manifest as a dict.
#[pyfunction]
#[pyo3(signature = (out, which = None, formats = None, background = "flat", seed = 0, params = None, tiles = None, resolution = 0.05, voxel_size = 0.1, y_up = false))]
#[allow(clippy::too_many_arguments)]
fn write_courses<'py>(
    py: Python<'py>,
    out: PathBuf,
    which: Option<&Bound<'py, PyAny>>,
    formats: Option<&Bound<'py, PyAny>>,
    background: &str,
    seed: u64,
    params: Option<PathBuf>,
    tiles: Option<PathBuf>,
    resolution: f32,
    voxel_size: f32,
    y_up: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let kinds = match which {
        Some(w) if !w.is_none() => kinds(w)?,
        _ => CourseKind::ALL.to_vec(),
    };
    let background: Background = parse_named(background)?;
    let params = course_params(params.as_ref())?;
    let (artifacts, options) = export_inputs(py, formats, resolution, voxel_size, y_up)?;
    // the export budgets depend only on the courses' extent, as the CLI checks them
    let extent = terraingen::Config {
        grid: params.grid,
        tile_size: params.tile_size,
        ..terraingen::Config::default()
    };
    options.validate(&artifacts, &extent).py()?;
    let specs = terraingen::courses::specs(&params, &kinds, background, seed);
    let text = py
        .detach(|| -> terraingen::Result<String> {
            let library = inputs::library(tiles.as_ref())?;
            let builder = CourseBuilder::new(&library, &params)?;
            let manifest = crate::terrain::in_new_dir(&out, || {
                builder.write_all(&specs, &artifacts, options, &out)
            })?;
            json_text(&manifest, &out)
        })
        .map_err(to_py)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// `value` as JSON text, for `json.loads` on the Python side; a failure names the folder
/// `out` it describes.
fn json_text(value: &impl serde::Serialize, out: &std::path::Path) -> terraingen::Result<String> {
    serde_json::to_string(value).map_err(|e| terraingen::Error::Batch {
        path: out.to_path_buf(),
        message: e.to_string(),
    })
}

/// The seed of terrain `index` of a batch with seed `seed` (`terraingen batch` names it
/// `terrain_{index:06}`): `generate(seed=batch_seed(s, k), level=k % n, levels=n)` is that
/// terrain.
#[pyfunction]
fn batch_seed(seed: u64, index: usize) -> u64 {
    terrain_seed(seed, index)
}

/// `shard=`: `"i/n"`, `(i, n)` or None (the whole batch).
fn shard(shard: Option<&Bound<'_, PyAny>>) -> PyResult<Shard> {
    let Some(s) = shard.filter(|s| !s.is_none()) else {
        return Ok(Shard::ALL);
    };
    let text = if let Ok(t) = s.cast::<PyString>() {
        t.to_cow()?.into_owned()
    } else {
        let (i, n): (usize, usize) = s
            .extract()
            .map_err(|_| PyTypeError::new_err("shard must be \"i/n\" or a tuple (i, n)"))?;
        format!("{i}/{n}")
    };
    Shard::parse(&text).py()
}

/// Makes terrains `0..count` (or those of `shard`) into the folder `out`, exactly as
/// `terraingen batch --count COUNT --seed SEED --out OUT [--formats F] [--levels L] [--shard
/// i/n] [--jobs J] [--grid WxH] [--tile-size S] [--no-overhangs] [--config FILE] [--tiles
/// DIR] [--resolution R] [--voxel-size V] [--y-up]` does: files `terrain_{k:06}.*`,
/// `batch.json` and the manifest (`manifest.jsonl`, or `manifest-i-of-n.jsonl` for a shard;
/// `terraingen.merge(out)` joins those), resuming an interrupted run. `config`, `grid`,
/// `tile_size`, `overhangs` and `tiles` are those of `generate`. Runs on `jobs` threads
/// (default: one per core) with the GIL released. Returns the manifest's entries (dicts:
/// index, seed, level, difficulty, files, stats), sorted by index. `levels=None` is one
/// level (every terrain at the config's full ranges). A Ctrl-C is seen when the call returns;
/// the same call again resumes where an interrupted or failed run stopped.
#[pyfunction]
#[pyo3(signature = (count, seed, out, formats = None, levels = None, shard = None, jobs = None, grid = None, tile_size = None, overhangs = None, config = None, tiles = None, resolution = 0.05, voxel_size = 0.1, y_up = false))]
#[allow(clippy::too_many_arguments)]
fn batch<'py>(
    py: Python<'py>,
    count: usize,
    seed: u64,
    out: PathBuf,
    formats: Option<&Bound<'py, PyAny>>,
    levels: Option<usize>,
    shard: Option<&Bound<'py, PyAny>>,
    jobs: Option<usize>,
    grid: Option<(usize, usize)>,
    tile_size: Option<f64>,
    overhangs: Option<bool>,
    config: Option<&Bound<'py, PyAny>>,
    tiles: Option<PathBuf>,
    resolution: f32,
    voxel_size: f32,
    y_up: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let shard = self::shard(shard)?;
    if let Some(j) = jobs {
        if !(1..=1024).contains(&j) {
            return Err(config_error(format!(
                "invalid config value jobs = {j}: 1 to 1024 threads"
            )));
        }
    }
    let config = Overrides {
        grid,
        tile_size,
        overhangs,
    }
    .apply(ConfigSource::from_py(config)?.load()?)?;
    let (artifacts, options) = export_inputs(py, formats, resolution, voxel_size, y_up)?;
    options.validate(&artifacts, &config).py()?;
    let text = py
        .detach(|| -> terraingen::Result<String> {
            let library = inputs::library(tiles.as_ref())?;
            let spec = BatchSpec {
                count,
                seed,
                levels: levels.unwrap_or(1),
                artifacts,
                options,
                config,
            };
            let mut pool = rayon::ThreadPoolBuilder::new();
            if let Some(j) = jobs {
                pool = pool.num_threads(j);
            }
            let pool = pool.build().map_err(|e| terraingen::Error::Batch {
                path: out.clone(),
                message: format!("cannot start the worker threads: {e}"),
            })?;
            let batch = Batch::new(&library, spec, shard, &out)?;
            let entries = pool.install(|| batch.run(|_| {}))?;
            json_text(&entries, &out)
        })
        .map_err(to_py)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Joins the shard manifests of a finished sharded batch in `dir` into `manifest.jsonl`, as
/// `terraingen merge DIR`; returns its path.
#[pyfunction]
fn merge(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    let path = py.detach(|| merge_manifests(&dir)).py()?;
    Ok(path.to_string_lossy().into_owned())
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tiles, m)?)?;
    m.add_function(wrap_pyfunction!(course, m)?)?;
    m.add_function(wrap_pyfunction!(courses, m)?)?;
    m.add_function(wrap_pyfunction!(write_courses, m)?)?;
    m.add_function(wrap_pyfunction!(batch_seed, m)?)?;
    m.add_function(wrap_pyfunction!(batch, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    Ok(())
}
