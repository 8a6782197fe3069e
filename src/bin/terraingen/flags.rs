//! The command line's typed values: clap value parsers that turn flag text into checked values
//! before any work starts, the option groups several commands share, and [`UsageError`], the
//! error of a command line that is wrong (exit code 2).
//!
//! Range rules that the library owns (a grid's tile budget, a resolution's raster budget, a
//! batch's count) stay in the library; [`flag_error`] re-labels the library's refusal of a
//! value a flag set so that the message names the flag the user typed.

use std::fmt;
use std::path::PathBuf;

use clap::Args;
use terraingen::batch::Shard;
use terraingen::courses::CourseKind;
use terraingen::export::bundle::{Artifact, ExportOptions, Format};
use terraingen::Config;

/// A command line that is wrong: a flag value out of range or contradicting another, found
/// before any work is done. `main` exits with [`USAGE`] for it (the code clap uses for its own
/// usage errors).
#[derive(Debug)]
pub(crate) struct UsageError(pub(crate) String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Exit code of a wrong command line (clap's usage errors and [`UsageError`]).
pub(crate) const USAGE: i32 = 2;

/// Shorthand: an [`anyhow::Error`] holding a [`UsageError`].
pub(crate) fn usage(message: impl Into<String>) -> anyhow::Error {
    UsageError(message.into()).into()
}

/// Turns the library's refusal of a config field into a [`UsageError`] naming the flag, when
/// one of `flags` (pairs of config field and flag) set that field; any other error is kept.
pub(crate) fn flag_error(e: terraingen::Error, flags: &[(&str, &str)]) -> anyhow::Error {
    use terraingen::Error;
    let (field, value, why) = match &e {
        Error::Config {
            field,
            value,
            expected,
        } => (field, value, expected.clone()),
        Error::TooLarge {
            what,
            value,
            needed,
            limit,
        } => (
            what,
            value,
            format!("needs {needed}, over the limit of {limit}"),
        ),
        _ => return e.into(),
    };
    match flags.iter().find(|(f, _)| f == field) {
        Some((_, flag)) => usage(format!("{flag} {value}: {why}")),
        None => e.into(),
    }
}

/// Most threads `--jobs` accepts (a fixed bound, the same on every machine).
pub(crate) const MAX_JOBS: usize = 1024;

/// Most episodes per course and policy `eval --trials` accepts.
pub(crate) const MAX_TRIALS: usize = 10_000;

/// An unsigned integer flag value within `lo..=hi`; `what` names the unit in errors.
fn integer_in(s: &str, lo: usize, hi: usize, what: &str) -> Result<usize, String> {
    let bad = || format!("`{s}` is not a number of {what}; give an integer from {lo} to {hi}");
    let n: usize = s.trim().parse().map_err(|_| bad())?;
    if !(lo..=hi).contains(&n) {
        return Err(format!("{n} {what} is out of range; give {lo} to {hi}"));
    }
    Ok(n)
}

/// `--jobs`: 1 to [`MAX_JOBS`] threads.
pub(crate) fn parse_jobs(s: &str) -> Result<usize, String> {
    integer_in(s, 1, MAX_JOBS, "threads")
}

/// `eval --trials`: 1 to [`MAX_TRIALS`] episodes.
pub(crate) fn parse_trials(s: &str) -> Result<usize, String> {
    integer_in(s, 1, MAX_TRIALS, "trials")
}

/// `--seed`: any unsigned 64-bit integer.
pub(crate) fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse().map_err(|_| {
        format!(
            "`{s}` is not a seed; a seed is an unsigned integer 0..={}",
            u64::MAX
        )
    })
}

/// A length in metres: a finite number greater than 0 (the library checks its range).
pub(crate) fn parse_length(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!(
            "{x} is not a length; give a finite number of metres above 0"
        )),
        Err(_) => Err(format!("`{s}` is not a number of metres")),
    }
}

/// [`parse_length`] as `f32` (for the export resolutions).
pub(crate) fn parse_length_f32(s: &str) -> Result<f32, String> {
    let x = parse_length(s)? as f32;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!(
            "{s} is not a length in single precision; give 1e-30 to 1e30 metres"
        ))
    }
}

/// `--grid WxH`, both sides at least 1 (the library checks the tile budget).
pub(crate) fn parse_grid(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("`{s}` is not a grid size; expected WIDTHxHEIGHT such as 20x20");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(format!(
            "grid {w}x{h} has no cells; both sides must be at least 1"
        ));
    }
    Ok((w, h))
}

/// `--shard i/n`.
pub(crate) fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

/// `--name`: a plain file name stem.
pub(crate) fn parse_name(name: &str) -> Result<String, String> {
    if name.trim().is_empty()
        || name.trim() != name
        || name.starts_with('.')
        || name.contains(['/', '\\', std::path::MAIN_SEPARATOR])
    {
        return Err(format!(
            "`{name}` must be a plain file name stem (no folders, not empty, not starting with \
             a dot), e.g. terrain"
        ));
    }
    Ok(name.to_string())
}

/// The formats of `--formats`, sorted and without repeats.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Formats(pub(crate) Vec<Format>);

/// `--formats LIST` through [`Format::parse_list`].
pub(crate) fn parse_formats(s: &str) -> Result<Formats, String> {
    Format::parse_list(s)
        .map(Formats)
        .map_err(|e| e.to_string())
}

/// What `--out DIR/` writes without `--formats`, for every command.
pub(crate) const DEFAULT_FORMATS: &str = "obj,meta";

impl Formats {
    /// The files of these formats (a URDF's OBJ comes with [`Artifact::companions`]).
    pub(crate) fn artifacts(&self) -> Vec<Artifact> {
        self.0.iter().flat_map(|f| f.artifacts()).copied().collect()
    }
}

/// The course kinds of `eval --courses`, in grid order without repeats.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Kinds(pub(crate) Vec<CourseKind>);

/// `--courses all`, `--courses paper` (the paper's three grids) or a comma-separated list
/// of course kinds.
pub(crate) fn parse_kinds(list: &str) -> Result<Kinds, String> {
    if list.trim().eq_ignore_ascii_case("all") {
        return Ok(Kinds(CourseKind::ALL.to_vec()));
    }
    if list.trim().eq_ignore_ascii_case("paper") {
        return Ok(Kinds(CourseKind::PAPER.to_vec()));
    }
    let mut kinds = Vec::new();
    for name in list.split(',').map(str::trim) {
        let kind: CourseKind = name
            .parse()
            .map_err(|e| format!("{e}; give all, paper, or a comma-separated list"))?;
        kinds.push(kind);
    }
    kinds.sort();
    kinds.dedup();
    Ok(Kinds(kinds))
}

/// How terrains are generated (shared by the single-terrain command and batch).
#[derive(Args, Debug)]
pub(crate) struct GenOptions {
    /// Grid size in tiles, WIDTHxHEIGHT (default 20x20).
    #[arg(long, value_name = "WxH", value_parser = parse_grid)]
    grid: Option<(usize, usize)>,
    /// Tile edge length in metres (default 2).
    #[arg(long, value_name = "METRES", allow_negative_numbers = true, value_parser = parse_length)]
    tile_size: Option<f64>,
    /// Config file (RON); `terraingen config` prints the defaults. Flags override it.
    #[arg(long, value_name = "FILE.ron")]
    config: Option<PathBuf>,
    /// Ground only, no overhangs.
    #[arg(long)]
    no_overhangs: bool,
    /// Load the tile families from this folder of *.ron files instead of the built-in library.
    #[arg(long, value_name = "DIR")]
    pub(crate) tiles: Option<PathBuf>,
}

impl GenOptions {
    /// The config file (or the default) with the flags applied, checked; a value a flag set
    /// that the library refuses is a [`UsageError`] naming the flag.
    pub(crate) fn config(&self) -> anyhow::Result<Config> {
        let (config, flags) = self.unchecked()?;
        config.validate().map_err(|e| flag_error(e, &flags))?;
        Ok(config)
    }

    /// [`GenOptions::config`] for a world: the overhangs' size budgets are checked per chunk
    /// (by `World::new`), not over the whole world.
    pub(crate) fn world_config(&self) -> anyhow::Result<Config> {
        let (config, flags) = self.unchecked()?;
        Config {
            overhangs: None,
            ..config.clone()
        }
        .validate()
        .map_err(|e| flag_error(e, &flags))?;
        Ok(config)
    }

    /// The config file (or the default) with the flags applied, and the flags that set
    /// fields, unchecked.
    fn unchecked(&self) -> anyhow::Result<(Config, Vec<(&'static str, &'static str)>)> {
        let mut config = match &self.config {
            Some(p) => Config::load(p)?,
            None => Config::default(),
        };
        let mut flags = Vec::new();
        if let Some(g) = self.grid {
            config.grid = g;
            flags.push(("grid", "--grid"));
        }
        if let Some(s) = self.tile_size {
            config.tile_size = s;
            flags.push(("tile_size", "--tile-size"));
        }
        if self.no_overhangs {
            config.overhangs = None;
        }
        Ok((config, flags))
    }
}

/// How files are written (shared by the single-terrain command, batch and course).
#[derive(Args, Debug)]
pub(crate) struct ExportArgs {
    /// Formats to write into the --out folder, comma-separated: obj, stl, ply, glb, usda,
    /// mjcf, urdf, heightmap, clearance, voxels, preview, meta, or all. Default for a folder:
    /// obj,meta (every command).
    #[arg(long, value_name = "LIST", value_parser = parse_formats)]
    pub(crate) formats: Option<Formats>,
    /// Heightmap and clearance map cell size, metres.
    #[arg(
        long,
        value_name = "METRES",
        default_value_t = 0.05,
        allow_negative_numbers = true,
        value_parser = parse_length_f32
    )]
    resolution: f32,
    /// Voxel edge length, metres.
    #[arg(
        long,
        value_name = "METRES",
        default_value_t = 0.1,
        allow_negative_numbers = true,
        value_parser = parse_length_f32
    )]
    voxel_size: f32,
    /// Write the OBJ with Y up (x, z, -y) instead of Z up.
    #[arg(long)]
    y_up: bool,
    /// Write the MJCF with one named geom per solid (ground_K, overhang_K), as before 0.2;
    /// default: unnamed geoms with the ground's boxes merged (MuJoCo loads it faster).
    #[arg(long)]
    mjcf_names: bool,
}

/// The config fields of [`ExportOptions`] and the flags that set them.
const EXPORT_FLAGS: [(&str, &str); 4] = [
    ("resolution", "--resolution"),
    ("voxel_size", "--voxel-size"),
    ("y_up", "--y-up"),
    ("mjcf_names", "--mjcf-names"),
];

impl ExportArgs {
    /// The export options of the flags.
    pub(crate) fn options(&self) -> ExportOptions {
        ExportOptions {
            resolution: self.resolution,
            voxel_size: self.voxel_size,
            y_up: self.y_up,
            mjcf_names: self.mjcf_names,
        }
    }

    /// The files of `--formats`, or of [`DEFAULT_FORMATS`].
    pub(crate) fn artifacts(&self) -> anyhow::Result<Vec<Artifact>> {
        Ok(match &self.formats {
            Some(f) => f.artifacts(),
            None => parse_formats(DEFAULT_FORMATS).map_err(usage)?.artifacts(),
        })
    }

    /// [`ExportArgs::options`], checked for writing `artifacts` of terrains made with
    /// `config` before any work; a refusal names the flag.
    pub(crate) fn checked_options(
        &self,
        artifacts: &[Artifact],
        config: &Config,
    ) -> anyhow::Result<ExportOptions> {
        let options = self.options();
        options
            .validate(artifacts, config)
            .map_err(|e| flag_error(e, &EXPORT_FLAGS))?;
        Ok(options)
    }
}
