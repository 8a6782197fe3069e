//! Benchmark courses: the Overhanging, Obstacle and Combined terrains of the paper's
//! evaluation (Miki et al., "Learning to walk in confined spaces using 3D representation"),
//! grids beyond the paper that need the whole 6D command (tilted ceilings, narrow openings),
//! and a procedural set of held-out random terrains, as ordinary [`Terrain`]s that every export
//! format writes.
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
//! Beyond the paper ([`CourseKind::PAPER`] are the three above; [`all`] adds these):
//!
//! - [`CourseKind::TiltedPitch`]: a plate ([`OverhangKind::TiltedPlate`]) across the full
//!   width, [`CourseParams::tilted_depth`] long, pitched about y by the spec's
//!   [`CourseSpec::second`] (radians, nose down: it falls towards the goal). The value is the
//!   **clearance at its low edge** (its far bottom edge). A rigid trunk must pass under that
//!   edge, so in this model pitch gains at most `hz·(1 − cos pitch)` (8 mm at 0.4 rad): the
//!   grid checks that a policy reads the sloped ceiling right and does not press into it.
//! - [`CourseKind::TiltedRoll`]: a corridor [`CourseParams::corridor_width`] wide, centred on
//!   the start line, between two walls (ground boxes [`CourseParams::wall_height`] high and
//!   [`CourseParams::tilted_depth`] long, the rest of the width), roofed by a plate rolled
//!   about x by the spec's `second` (radians; the low side at −y, the robot's right). The
//!   value is the clearance at its low edge. Where the level crouch does not fit, moving to
//!   the high side and rolling the trunk with the plate (roll = angle) does.
//! - [`CourseKind::NarrowOpening`]: a wall (ground boxes [`CourseParams::wall_height`] high,
//!   [`CourseParams::opening_depth`] deep) across the full width but for an opening of the
//!   value's **width**, centred [`CourseParams::opening_offset`] to the left (+y) of the start
//!   line, with a lintel (a level [`OverhangKind::Ceiling`] box from the spec's `second`, the
//!   opening's **height**, up to the wall's top; none if the height reaches the top). A robot
//!   must move sideways (vy, holding its heading) to line up with it.
//! - [`CourseKind::Procedural`]: a held-out random terrain of the generator (WFC ground with
//!   overhangs, [`CourseParams::grid`] tiles) from seed [`PROCEDURAL_SEED_BASE`] + k for the
//!   value k = 0, 1, ... ([`CourseParams::procedural_count`] of them), far from the seeds
//!   `0..` that training batches use. Start and goal are the first spawn and goal sites of its
//!   metadata ([`crate::sites`]); the background is ignored.
//!
//! The ground is the flat tile [`FLAT_TILE`] (top at z = 0) in every cell, or, with
//! [`Background::Rough`], ground from the WFC generator everywhere except the spawn tile, the
//! goal tile and every tile column within [`FLAT_MARGIN`] of the feature, which stay flat so
//! that the feature's parameters stay exact. The obstacle is one more ground solid (an
//! axis-aligned box from z = 0 up), the overhang an overhang solid with its [`Overhang`]
//! record (kind ceiling, no rotation), so the terrain keeps its invariants: ground solids
//! first, then overhangs, all closed and non-overlapping. Walls are ground boxes like the
//! obstacle (pushed after the tiles); overhangs are added with [`Terrain::add_overhang`].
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
use crate::overhangs::OverhangConfig;
use crate::sites::find_sites;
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

/// The largest plate angle of a tilted course, radians.
pub const MAX_ANGLE: f64 = 1.2;

/// Seed of the first held-out terrain of [`CourseKind::Procedural`] (value k has seed
/// `PROCEDURAL_SEED_BASE + k`): far from the seeds `0..` that training batches use.
pub const PROCEDURAL_SEED_BASE: u64 = 1_000_000_000;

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
    /// A plate pitched across the full width; value = clearance at its low edge, second =
    /// pitch angle (rad).
    TiltedPitch,
    /// A rolled plate roofing a corridor between walls; value = clearance at its low edge,
    /// second = roll angle (rad).
    TiltedRoll,
    /// A wall with an opening off the start line; value = opening width, second = opening
    /// height (the lintel's bottom).
    NarrowOpening,
    /// A held-out random terrain with overhangs; value = its index k (seed
    /// [`PROCEDURAL_SEED_BASE`] + k).
    Procedural,
}

impl CourseKind {
    /// Every kind, in grid order: the paper's three, then the grids beyond it.
    pub const ALL: [CourseKind; 7] = [
        CourseKind::Overhanging,
        CourseKind::Obstacle,
        CourseKind::Combined,
        CourseKind::TiltedPitch,
        CourseKind::TiltedRoll,
        CourseKind::NarrowOpening,
        CourseKind::Procedural,
    ];

    /// The paper's three kinds ([`grid`]).
    pub const PAPER: [CourseKind; 3] = [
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
            CourseKind::TiltedPitch => "tilted_pitch",
            CourseKind::TiltedRoll => "tilted_roll",
            CourseKind::NarrowOpening => "narrow_opening",
            CourseKind::Procedural => "procedural",
        }
    }

    /// A title for reports: `Overhanging`, `Tilted ceiling (pitch)`, ...
    pub fn title(self) -> &'static str {
        match self {
            CourseKind::Overhanging => "Overhanging",
            CourseKind::Obstacle => "Obstacle",
            CourseKind::Combined => "Combined",
            CourseKind::TiltedPitch => "Tilted ceiling (pitch)",
            CourseKind::TiltedRoll => "Tilted ceiling (roll)",
            CourseKind::NarrowOpening => "Narrow opening",
            CourseKind::Procedural => "Procedural",
        }
    }

    /// Whether it is one of the paper's three ([`CourseKind::PAPER`]).
    pub fn is_paper(self) -> bool {
        CourseKind::PAPER.contains(&self)
    }

    /// Whether its specs carry a second swept value ([`CourseSpec::second`]).
    pub fn has_second(self) -> bool {
        matches!(
            self,
            CourseKind::TiltedPitch | CourseKind::TiltedRoll | CourseKind::NarrowOpening
        )
    }

    /// What a spec's value (and second value) mean, with units, for table headings.
    pub fn value_meaning(self, params: &CourseParams) -> String {
        match self {
            CourseKind::Overhanging => "overhang clearance above the ground, m".into(),
            CourseKind::Obstacle => "obstacle height, m".into(),
            CourseKind::Combined => format!(
                "overhang clearance above the {} m obstacle's top, m",
                params.combined_obstacle_height
            ),
            CourseKind::TiltedPitch => {
                "plate pitch, rad · clearance at the plate's low edge, m".into()
            }
            CourseKind::TiltedRoll => format!(
                "plate roll, rad · clearance at the plate's low edge, m (corridor {} m wide)",
                params.corridor_width
            ),
            CourseKind::NarrowOpening => format!(
                "opening width, m · opening height, m (centre {} m left of the start line)",
                params.opening_offset
            ),
            CourseKind::Procedural => format!(
                "held-out random terrain (seed {PROCEDURAL_SEED_BASE} + k), spawn to goal site"
            ),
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
    /// Tilted ceilings: extent along x of the plate (its own length) and of the corridor's
    /// walls, metres.
    pub tilted_depth: f64,
    /// TiltedPitch: plate pitch angles, radians.
    pub pitch_angles: Sweep,
    /// TiltedPitch: clearances at the plate's low edge, metres.
    pub pitch_clearances: Sweep,
    /// TiltedRoll: width of the corridor between the walls, metres.
    pub corridor_width: f64,
    /// TiltedRoll: plate roll angles, radians.
    pub roll_angles: Sweep,
    /// TiltedRoll: clearances at the plate's low edge, metres.
    pub roll_clearances: Sweep,
    /// Height of the walls (TiltedRoll, NarrowOpening), metres.
    pub wall_height: f64,
    /// NarrowOpening: extent along x of the wall, metres.
    pub opening_depth: f64,
    /// NarrowOpening: how far left (+y) of the start line the opening's centre lies, metres.
    pub opening_offset: f64,
    /// NarrowOpening: opening widths, metres.
    pub opening_widths: Sweep,
    /// NarrowOpening: opening heights (the lintel's bottom), metres.
    pub opening_heights: Sweep,
    /// Procedural: how many held-out terrains.
    pub procedural_count: usize,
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
            tilted_depth: 1.5,
            pitch_angles: (0.1, 0.3, 0.1),
            pitch_clearances: (0.30, 0.50, 0.10),
            corridor_width: 1.0,
            roll_angles: (0.15, 0.35, 0.10),
            roll_clearances: (0.12, 0.28, 0.08),
            wall_height: 1.0,
            opening_depth: 0.5,
            opening_offset: 1.0,
            opening_widths: (0.40, 0.80, 0.10),
            opening_heights: (0.30, 0.70, 0.20),
            procedural_count: 10,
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

    /// The sweep of a kind's values and its field name (`None` for Procedural, whose values
    /// are the indices `0..procedural_count`).
    fn sweep_of(&self, kind: CourseKind) -> Option<(Sweep, &'static str)> {
        Some(match kind {
            CourseKind::Overhanging => (self.overhang_clearances, "overhang_clearances"),
            CourseKind::Obstacle => (self.obstacle_heights, "obstacle_heights"),
            CourseKind::Combined => (self.combined_clearances, "combined_clearances"),
            CourseKind::TiltedPitch => (self.pitch_clearances, "pitch_clearances"),
            CourseKind::TiltedRoll => (self.roll_clearances, "roll_clearances"),
            CourseKind::NarrowOpening => (self.opening_widths, "opening_widths"),
            CourseKind::Procedural => return None,
        })
    }

    /// The sweep of a kind's second values and its field name, if it has them.
    fn second_sweep_of(&self, kind: CourseKind) -> Option<(Sweep, &'static str)> {
        match kind {
            CourseKind::TiltedPitch => Some((self.pitch_angles, "pitch_angles")),
            CourseKind::TiltedRoll => Some((self.roll_angles, "roll_angles")),
            CourseKind::NarrowOpening => Some((self.opening_heights, "opening_heights")),
            _ => None,
        }
    }

    /// Extent along x of everything a kind places (0 for Procedural).
    fn feature_depth(&self, kind: CourseKind) -> f64 {
        match kind {
            CourseKind::Overhanging => self.overhang_depth,
            CourseKind::Obstacle => self.obstacle_depth,
            CourseKind::Combined => self.combined_obstacle_depth.max(self.overhang_depth),
            CourseKind::TiltedPitch | CourseKind::TiltedRoll => self.tilted_depth,
            CourseKind::NarrowOpening => self.opening_depth,
            CourseKind::Procedural => 0.0,
        }
    }

    /// The y range `(low, high)` of TiltedRoll's corridor: centred on the start line.
    pub fn corridor(&self) -> (f64, f64) {
        let y = self.start().1;
        (y - self.corridor_width / 2.0, y + self.corridor_width / 2.0)
    }

    /// The y range `(low, high)` of NarrowOpening's opening of `width`.
    pub fn opening(&self, width: f64) -> (f64, f64) {
        let y = self.start().1 + self.opening_offset;
        (y - width / 2.0, y + width / 2.0)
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
            ("tilted_depth", self.tilted_depth),
            ("corridor_width", self.corridor_width),
            ("wall_height", self.wall_height),
            ("opening_depth", self.opening_depth),
        ] {
            length(field, x)?;
        }
        if !(self.opening_offset.is_finite() && self.opening_offset.abs() <= MAX_LENGTH) {
            return Err(Error::config(
                "opening_offset",
                self.opening_offset,
                "a finite number of metres from -1000 to 1000",
            ));
        }
        if self.procedural_count > MAX_SWEEP {
            return Err(Error::config(
                "procedural_count",
                self.procedural_count,
                &format!("at most {MAX_SWEEP}"),
            ));
        }
        let (_, ey) = self.extent();
        let (lo, hi) = self.corridor();
        if lo <= 0.0 || hi >= ey {
            return Err(Error::config(
                "corridor_width",
                self.corridor_width,
                &format!(
                    "a corridor around the start line (y = {}) inside the terrain, {ey} m wide",
                    self.start().1
                ),
            ));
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
            if kind == CourseKind::Procedural {
                continue;
            }
            let d = self.feature_depth(kind);
            if mid - d / 2.0 <= sx || mid + d / 2.0 >= gx {
                let field = match kind {
                    CourseKind::Overhanging => "overhang_depth",
                    CourseKind::Obstacle => "obstacle_depth",
                    CourseKind::Combined => "combined_obstacle_depth",
                    CourseKind::NarrowOpening => "opening_depth",
                    _ => "tilted_depth",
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
        let sweeps = CourseKind::ALL
            .iter()
            .flat_map(|&k| [self.sweep_of(k), self.second_sweep_of(k)])
            .flatten();
        for (s @ (first, last, step), field) in sweeps {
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
        for (w, field) in [
            (self.opening_widths.1, "opening_widths"),
            (self.opening_widths.0, "opening_widths"),
        ] {
            let (lo, hi) = self.opening(w);
            if lo <= 0.0 || hi >= ey {
                return Err(Error::config(
                    field,
                    w,
                    &format!(
                        "an opening (centre y = {} m) inside the terrain, {ey} m wide",
                        self.start().1 + self.opening_offset
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks that `value` is one a course of `kind` accepts: a finite height or width
    /// greater than 0 and at most [`MAX_VALUE`] metres (the sweeps only set which values
    /// `--all` and `eval` visit; any value in this range builds); for Procedural an index
    /// `0, 1, ...` below [`MAX_SWEEP`].
    pub fn check_value(&self, kind: CourseKind, value: f64) -> Result<()> {
        if kind == CourseKind::Procedural {
            if value.is_finite() && value >= 0.0 && value.fract() == 0.0 && value < MAX_SWEEP as f64
            {
                return Ok(());
            }
            return Err(Error::config(
                &format!("{kind} value"),
                value,
                &format!(
                    "the index of a held-out terrain: a whole number from 0 to {}",
                    MAX_SWEEP - 1
                ),
            ));
        }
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
            CourseKind::TiltedPitch | CourseKind::TiltedRoll => {
                "a clearance at the plate's low edge".to_string()
            }
            CourseKind::NarrowOpening | CourseKind::Procedural => "an opening width".to_string(),
        };
        Err(Error::config(
            &format!("{kind} value"),
            value,
            &format!("{what} in metres, greater than 0 and at most {MAX_VALUE}"),
        ))
    }

    /// Checks a whole spec: its value ([`CourseParams::check_value`]) and its second value,
    /// which the tilted kinds (an angle in radians, greater than 0 and at most 1.2) and
    /// NarrowOpening (a height in metres, greater than 0 and at most [`MAX_VALUE`]) need and
    /// the others must not have; an opening must lie inside the terrain.
    pub fn check_spec(&self, spec: &CourseSpec) -> Result<()> {
        let kind = spec.kind;
        self.check_value(kind, spec.value)?;
        let field = format!("{kind} second value");
        match (kind, spec.second) {
            (CourseKind::TiltedPitch | CourseKind::TiltedRoll, Some(a))
                if a.is_finite() && a > 0.0 && a <= MAX_ANGLE => {}
            (CourseKind::TiltedPitch | CourseKind::TiltedRoll, a) => {
                return Err(Error::config(
                    &field,
                    shown(a),
                    &format!(
                        "the plate's angle in radians, greater than 0 and at most {MAX_ANGLE}"
                    ),
                ))
            }
            (CourseKind::NarrowOpening, Some(h)) if h.is_finite() && h > 0.0 && h <= MAX_VALUE => {
                let (_, ey) = self.extent();
                let (lo, hi) = self.opening(spec.value);
                if lo <= 0.0 || hi >= ey {
                    return Err(Error::config(
                        &format!("{kind} value"),
                        spec.value,
                        &format!("an opening width that keeps the opening inside the terrain, {ey} m wide"),
                    ));
                }
            }
            (CourseKind::NarrowOpening, h) => {
                return Err(Error::config(
                    &field,
                    shown(h),
                    &format!(
                        "the opening's height in metres, greater than 0 and at most {MAX_VALUE}"
                    ),
                ))
            }
            (_, None) => {}
            (_, Some(x)) => {
                return Err(Error::config(
                    &field,
                    x,
                    "no second value (only tilted_pitch, tilted_roll and narrow_opening have one)",
                ))
            }
        }
        Ok(())
    }

    /// The generation config of a course's ground: [`FLAT_TILE`] fixed in every cell (flat),
    /// or at the spawn tile, the goal tile and the columns within [`FLAT_MARGIN`] of the
    /// feature (rough); no overhangs.
    fn config(&self, kind: CourseKind, background: Background) -> Config {
        let (w, h) = self.grid;
        let s = self.tile_size;
        if kind == CourseKind::Procedural {
            return Config {
                grid: self.grid,
                tile_size: s,
                spawn: Some(FLAT_TILE.to_string()),
                overhangs: Some(OverhangConfig::default()),
                ..Config::default()
            };
        }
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
/// rough background, and for the kinds with two swept parameters the second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CourseSpec {
    /// Which course.
    pub kind: CourseKind,
    /// Clearance (Overhanging, Combined, the tilted kinds: at the plate's low edge), obstacle
    /// height (Obstacle) or opening width (NarrowOpening), metres; for Procedural the index
    /// of the held-out terrain.
    pub value: f64,
    /// The ground around the feature (Procedural ignores it).
    pub background: Background,
    /// Seed of the ground generation (a rough background, or Procedural's whole terrain).
    pub seed: u64,
    /// The second swept parameter: the plate's angle (tilted kinds, radians) or the
    /// opening's height (NarrowOpening, metres); `None` for the others (and then not
    /// serialised, so the paper's specs serialise as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<f64>,
}

/// A second value as errors show it: the number, or `missing`.
fn shown(x: Option<f64>) -> String {
    x.map_or_else(|| "missing".to_string(), |x| x.to_string())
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
    /// A course of `kind` with `value` on flat ground (seed 0); for Procedural the held-out
    /// terrain `value` ([`CourseSpec::procedural`]).
    pub fn flat(kind: CourseKind, value: f64) -> CourseSpec {
        if kind == CourseKind::Procedural {
            return CourseSpec::procedural(value.max(0.0) as usize);
        }
        CourseSpec {
            kind,
            value,
            background: Background::Flat,
            seed: 0,
            second: None,
        }
    }

    /// A course of a kind with two swept parameters (`value`, then `second`) on flat ground.
    pub fn with_second(kind: CourseKind, value: f64, second: f64) -> CourseSpec {
        CourseSpec {
            second: Some(second),
            ..CourseSpec::flat(kind, value)
        }
    }

    /// Held-out terrain `k` of [`CourseKind::Procedural`]: seed [`PROCEDURAL_SEED_BASE`] + k.
    pub fn procedural(k: usize) -> CourseSpec {
        CourseSpec {
            kind: CourseKind::Procedural,
            value: k as f64,
            background: Background::Flat,
            seed: PROCEDURAL_SEED_BASE.wrapping_add(k as u64),
            second: None,
        }
    }

    /// This spec on `background` with `seed`, for the kinds that take a background; a
    /// Procedural spec is returned unchanged (its seed is its terrain).
    pub fn on(self, background: Background, seed: u64) -> CourseSpec {
        if self.kind == CourseKind::Procedural {
            return self;
        }
        CourseSpec {
            background,
            seed,
            ..self
        }
    }

    /// The row label of reports: the value for the paper's kinds (`0.30`), `pitch 0.20 ·
    /// 0.45` and `roll 0.25 · 0.20` (angle · clearance), `w 0.50 · h 0.30` (opening width ·
    /// height), `seed 1000000003` (Procedural).
    pub fn label(&self) -> String {
        let v = value_text(self.value);
        let second = self.second.map(value_text).unwrap_or_default();
        match self.kind {
            CourseKind::Overhanging | CourseKind::Obstacle | CourseKind::Combined => v,
            CourseKind::TiltedPitch => format!("pitch {second} · {v}"),
            CourseKind::TiltedRoll => format!("roll {second} · {v}"),
            CourseKind::NarrowOpening => format!("w {v} · h {second}"),
            CourseKind::Procedural => format!("seed {}", self.seed),
        }
    }

    /// The course's name, a file name stem: `overhanging_0.30`, `combined_0.325`, and with a
    /// rough background `obstacle_0.20_rough7` (the seed last). Values are written with two
    /// decimals, or as many more (up to six) as they need, so distinct values of a sweep get
    /// distinct names. The kinds with a second value name it first: `tilted_pitch0.20_0.45`
    /// (angle, clearance), `tilted_roll0.25_0.20`, `narrow_opening_w0.50_h0.30`; Procedural
    /// courses are named by their seed: `procedural_1000000003`.
    pub fn name(&self) -> String {
        let v = value_text(self.value);
        let second = self.second.map(value_text).unwrap_or_default();
        let base = match self.kind {
            CourseKind::Procedural => return format!("{}_{}", self.kind, self.seed),
            CourseKind::TiltedPitch | CourseKind::TiltedRoll => {
                format!("{}{second}_{v}", self.kind)
            }
            CourseKind::NarrowOpening => format!("{}_w{v}_h{second}", self.kind),
            _ => format!("{}_{v}", self.kind),
        };
        match self.background {
            Background::Flat => base,
            Background::Rough => format!("{base}_rough{}", self.seed),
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
            second: s.second,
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

/// File name of the manifest [`CourseBuilder::write_all`] writes.
pub const MANIFEST_FILE: &str = "manifest.json";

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

    /// Builds every course of `specs` and writes its `artifacts` into `dir` (course files
    /// named by [`CourseSpec::name`], then [`MANIFEST_FILE`]), all or nothing: staged in
    /// parallel, committed together. What `terraingen course --all` and the Python package's
    /// `write_courses` do.
    pub fn write_all(
        &self,
        specs: &[CourseSpec],
        artifacts: &[crate::export::bundle::Artifact],
        options: ExportOptions,
        dir: &std::path::Path,
    ) -> Result<Manifest> {
        use crate::export::Staging;
        use rayon::prelude::*;
        let built: Vec<Result<(ManifestEntry, Staging)>> = specs
            .par_iter()
            .map(|spec| {
                let course = self.build(spec)?;
                let exporter = course.exporter(options)?;
                let mut staging = Staging::default();
                let files = exporter.stage(artifacts, dir, &spec.name(), &mut staging)?;
                Ok((ManifestEntry::new(&course, files), staging))
            })
            .collect();
        let mut staging = Staging::default();
        let mut entries = Vec::new();
        for b in built {
            let (entry, one) = b?;
            staging.append(one);
            entries.push(entry);
        }
        let manifest = Manifest::new(&self.params, entries);
        staging.stage(dir.join(MANIFEST_FILE), |w| {
            serde_json::to_writer_pretty(&mut *w, &manifest)?;
            w.write_all(b"\n")
        })?;
        staging.commit()?;
        Ok(manifest)
    }
    /// Builds the course `spec` (checked by [`CourseParams::check_spec`]).
    pub fn build(&self, spec: &CourseSpec) -> Result<Course> {
        let p = &self.params;
        p.check_spec(spec)?;
        let config = p.config(spec.kind, spec.background);
        if spec.kind == CourseKind::Procedural {
            return self.build_procedural(spec, config);
        }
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
        let second = spec.second.map(round6).unwrap_or(0.0);
        let feature = match spec.kind {
            CourseKind::Overhanging | CourseKind::Obstacle | CourseKind::Combined => {
                let (obstacle, under) = match spec.kind {
                    CourseKind::Obstacle => (Some(span(p.obstacle_depth, 0.0, value)), None),
                    CourseKind::Combined => {
                        let h = p.combined_obstacle_height;
                        (Some(span(p.combined_obstacle_depth, 0.0, h)), Some(h))
                    }
                    _ => (None, Some(0.0)),
                };
                if let Some([min, max]) = obstacle {
                    terrain.add_ground(Shape::AxisBox { min, max });
                }
                let overhang = under.map(|z| {
                    let bottom = z + value;
                    span(p.overhang_depth, bottom, bottom + p.overhang_thickness)
                });
                if let Some([min, max]) = overhang {
                    terrain.add_overhang(level_box(min, max, value));
                }
                Feature {
                    obstacle,
                    overhang,
                    clearance: overhang.map(|_| value as f32),
                    reference_height: obstacle.map_or(0.0, |[_, max]| max.z),
                }
            }
            CourseKind::TiltedPitch => {
                let (l, t) = (p.tilted_depth, p.overhang_thickness);
                let (sin, cos) = second.sin_cos();
                // the lowest point of the pitched box is its far bottom edge
                let z = value + l / 2.0 * sin + t / 2.0 * cos;
                let center = Vec3::new(mid as f32, (ey / 2.0) as f32, z as f32);
                let size = Vec3::new(l as f32, ey as f32, t as f32);
                let rotation = Quat::from_rotation_y(second as f32);
                let rpy = Vec3::new(0.0, second as f32, 0.0);
                let plate = (center, size, rotation, rpy);
                tilted_plate(&mut terrain, plate, value, None)
            }
            CourseKind::TiltedRoll => {
                let (lo, hi) = p.corridor();
                let walls = walls(&mut terrain, p, p.tilted_depth, lo, hi);
                let t = p.overhang_thickness;
                let (sin, cos) = second.sin_cos();
                // the rotated cross-section fills the corridor but for WALL_GAP at each wall
                let across = hi - lo - 2.0 * WALL_GAP;
                let w = (across - t * sin) / cos;
                let z = value + w / 2.0 * sin + t / 2.0 * cos;
                let center = Vec3::new(mid as f32, ((lo + hi) / 2.0) as f32, z as f32);
                let size = Vec3::new(p.tilted_depth as f32, w as f32, t as f32);
                let rotation = Quat::from_rotation_x(second as f32);
                let rpy = Vec3::new(second as f32, 0.0, 0.0);
                let plate = (center, size, rotation, rpy);
                tilted_plate(&mut terrain, plate, value, Some(walls))
            }
            CourseKind::NarrowOpening | CourseKind::Procedural => {
                let (lo, hi) = p.opening(value);
                let walls = walls(&mut terrain, p, p.opening_depth, lo, hi);
                let lintel = (second < p.wall_height).then(|| {
                    let [min, max] = walls;
                    [
                        Vec3::new(min.x, lo as f32, second as f32),
                        Vec3::new(max.x, hi as f32, max.z),
                    ]
                });
                if let Some([min, max]) = lintel {
                    terrain.add_overhang(level_box(min, max, second));
                }
                Feature {
                    obstacle: Some(walls),
                    overhang: lintel,
                    clearance: lintel.map(|_| second as f32),
                    reference_height: 0.0,
                }
            }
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

    /// A held-out random terrain: the generator's ground and overhangs from the spec's seed,
    /// start and goal at its first spawn and goal sites.
    fn build_procedural(&self, spec: &CourseSpec, config: Config) -> Result<Course> {
        let terrain = self.generator.for_config(&config)?.generate(spec.seed)?;
        let sites = find_sites(&terrain, &config.sites)?;
        let (Some(&start), Some(&goal)) = (sites.spawns.first(), sites.goals.first()) else {
            return Err(Error::config(
                "procedural course seed",
                spec.seed,
                "a seed whose terrain has a spawn and a goal site",
            ));
        };
        Ok(Course {
            spec: *spec,
            terrain,
            config,
            start,
            goal,
            feature: Feature {
                obstacle: None,
                overhang: None,
                clearance: None,
                reference_height: 0.0,
            },
        })
    }
}

/// Gap between a corridor's walls and its roof plate, metres (so that they never overlap).
const WALL_GAP: f64 = 0.001;

/// A level overhang box from `min` to `max` with `clearance`.
fn level_box(min: Vec3, max: Vec3, clearance: f64) -> Overhang {
    Overhang::new(
        OverhangKind::Ceiling,
        (min + max) * 0.5,
        max - min,
        Quat::IDENTITY,
        Vec3::ZERO,
        clearance as f32,
    )
}

/// Adds a tilted plate (centre, size, rotation, roll-pitch-yaw) whose low edge is
/// `clearance` over the ground, and returns the feature it makes with `obstacle`.
fn tilted_plate(
    terrain: &mut Terrain,
    (center, size, rotation, rpy): (Vec3, Vec3, Quat, Vec3),
    clearance: f64,
    obstacle: Option<[Vec3; 2]>,
) -> Feature {
    let plate = Overhang::new(
        OverhangKind::TiltedPlate,
        center,
        size,
        rotation,
        rpy,
        clearance as f32,
    );
    let k = terrain.add_overhang(plate);
    Feature {
        obstacle,
        overhang: Some(aabb_of(terrain, k)),
        clearance: Some(clearance as f32),
        reference_height: 0.0,
    }
}

/// The bounding box of overhang `k`'s solid.
fn aabb_of(terrain: &Terrain, k: usize) -> [Vec3; 2] {
    let b = terrain.solids()[terrain.overhangs()[k].solid()]
        .shape
        .aabb();
    [b.min, b.max]
}

/// Pushes the two walls (ground boxes [`CourseParams::wall_height`] high, `depth` along x,
/// centred on the midpoint) that leave free only `lo..hi` in y; returns their bounding box.
fn walls(terrain: &mut Terrain, p: &CourseParams, depth: f64, lo: f64, hi: f64) -> [Vec3; 2] {
    let (_, ey) = p.extent();
    let mid = p.midpoint();
    let (x0, x1) = ((mid - depth / 2.0) as f32, (mid + depth / 2.0) as f32);
    let h = p.wall_height as f32;
    for (y0, y1) in [(0.0, lo), (hi, ey)] {
        terrain.add_ground(Shape::AxisBox {
            min: Vec3::new(x0, y0 as f32, 0.0),
            max: Vec3::new(x1, y1 as f32, h),
        });
    }
    [Vec3::new(x0, 0.0, 0.0), Vec3::new(x1, ey as f32, h)]
}

/// Builds the course `spec` (for many courses, [`CourseBuilder`] prepares the rules once).
pub fn build(library: &TileLibrary, params: &CourseParams, spec: &CourseSpec) -> Result<Course> {
    CourseBuilder::new(library, params)?.build(spec)
}

/// The values of a sweep, computed by integer steps and rounded to 1e-6.
fn values(s @ (first, _, step): Sweep) -> Vec<f64> {
    (0..=sweep_steps(s))
        .map(|k| round6(first + k as f64 * step))
        .collect()
}

/// The values of `kind`'s sweep, computed by integer steps and rounded to 1e-6 (so
/// `(0.30, 0.80, 0.05)` is exactly the 11 values 0.30, 0.35, ..., 0.80); for the kinds with
/// a second value the first value's sweep, for Procedural the indices `0..procedural_count`.
pub fn sweep(params: &CourseParams, kind: CourseKind) -> Vec<f64> {
    match params.sweep_of(kind) {
        Some((s, _)) => values(s),
        None => (0..params.procedural_count).map(|k| k as f64).collect(),
    }
}

/// Every course of one kind on flat ground, in grid order: the value sweep; for the kinds
/// with a second value, for each second value (outer) each value (inner); for Procedural
/// the held-out terrains `0..procedural_count`.
pub fn kind_grid(params: &CourseParams, kind: CourseKind) -> Vec<CourseSpec> {
    let firsts = sweep(params, kind);
    match params.second_sweep_of(kind) {
        None => firsts
            .into_iter()
            .map(|v| CourseSpec::flat(kind, v))
            .collect(),
        Some((s, _)) => values(s)
            .into_iter()
            .flat_map(|b| {
                firsts
                    .iter()
                    .map(move |&v| CourseSpec::with_second(kind, v, b))
            })
            .collect(),
    }
}

/// Every course of the paper's benchmark on flat ground: the Overhanging, Obstacle and
/// Combined sweeps, in that order (30 courses with the default params).
pub fn grid(params: &CourseParams) -> Vec<CourseSpec> {
    specs(params, &CourseKind::PAPER, Background::Flat, 0)
}

/// Every course of every kind ([`CourseKind::ALL`]) on flat ground: the paper's [`grid`],
/// then the tilted-ceiling, narrow-opening and procedural sets (30 + 9 + 9 + 15 + 10 = 73
/// with the default params).
pub fn all(params: &CourseParams) -> Vec<CourseSpec> {
    specs(params, &CourseKind::ALL, Background::Flat, 0)
}

/// The courses of `kinds` (in [`CourseKind::ALL`] order, whatever the order of `kinds`,
/// each kind once), on `background` with `seed` where the kind takes a background
/// ([`CourseSpec::on`]: Procedural keeps its own seeds). What `eval --courses LIST` and
/// `course --all` run.
pub fn specs(
    params: &CourseParams,
    kinds: &[CourseKind],
    background: Background,
    seed: u64,
) -> Vec<CourseSpec> {
    CourseKind::ALL
        .iter()
        .filter(|k| kinds.contains(k))
        .flat_map(|&kind| kind_grid(params, kind))
        .map(|s| s.on(background, seed))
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
    /// Its second value, if its kind has one (not written otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<f64>,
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
            second: s.second,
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
