//! The generation config: grid, tile size, connectivity, solver limits, weights, constraints
//! and overhangs. Serialised as RON; `terraingen config` prints the defaults. Every field has a
//! default, so a config file need only name what it changes, and unknown fields are errors.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::connectivity::ConnectivityConfig;
pub(crate) use crate::error::positive;
use crate::error::{at_most, non_negative, Error, Result};
pub use crate::overhangs::{KindWeights, OverhangConfig, Passability};
use crate::sites::SiteConfig;
use crate::wfc::SolveOptions;

/// Most tiles a grid may have (width × height).
pub const MAX_GRID_TILES: usize = 1_000_000;

/// Largest `tile_size`, metres.
pub const MAX_TILE_SIZE: f64 = 1000.0;

/// Smallest `tile_size`, metres.
pub const MIN_TILE_SIZE: f64 = 0.01;

/// Largest magnitude of a height in the config (`ground_bottom`, `border`, `max_riser`,
/// `connectivity.quantum`), metres.
pub const MAX_HEIGHT: f64 = 1000.0;

/// Everything that, with a tile library and a seed, determines a terrain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Tiles along x and y.
    pub grid: (usize, usize),
    /// Edge length of a tile, metres.
    pub tile_size: f64,
    /// Height of the bottom face of all ground solids, metres (below every tile's lowest point).
    pub ground_bottom: f64,
    /// Edge-profile sampling and matching.
    pub connectivity: ConnectivityConfig,
    /// WFC search limits.
    pub wfc: SolveOptions,
    /// Family name → weight, replacing the weight in the family's file.
    pub family_weights: BTreeMap<String, f64>,
    /// Tile name → weight, replacing the family-derived weight of that tile.
    pub tile_weights: BTreeMap<String, f64>,
    /// Cells forced to a given tile.
    pub fixed: Vec<FixedCell>,
    /// If set, the outer edges of the grid must be flat at this height (metres).
    pub border: Option<f64>,
    /// Spawn tile: forced at the middle of the west (x = 0) column; the robot starts there.
    pub spawn: Option<String>,
    /// If set, only tiles whose largest internal height jump ([`crate::tiles::TileShape::max_riser`])
    /// is at most this many metres are used (difficulty levels lower it).
    pub max_riser: Option<f64>,
    /// Overhangs; `None` for ground only.
    pub overhangs: Option<OverhangConfig>,
    /// What counts as a place to stand, for the spawn and goal points in the metadata.
    pub sites: SiteConfig,
}

/// A cell forced to a tile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixedCell {
    /// Column (0-based, along x).
    pub x: usize,
    /// Row (0-based, along y).
    pub y: usize,
    /// Tile name.
    pub tile: String,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            grid: (20, 20),
            tile_size: 2.0,
            ground_bottom: -0.5,
            connectivity: ConnectivityConfig::default(),
            wfc: SolveOptions::default(),
            family_weights: BTreeMap::new(),
            tile_weights: BTreeMap::new(),
            fixed: Vec::new(),
            border: None,
            spawn: Some("flat_h0".into()),
            max_riser: None,
            overhangs: Some(OverhangConfig::default()),
            sites: SiteConfig::default(),
        }
    }
}

impl Config {
    /// Parses a RON config; `file` names it in errors.
    pub fn from_ron(text: &str, file: &str) -> Result<Config> {
        let cfg: Config = crate::error::parse_ron(text, file)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and parses a RON config file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Config> {
        crate::error::load_file(path.as_ref(), Config::from_ron)
    }

    /// The config as pretty RON with a short header comment (what `terraingen config`
    /// prints); [`Config::from_ron`] reads it back unchanged.
    pub fn to_ron(&self) -> String {
        let pretty = ron::ser::PrettyConfig::new()
            .depth_limit(4)
            .struct_names(true)
            .separate_tuple_members(false);
        let body = ron::ser::to_string_pretty(self, pretty).expect("a config always serialises");
        format!(
            "// terraingen config: lengths in metres, angles in degrees. Every field may be left\n\
             // out to keep its default; optional values may be written bare (`border: 0.0`).\n\
             // Field meanings: README.md, section Config, and the rustdoc of terraingen::Config.\n{body}"
        )
    }

    /// Checks every value's range, naming the first offending field. Every number has a
    /// finite documented bound (README, section Config), and the sizes that follow from several
    /// fields together (tiles, clearance cells, overhangs) are checked against
    /// their budgets, so a valid config cannot make generation allocate without limit or produce
    /// non-finite geometry.
    pub fn validate(&self) -> Result<()> {
        self.validate_grid()?;
        self.validate_connectivity()?;
        self.validate_wfc()?;
        self.validate_tiles()?;
        self.sites.validate()?;
        if let Some(o) = &self.overhangs {
            o.validate()?;
            o.check_size(self.extent())?;
        }
        Ok(())
    }

    /// Extent of the grid in x and y, metres, as the terrain will compute it.
    fn extent(&self) -> glam::Vec2 {
        grid_extent(self.grid, self.tile_size)
    }

    /// `grid`, `tile_size` and `ground_bottom`.
    fn validate_grid(&self) -> Result<()> {
        let (w, h) = self.grid;
        if w == 0 || h == 0 || w.checked_mul(h).is_none_or(|n| n > MAX_GRID_TILES) {
            return Err(Error::config(
                "grid",
                format!("{w}x{h}"),
                "at least 1x1 and at most 1,000,000 tiles (e.g. 1000x1000)",
            ));
        }
        positive("tile_size", self.tile_size)?;
        if self.tile_size > MAX_TILE_SIZE {
            return Err(Error::config("tile_size", self.tile_size, "at most 1000 m"));
        }
        if self.tile_size < MIN_TILE_SIZE {
            return Err(Error::config(
                "tile_size",
                self.tile_size,
                "at least 0.01 m",
            ));
        }
        if !(self.ground_bottom.is_finite() && self.ground_bottom.abs() <= MAX_HEIGHT) {
            return Err(Error::config(
                "ground_bottom",
                self.ground_bottom,
                "a finite height in metres from -1000 to 1000, below the lowest point of \
                 every tile",
            ));
        }
        Ok(())
    }

    /// `connectivity`.
    fn validate_connectivity(&self) -> Result<()> {
        positive("connectivity.spacing", self.connectivity.spacing)?;
        positive("connectivity.quantum", self.connectivity.quantum)?;
        at_most(
            "connectivity.quantum",
            self.connectivity.quantum,
            MAX_HEIGHT,
            "m",
        )?;
        if self.connectivity.tolerance > 1000 {
            return Err(Error::config(
                "connectivity.tolerance",
                self.connectivity.tolerance,
                "0 to 1000 quanta",
            ));
        }
        Ok(())
    }

    /// `wfc`.
    fn validate_wfc(&self) -> Result<()> {
        if !(self.wfc.budget_growth.is_finite() && (1.0..=1000.0).contains(&self.wfc.budget_growth))
        {
            return Err(Error::config(
                "wfc.budget_growth",
                self.wfc.budget_growth,
                "a finite factor from 1 to 1000",
            ));
        }
        if self.wfc.max_attempts == 0 || self.wfc.max_attempts > 1000 {
            return Err(Error::config(
                "wfc.max_attempts",
                self.wfc.max_attempts,
                "1 to 1000",
            ));
        }
        let (lo, hi) = crate::wfc::chunked::CHUNK_RANGE;
        if !(lo..=hi).contains(&self.wfc.chunk) {
            return Err(Error::config(
                "wfc.chunk",
                self.wfc.chunk,
                "8 to 1000 cells",
            ));
        }
        if self.wfc.chunked_above > MAX_GRID_TILES {
            return Err(Error::config(
                "wfc.chunked_above",
                self.wfc.chunked_above,
                "0 to 1,000,000 cells",
            ));
        }
        Ok(())
    }

    /// Weights, fixed cells, `border` and `max_riser`.
    fn validate_tiles(&self) -> Result<()> {
        let (w, h) = self.grid;
        for (k, v) in self.family_weights.iter().chain(&self.tile_weights) {
            non_negative(&format!("weight of `{k}`"), *v)?;
            if *v > 1e9 {
                return Err(Error::config(&format!("weight of `{k}`"), v, "at most 1e9"));
            }
        }
        for f in &self.fixed {
            if f.x >= w || f.y >= h {
                return Err(Error::config(
                    "fixed",
                    format!("({}, {})", f.x, f.y),
                    &format!("a cell inside the {w}x{h} grid"),
                ));
            }
        }
        if let Some(b) = self.border {
            if !(b.is_finite() && b.abs() <= MAX_HEIGHT) {
                return Err(Error::config(
                    "border",
                    b,
                    "a height in metres between -1000 and 1000",
                ));
            }
        }
        if let Some(r) = self.max_riser {
            non_negative("max_riser", r)?;
            at_most("max_riser", r, MAX_HEIGHT, "m")?;
        }
        Ok(())
    }
}

/// Extent in x and y, metres, of a grid of `grid` tiles of `tile_size`, computed as
/// [`crate::Terrain::extent`] computes it (so that size checks see the terrain's numbers).
pub(crate) fn grid_extent(grid: (usize, usize), tile_size: f64) -> glam::Vec2 {
    glam::Vec2::new(grid.0 as f32, grid.1 as f32) * tile_size as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_ron() {
        let c = Config::default();
        let back = Config::from_ron(&c.to_ron(), "x").unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn partial_configs_and_errors() {
        let c = Config::from_ron("(grid: (5, 7))", "c.ron").unwrap();
        assert_eq!(c.grid, (5, 7));
        assert_eq!(c.tile_size, 2.0);
        let e = Config::from_ron("(grid: (9223372036854775808, 2))", "c.ron").unwrap_err();
        assert!(e.to_string().contains("at most 1,000,000 tiles"), "{e}");
        let e = Config::from_ron("(border: -1e300)", "c.ron").unwrap_err();
        assert!(e.to_string().contains("border"), "{e}");
        let e = Config::from_ron("(connectivity: (tolerance: 2147483648))", "c.ron").unwrap_err();
        assert!(e.to_string().contains("tolerance"), "{e}");
        let e = Config::from_ron("(family_weights: {\"flat\": 1e308})", "c.ron").unwrap_err();
        assert!(e.to_string().contains("at most 1e9"), "{e}");
        let e = Config::from_ron("(overhangs: (density: 1e9))", "c.ron").unwrap_err();
        assert!(e.to_string().contains("overhangs.density"), "{e}");
        let e = Config::from_ron("(grid: (0, 0))", "c.ron").unwrap_err();
        assert!(e.to_string().contains("grid = 0x0"), "{e}");
        let e = Config::from_ron("(tile_size: -1.0)", "c.ron").unwrap_err();
        assert!(e.to_string().contains("tile_size = -1"), "{e}");
        let e = Config::from_ron("(tile_size: NaN)", "c.ron").unwrap_err();
        assert!(e.to_string().contains("tile_size = NaN"), "{e}");
        let e = Config::from_ron("(\n  grid: (3, 3),\n  colour: 1)", "c.ron").unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("c.ron:3:") && s.contains("colour"), "{s}");
        let e =
            Config::from_ron("(overhangs: Some((clearance: (1.0, 0.5))))", "c.ron").unwrap_err();
        assert!(e.to_string().contains("overhangs.clearance"), "{e}");
    }
}
