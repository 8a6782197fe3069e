//! Benchmark courses: the Overhanging, Obstacle and Combined terrains of the paper's
//! evaluation (Miki et al., "Learning to walk in confined spaces using 3D representation"), as
//! ordinary [`Terrain`]s that every export format writes.
//!
//! A robot starts at the centre of the spawn tile (the middle of the west column) and must
//! reach a goal [`CourseParams::distance`] (6 m) further along +x, its heading. Halfway between
//! them stands one feature, spanning the full width of the terrain in y so that it cannot be
//! walked around (beyond the terrain's edge there is no ground):
//!
//! - [`CourseKind::Overhanging`]: a level overhanging box. The value is its **clearance**, the
//!   height of its bottom face above the flat ground (z = 0).
//! - [`CourseKind::Obstacle`]: a box on the ground. The value is its **height** above the
//!   ground.
//! - [`CourseKind::Combined`]: a long obstacle of [`CourseParams::combined_obstacle_height`]
//!   (0.25 m) with an overhanging box over its middle, so a robot climbs at full height, then
//!   crouches. The value is the clearance measured from the **obstacle top**, the surface the
//!   robot stands on under the overhang: the overhang's bottom is at 0.25 m + value. This is
//!   what the clearance map (ceiling − floor) reports there.
//!
//! The ground is the flat tile [`FLAT_TILE`] (top at z = 0) in every cell, or, with
//! [`Background::Rough`], ground from the WFC generator everywhere except the spawn tile, the
//! goal tile and every tile column within [`FLAT_MARGIN`] of the feature, which stay flat so
//! that the feature's parameters stay exact. The obstacle is one more ground solid (an
//! axis-aligned box from z = 0 up), the overhang an overhang solid with its [`Overhang`]
//! record (kind ceiling, no rotation), so the terrain keeps its invariants: ground solids
//! first, then overhangs, all closed and non-overlapping.
//!
//! ```
//! use terraingen::courses::{self, CourseKind, CourseParams, CourseSpec};
//! use terraingen::maps::ElevationMap;
//! let library = terraingen::TileLibrary::default();
//! let params = CourseParams::default();
//! assert_eq!(courses::grid(&params).len(), 30);
//! let spec = CourseSpec::flat(CourseKind::Combined, 0.4);
//! let course = courses::build(&library, &params, &spec)?;
//! assert_eq!(spec.name(), "combined_0.40");
//! assert_eq!((course.goal - course.start).x, 6.0);
//! let clearance = ElevationMap::new(&course.terrain, 0.05)?.clearance();
//! let under = clearance.sample(glam::Vec2::new(3.5, 1.0)).unwrap();
//! assert!((under - 0.4).abs() < 1e-5);
//! # Ok::<(), terraingen::Error>(())
//! ```

use std::fmt;
use std::str::FromStr;

use glam::{Quat, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::config::{positive, Config, FixedCell};
use crate::error::{Error, Result};
use crate::export::bundle::{ExportOptions, Exporter, WrittenFile};
use crate::export::meta::CourseInfo;
use crate::generate::{spawn_cell, Generator};
use crate::solid::Shape;
use crate::terrain::{Overhang, OverhangKind, Terrain};
use crate::tiles::TileLibrary;

/// The tile of the flat ground under and around the feature (top at z = 0).
pub const FLAT_TILE: &str = "flat_h0";

/// With [`Background::Rough`], tile columns within this many metres (along x) of the
/// feature's footprint stay flat.
pub const FLAT_MARGIN: f64 = 0.5;

/// Format identifier of the course manifest ([`Manifest`]).
pub const SCHEMA: &str = "terraingen.courses/1";

/// The largest course value (obstacle height or clearance), metres.
pub const MAX_VALUE: f64 = 5.0;

/// Most values one sweep may have.
pub const MAX_SWEEP: usize = 1000;

/// Finds `s` among `all` by `name` (ignoring case); the error lists the accepted names.
fn parse_named<T: Copy>(s: &str, all: &[T], name: fn(T) -> &'static str, what: &str) -> Result<T> {
    all.iter()
        .copied()
        .find(|&t| name(t).eq_ignore_ascii_case(s.trim()))
        .ok_or_else(|| {
            let names: Vec<&str> = all.iter().map(|&t| name(t)).collect();
            Error::config(
                what,
                format!("`{s}`"),
                &format!("one of {}", names.join(", ")),
            )
        })
}

/// Implements `Display` (the name) and `FromStr` (any of `ALL` by name, ignoring case) for
/// an enum with `ALL` and `name()`; `$what` names it in errors.
macro_rules! named {
    ($t:ident, $what:literal) => {
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $t {
            type Err = Error;

            fn from_str(s: &str) -> Result<Self> {
                parse_named(s, &$t::ALL, $t::name, $what)
            }
        }
    };
}

/// Which benchmark course (see the module docs for what its value means).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CourseKind {
    /// An overhanging box across the middle; value = clearance above the ground.
    Overhanging,
    /// A box on the ground across the middle; value = its height.
    Obstacle,
    /// An overhanging box over a long low obstacle; value = clearance above the obstacle top.
    Combined,
}

impl CourseKind {
    /// Every kind, in grid order.
    pub const ALL: [CourseKind; 3] = [
        CourseKind::Overhanging,
        CourseKind::Obstacle,
        CourseKind::Combined,
    ];

    /// The name used on the command line, in file names and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            CourseKind::Overhanging => "overhanging",
            CourseKind::Obstacle => "obstacle",
            CourseKind::Combined => "combined",
        }
    }
}

named!(CourseKind, "course kind");

/// The ground around the feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Background {
    /// Flat ground at z = 0 everywhere.
    Flat,
    /// WFC ground from the spec's seed, flat only at the spawn tile, the goal tile and the
    /// feature's tile columns.
    Rough,
}

impl Background {
    /// Both backgrounds.
    pub const ALL: [Background; 2] = [Background::Flat, Background::Rough];

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Background::Flat => "flat",
            Background::Rough => "rough",
        }
    }
}

named!(Background, "background");

/// A sweep of values `(first, last, step)`: `first, first + step, ...` up to `last`.
pub type Sweep = (f64, f64, f64);

/// The geometry of the courses and the values swept. Serialised as RON; every field has a
/// default, so a file need only name what it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CourseParams {
    /// Edge length of a tile, metres.
    pub tile_size: f64,
    /// Tiles along x and y.
    pub grid: (usize, usize),
    /// From start to goal along +x, metres.
    pub distance: f64,
    /// Extent along x of the Obstacle course's box, metres.
    pub obstacle_depth: f64,
    /// Extent along x of the overhang (Overhanging and Combined), metres.
    pub overhang_depth: f64,
    /// Thickness of the overhang, metres.
    pub overhang_thickness: f64,
    /// Height of the Combined course's obstacle, metres.
    pub combined_obstacle_height: f64,
    /// Extent along x of the Combined course's obstacle, metres (the overhang hangs over its
    /// middle).
    pub combined_obstacle_depth: f64,
    /// Overhanging: clearances above the ground, metres.
    pub overhang_clearances: Sweep,
    /// Obstacle: heights, metres.
    pub obstacle_heights: Sweep,
    /// Combined: clearances above the obstacle top, metres.
    pub combined_clearances: Sweep,
}

impl Default for CourseParams {
    fn default() -> Self {
        CourseParams {
            tile_size: 1.0,
            grid: (10, 6),
            distance: 6.0,
            obstacle_depth: 1.0,
            overhang_depth: 1.0,
            overhang_thickness: 0.2,
            combined_obstacle_height: 0.25,
            combined_obstacle_depth: 3.0,
            overhang_clearances: (0.30, 0.80, 0.05),
            obstacle_heights: (0.05, 0.40, 0.05),
            combined_clearances: (0.30, 0.80, 0.05),
        }
    }
}

/// The longest length a course param may have, metres.
pub const MAX_LENGTH: f64 = 1000.0;

/// Checks a course length: positive (as every config length) and at most [`MAX_LENGTH`].
fn length(field: &str, x: f64) -> Result<()> {
    positive(field, x)?;
    if x <= MAX_LENGTH {
        Ok(())
    } else {
        Err(Error::config(
            field,
            x,
            &format!("a finite number of metres greater than 0 and at most {MAX_LENGTH}"),
        ))
    }
}

/// Rounds to 1e-6, so that swept values carry no float drift.
fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Number of steps after the first value of a sweep (valid sweeps only).
fn sweep_steps((first, last, step): Sweep) -> usize {
    ((last - first) / step + 1e-9).floor() as usize
}

impl CourseParams {
    /// Parses RON course params; `file` names them in errors.
    pub fn from_ron(text: &str, file: &str) -> Result<CourseParams> {
        let params: CourseParams = crate::error::parse_ron(text, file)?;
        params.validate()?;
        Ok(params)
    }

    /// Reads and parses a RON course params file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<CourseParams> {
        crate::error::load_file(path.as_ref(), CourseParams::from_ron)
    }

    /// The params as pretty RON; [`CourseParams::from_ron`] reads them back unchanged.
    pub fn to_ron(&self) -> String {
        let pretty = ron::ser::PrettyConfig::new()
            .struct_names(true)
            .separate_tuple_members(false);
        ron::ser::to_string_pretty(self, pretty).expect("course params always serialise")
    }

    /// Extent of the terrain in x and y, metres.
    pub fn extent(&self) -> (f64, f64) {
        (
            self.grid.0 as f64 * self.tile_size,
            self.grid.1 as f64 * self.tile_size,
        )
    }

    /// The start: the centre of the spawn tile (x, y).
    pub fn start(&self) -> (f64, f64) {
        let (i, j) = spawn_cell(self.grid.1);
        (
            (i as f64 + 0.5) * self.tile_size,
            (j as f64 + 0.5) * self.tile_size,
        )
    }

    /// The goal: [`CourseParams::distance`] from the start along +x.
    pub fn goal(&self) -> (f64, f64) {
        let (x, y) = self.start();
        (x + self.distance, y)
    }

    /// Where the feature is centred along x: halfway from start to goal.
    pub fn midpoint(&self) -> f64 {
        self.start().0 + self.distance / 2.0
    }

    /// The sweep of a kind's values and its field name.
    fn sweep_of(&self, kind: CourseKind) -> (Sweep, &'static str) {
        match kind {
            CourseKind::Overhanging => (self.overhang_clearances, "overhang_clearances"),
            CourseKind::Obstacle => (self.obstacle_heights, "obstacle_heights"),
            CourseKind::Combined => (self.combined_clearances, "combined_clearances"),
        }
    }

    /// Extent along x of everything a kind places.
    fn feature_depth(&self, kind: CourseKind) -> f64 {
        match kind {
            CourseKind::Overhanging => self.overhang_depth,
            CourseKind::Obstacle => self.obstacle_depth,
            CourseKind::Combined => self.combined_obstacle_depth.max(self.overhang_depth),
        }
    }

    /// Checks every value's range, naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        length("tile_size", self.tile_size)?;
        let (w, h) = self.grid;
        if w == 0
            || h == 0
            || w.checked_mul(h)
                .is_none_or(|n| n > crate::config::MAX_GRID_TILES)
        {
            return Err(Error::config(
                "grid",
                format!("{w}x{h}"),
                "at least 1x1 and at most 1,000,000 tiles",
            ));
        }
        for (field, x) in [
            ("distance", self.distance),
            ("obstacle_depth", self.obstacle_depth),
            ("overhang_depth", self.overhang_depth),
            ("overhang_thickness", self.overhang_thickness),
            ("combined_obstacle_height", self.combined_obstacle_height),
            ("combined_obstacle_depth", self.combined_obstacle_depth),
        ] {
            length(field, x)?;
        }
        let (ex, _) = self.extent();
        let (sx, _) = self.start();
        let (gx, _) = self.goal();
        if gx >= ex {
            return Err(Error::config(
                "distance",
                self.distance,
                &format!(
                    "less than {} m, so that the goal (start x = {sx} m + distance) lies inside \
                     the terrain, {ex} m long",
                    ex - sx
                ),
            ));
        }
        if self.overhang_depth > self.combined_obstacle_depth {
            return Err(Error::config(
                "overhang_depth",
                self.overhang_depth,
                &format!(
                    "at most combined_obstacle_depth ({} m), so that the Combined course's \
                     overhang hangs over its obstacle",
                    self.combined_obstacle_depth
                ),
            ));
        }
        let mid = self.midpoint();
        for kind in CourseKind::ALL {
            let d = self.feature_depth(kind);
            if mid - d / 2.0 <= sx || mid + d / 2.0 >= gx {
                let field = match kind {
                    CourseKind::Overhanging => "overhang_depth",
                    CourseKind::Obstacle => "obstacle_depth",
                    CourseKind::Combined => "combined_obstacle_depth",
                };
                return Err(Error::config(
                    field,
                    d,
                    &format!(
                        "less than the distance ({} m), so that the {kind} feature lies between \
                         start and goal",
                        self.distance
                    ),
                ));
            }
        }
        for kind in CourseKind::ALL {
            let (s @ (first, last, step), field) = self.sweep_of(kind);
            let ok = [first, last, step].iter().all(|v| v.is_finite())
                && first > 0.0
                && last >= first
                && last <= MAX_LENGTH
                && step > 0.0
                && sweep_steps(s) < MAX_SWEEP;
            if !ok {
                return Err(Error::config(
                    field,
                    format!("({first}, {last}, {step})"),
                    &format!(
                        "(first, last, step) with 0 < first <= last <= 1000, step > 0, all \
                         finite, and at most {MAX_SWEEP} values"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks that `value` is one a course of `kind` accepts: a finite height greater than 0
    /// and at most [`MAX_VALUE`] metres (the sweeps only set which values `--all` and `eval`
    /// visit; any value in this range builds).
    pub fn check_value(&self, kind: CourseKind, value: f64) -> Result<()> {
        if value.is_finite() && value > 0.0 && value <= MAX_VALUE {
            return Ok(());
        }
        let what = match kind {
            CourseKind::Overhanging => "an overhang clearance above the ground".to_string(),
            CourseKind::Obstacle => "an obstacle height".to_string(),
            CourseKind::Combined => format!(
                "a clearance above the {} m obstacle",
                self.combined_obstacle_height
            ),
        };
        Err(Error::config(
            &format!("{kind} value"),
            value,
            &format!("{what} in metres, greater than 0 and at most {MAX_VALUE}"),
        ))
    }

    /// The generation config of a course's ground: [`FLAT_TILE`] fixed in every cell (flat),
    /// or at the spawn tile, the goal tile and the columns within [`FLAT_MARGIN`] of the
    /// feature (rough); no overhangs.
    fn config(&self, kind: CourseKind, background: Background) -> Config {
        let (w, h) = self.grid;
        let s = self.tile_size;
        let cell = |x: usize, y: usize| FixedCell {
            x,
            y,
            tile: FLAT_TILE.to_string(),
        };
        let fixed = match background {
            Background::Flat => (0..h)
                .flat_map(|y| (0..w).map(move |x| cell(x, y)))
                .collect(),
            Background::Rough => {
                let (gx, gy) = self.goal();
                let half = self.feature_depth(kind) / 2.0 + FLAT_MARGIN;
                let (lo, hi) = (self.midpoint() - half, self.midpoint() + half);
                let first = ((lo / s).floor().max(0.0) as usize).min(w);
                let last = ((hi / s).ceil().max(0.0) as usize).min(w);
                let mut cells: Vec<FixedCell> = (0..h)
                    .flat_map(|y| (first..last).map(move |x| cell(x, y)))
                    .collect();
                let goal = cell(
                    ((gx / s) as usize).min(w - 1),
                    ((gy / s) as usize).min(h - 1),
                );
                if !cells.contains(&goal) {
                    cells.push(goal);
                }
                cells
            }
        };
        Config {
            grid: self.grid,
            tile_size: s,
            fixed,
            spawn: Some(FLAT_TILE.to_string()),
            overhangs: None,
            ..Config::default()
        }
    }
}

/// One course: a kind, its value (see the module docs), the background and the seed of a
/// rough background.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CourseSpec {
    /// Which course.
    pub kind: CourseKind,
    /// Clearance (Overhanging, Combined) or obstacle height (Obstacle), metres.
    pub value: f64,
    /// The ground around the feature.
    pub background: Background,
    /// Seed of the ground generation (only a rough background depends on it).
    pub seed: u64,
}

/// `value` with two decimals, or as many more (up to six) as it needs.
pub(crate) fn value_text(value: f64) -> String {
    let v = round6(value);
    (2..=6)
        .map(|d| format!("{v:.d$}"))
        .find(|s| s.parse::<f64>().is_ok_and(|p| round6(p) == v))
        .unwrap_or_else(|| format!("{v:.6}"))
}

impl CourseSpec {
    /// A course of `kind` with `value` on flat ground (seed 0).
    pub fn flat(kind: CourseKind, value: f64) -> CourseSpec {
        CourseSpec {
            kind,
            value,
            background: Background::Flat,
            seed: 0,
        }
    }

    /// The course's name, a file name stem: `overhanging_0.30`, `combined_0.325`, and with a
    /// rough background `obstacle_0.20_rough7` (the seed last). Values are written with two
    /// decimals, or as many more (up to six) as they need, so distinct values of a sweep get
    /// distinct names.
    pub fn name(&self) -> String {
        let v = value_text(self.value);
        match self.background {
            Background::Flat => format!("{}_{v}", self.kind),
            Background::Rough => format!("{}_{v}_rough{}", self.kind, self.seed),
        }
    }
}

/// What a course placed, in world coordinates (metres, Z up): the record the metadata of
/// a course's files carries.
pub use crate::export::meta::CourseFeature as Feature;

/// A built course: an ordinary terrain with its start, goal and feature.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    /// What was asked for.
    pub spec: CourseSpec,
    /// The terrain (ground tiles, the obstacle, then the overhang).
    pub terrain: Terrain,
    /// The config of its ground; pass it to [`crate::export::bundle::Exporter`].
    pub config: Config,
    /// Where the robot starts (x, y, ground height); it faces +x.
    pub start: Vec3,
    /// Where it must go: [`CourseParams::distance`] along +x from the start.
    pub goal: Vec3,
    /// What stands between them.
    pub feature: Feature,
}

impl Course {
    /// The course's own parameters as its metadata carries them: the same values as its
    /// [`ManifestEntry`].
    pub fn info(&self) -> CourseInfo {
        let s = self.spec;
        CourseInfo {
            kind: s.kind.name().to_string(),
            value: s.value,
            background: s.background.name().to_string(),
            seed: s.seed,
            name: s.name(),
            start: self.start,
            goal: self.goal,
            feature: self.feature,
        }
    }

    /// An exporter of the course: its files carry its start and goal as the spawn and goal
    /// points (metadata and preview) and its [`Course::info`] in the metadata.
    pub fn exporter(&self, options: ExportOptions) -> Result<Exporter<'_>> {
        Ok(Exporter::new(&self.terrain, &self.config, options)?.with_course(self.info()))
    }
}

/// Builds courses of one library and params, preparing the solver rules only once.
#[derive(Debug, Clone)]
pub struct CourseBuilder<'a> {
    library: &'a TileLibrary,
    params: CourseParams,
    generator: Generator<'a>,
}

impl<'a> CourseBuilder<'a> {
    /// Validates `params` and prepares the ground generation.
    pub fn new(library: &'a TileLibrary, params: &CourseParams) -> Result<Self> {
        params.validate()?;
        let generator = Generator::new(
            library,
            &params.config(CourseKind::Overhanging, Background::Flat),
        )?;
        Ok(CourseBuilder {
            library,
            params: params.clone(),
            generator,
        })
    }

    /// The params in use.
    pub fn params(&self) -> &CourseParams {
        &self.params
    }

    /// Builds the course `spec`.
    pub fn build(&self, spec: &CourseSpec) -> Result<Course> {
        let p = &self.params;
        p.check_value(spec.kind, spec.value)?;
        let config = p.config(spec.kind, spec.background);
        let mut terrain = self.generator.for_config(&config)?.generate(spec.seed)?;
        let (_, ey) = p.extent();
        let mid = p.midpoint();
        let span = |depth: f64, z0: f64, z1: f64| {
            [
                Vec3::new((mid - depth / 2.0) as f32, 0.0, z0 as f32),
                Vec3::new((mid + depth / 2.0) as f32, ey as f32, z1 as f32),
            ]
        };
        let value = round6(spec.value);
        let (obstacle, under) = match spec.kind {
            CourseKind::Overhanging => (None, Some(0.0)),
            CourseKind::Obstacle => (Some(span(p.obstacle_depth, 0.0, value)), None),
            CourseKind::Combined => {
                let h = p.combined_obstacle_height;
                (Some(span(p.combined_obstacle_depth, 0.0, h)), Some(h))
            }
        };
        if let Some([min, max]) = obstacle {
            terrain.add_ground(Shape::AxisBox { min, max });
        }
        let overhang = under.map(|z| {
            let bottom = z + value;
            span(p.overhang_depth, bottom, bottom + p.overhang_thickness)
        });
        if let Some([min, max]) = overhang {
            terrain.add_overhang(Overhang::new(
                OverhangKind::Ceiling,
                (min + max) * 0.5,
                max - min,
                Quat::IDENTITY,
                Vec3::ZERO,
                value as f32,
            ));
        }
        let feature = Feature {
            obstacle,
            overhang,
            clearance: overhang.map(|_| value as f32),
            reference_height: obstacle.map_or(0.0, |[_, max]| max.z),
        };
        let at = |(x, y): (f64, f64)| {
            let p = Vec2::new(x as f32, y as f32);
            let z = terrain.ground_height(self.library, p.x, p.y);
            p.extend(z.unwrap_or(terrain.bottom))
        };
        let (start, goal) = (at(p.start()), at(p.goal()));
        Ok(Course {
            spec: *spec,
            terrain,
            config,
            start,
            goal,
            feature,
        })
    }
}

/// Builds the course `spec` (for many courses, [`CourseBuilder`] prepares the rules once).
pub fn build(library: &TileLibrary, params: &CourseParams, spec: &CourseSpec) -> Result<Course> {
    CourseBuilder::new(library, params)?.build(spec)
}

/// The values of `kind`'s sweep, computed by integer steps and rounded to 1e-6 (so
/// `(0.30, 0.80, 0.05)` is exactly the 11 values 0.30, 0.35, ..., 0.80).
pub fn sweep(params: &CourseParams, kind: CourseKind) -> Vec<f64> {
    let (s @ (first, _, step), _) = params.sweep_of(kind);
    (0..=sweep_steps(s))
        .map(|k| round6(first + k as f64 * step))
        .collect()
}

/// Every course of the benchmark on flat ground: the Overhanging, Obstacle and Combined
/// sweeps, in that order (30 courses with the default params).
pub fn grid(params: &CourseParams) -> Vec<CourseSpec> {
    CourseKind::ALL
        .iter()
        .flat_map(|&kind| {
            sweep(params, kind)
                .into_iter()
                .map(move |v| CourseSpec::flat(kind, v))
        })
        .collect()
}

/// The `manifest.json` of a folder of courses (`terraingen course --all`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Crate version that wrote it.
    pub version: String,
    /// The params the courses were built with.
    pub params: CourseParams,
    /// The courses, in grid order.
    pub courses: Vec<ManifestEntry>,
}

impl Manifest {
    /// A manifest of `courses` built with `params`.
    pub fn new(params: &CourseParams, courses: Vec<ManifestEntry>) -> Manifest {
        Manifest {
            schema: SCHEMA.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            params: params.clone(),
            courses,
        }
    }
}

/// One course in a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// Which course.
    pub kind: CourseKind,
    /// Its value (see the module docs).
    pub value: f64,
    /// Its background.
    pub background: Background,
    /// Its seed.
    pub seed: u64,
    /// Its name, the stem of its files.
    pub name: String,
    /// Where the robot starts (x, y, ground height).
    pub start: Vec3,
    /// Where it must go.
    pub goal: Vec3,
    /// What was placed.
    pub feature: Feature,
    /// The files written, relative to the manifest's folder, with their sizes.
    pub files: Vec<WrittenFile>,
}

impl ManifestEntry {
    /// The entry of `course`, whose files are `files`.
    pub fn new(course: &Course, files: Vec<WrittenFile>) -> ManifestEntry {
        let s = course.spec;
        ManifestEntry {
            kind: s.kind,
            value: s.value,
            background: s.background,
            seed: s.seed,
            name: s.name(),
            start: course.start,
            goal: course.goal,
            feature: course.feature,
            files,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print() {
        for k in CourseKind::ALL {
            assert_eq!(k.to_string().parse::<CourseKind>().unwrap(), k);
        }
        assert_eq!("Rough".parse::<Background>().unwrap(), Background::Rough);
        let e = "bogus".parse::<CourseKind>().unwrap_err().to_string();
        assert!(
            e.contains("`bogus`") && e.contains("overhanging, obstacle, combined"),
            "{e}"
        );
        assert_eq!(value_text(0.3), "0.30");
        assert_eq!(value_text(0.325), "0.325");
        assert_eq!(value_text(0.1 + 0.2), "0.30");
    }

    #[test]
    fn params_round_trip_and_reject_bad_values() {
        let p = CourseParams::default();
        assert_eq!(CourseParams::from_ron(&p.to_ron(), "p.ron").unwrap(), p);
        let e = CourseParams::from_ron("(distance: 12.0)", "p.ron").unwrap_err();
        assert!(e.to_string().contains("distance"), "{e}");
        let e = CourseParams::from_ron("(overhang_depth: 3.5)", "p.ron").unwrap_err();
        assert!(e.to_string().contains("overhang_depth"), "{e}");
        let e =
            CourseParams::from_ron("(obstacle_heights: (0.4, 0.1, 0.05))", "p.ron").unwrap_err();
        assert!(e.to_string().contains("obstacle_heights"), "{e}");
        let e = CourseParams::from_ron("(combined_obstacle_depth: 6.0)", "p.ron").unwrap_err();
        assert!(e.to_string().contains("combined_obstacle_depth"), "{e}");
        assert!(p.check_value(CourseKind::Overhanging, 0.3).is_ok());
        assert!(p.check_value(CourseKind::Obstacle, 0.02).is_ok());
        assert!(p.check_value(CourseKind::Combined, 0.9).is_ok());
        let e = p
            .check_value(CourseKind::Combined, 9.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("9") && e.contains("at most 5"), "{e}");
        assert!(p.check_value(CourseKind::Obstacle, -0.1).is_err());
        assert!(p.check_value(CourseKind::Obstacle, f64::NAN).is_err());
    }
}
