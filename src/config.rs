//! The generation config: grid, tile size, connectivity, solver limits, weights, constraints
//! and overhangs. Serialised as RON; `terraingen config` prints the defaults. Every field has a
//! default, so a config file need only name what it changes, and unknown fields are errors.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::connectivity::ConnectivityConfig;
use crate::error::{Error, Result};
use crate::sites::SiteConfig;
use crate::wfc::SolveOptions;

/// Most tiles a grid may have.
pub const MAX_CELLS: usize = 1_000_000;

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

/// Relative frequencies of overhang kinds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KindWeights {
    /// Wide level slabs.
    pub ceiling: f64,
    /// Long narrow bars.
    pub beam: f64,
    /// Rolled/pitched slabs.
    pub tilted_plate: f64,
    /// Two slabs with a narrow opening between them.
    pub opening_pair: f64,
}

impl Default for KindWeights {
    fn default() -> Self {
        KindWeights {
            ceiling: 1.0,
            beam: 1.0,
            tilted_plate: 1.0,
            opening_pair: 0.5,
        }
    }
}

/// The robot that must still be able to cross the terrain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Passability {
    /// Free height the crouched robot needs, metres.
    pub clearance: f64,
    /// Robot width, metres (the path must be this wide).
    pub width: f64,
    /// Largest height difference it can step between neighbouring grid cells, metres.
    pub max_step: f64,
    /// Grid cell size of the check, metres.
    pub resolution: f64,
}

impl Default for Passability {
    fn default() -> Self {
        Passability {
            clearance: 0.35,
            width: 0.5,
            max_step: 0.3,
            resolution: 0.1,
        }
    }
}

/// How overhangs are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OverhangConfig {
    /// Overhangs per 100 m² of terrain (an opening pair counts once).
    pub density: f64,
    /// Range of the free height under an overhang, metres.
    pub clearance: (f64, f64),
    /// Range of slab thickness, metres.
    pub thickness: (f64, f64),
    /// Range of ceiling and opening-pair slab side lengths, metres.
    pub ceiling_size: (f64, f64),
    /// Range of beam lengths, metres.
    pub beam_length: (f64, f64),
    /// Range of beam widths, metres.
    pub beam_width: (f64, f64),
    /// Range of tilted plate side lengths, metres.
    pub plate_size: (f64, f64),
    /// Largest roll and pitch of a tilted plate, degrees.
    pub max_tilt_deg: f64,
    /// Range of the opening between the two slabs of a pair, metres.
    pub opening: (f64, f64),
    /// Smallest distance kept between two overhangs, metres.
    pub gap: f64,
    /// Candidates drawn per overhang before it is dropped.
    pub tries: u32,
    /// Frequencies of the kinds.
    pub kinds: KindWeights,
    /// Keep the terrain crossable for this robot; `None` to skip the check.
    pub passability: Option<Passability>,
}

impl Default for OverhangConfig {
    fn default() -> Self {
        OverhangConfig {
            density: 2.0,
            clearance: (0.3, 1.0),
            thickness: (0.05, 0.25),
            ceiling_size: (1.0, 4.0),
            beam_length: (1.5, 6.0),
            beam_width: (0.1, 0.4),
            plate_size: (1.0, 3.0),
            max_tilt_deg: 30.0,
            opening: (0.4, 0.9),
            gap: 0.05,
            tries: 30,
            kinds: KindWeights::default(),
            passability: Some(Passability::default()),
        }
    }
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

fn non_negative(field: &str, x: f64) -> Result<()> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(field, x, "a finite number of at least 0"))
    }
}

fn range(field: &str, r: (f64, f64), min_lo: f64) -> Result<()> {
    if r.0.is_finite() && r.1.is_finite() && r.0 >= min_lo && r.0 <= r.1 {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!("({}, {})", r.0, r.1),
            &format!("(low, high) with {min_lo} <= low <= high, both finite"),
        ))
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

    /// Checks every value's range, naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        let (w, h) = self.grid;
        if w == 0 || h == 0 || w.checked_mul(h).is_none_or(|n| n > MAX_CELLS) {
            return Err(Error::config(
                "grid",
                format!("{w}x{h}"),
                "at least 1x1 and at most 1,000,000 tiles (e.g. 1000x1000)",
            ));
        }
        positive("tile_size", self.tile_size)?;
        if self.tile_size > 1000.0 {
            return Err(Error::config("tile_size", self.tile_size, "at most 1000 m"));
        }
        if !self.ground_bottom.is_finite() {
            return Err(Error::config(
                "ground_bottom",
                self.ground_bottom,
                "a finite height in metres, below the lowest point of every tile",
            ));
        }
        positive("connectivity.spacing", self.connectivity.spacing)?;
        positive("connectivity.quantum", self.connectivity.quantum)?;
        if self.connectivity.tolerance > 1000 {
            return Err(Error::config(
                "connectivity.tolerance",
                self.connectivity.tolerance,
                "0 to 1000 quanta",
            ));
        }
        if !(self.wfc.budget_growth.is_finite() && self.wfc.budget_growth >= 1.0) {
            return Err(Error::config(
                "wfc.budget_growth",
                self.wfc.budget_growth,
                "a finite factor of at least 1",
            ));
        }
        if self.wfc.max_attempts == 0 || self.wfc.max_attempts > 1000 {
            return Err(Error::config(
                "wfc.max_attempts",
                self.wfc.max_attempts,
                "1 to 1000",
            ));
        }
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
            if !(b.is_finite() && b.abs() <= 1000.0) {
                return Err(Error::config(
                    "border",
                    b,
                    "a height in metres between -1000 and 1000",
                ));
            }
        }
        if let Some(r) = self.max_riser {
            non_negative("max_riser", r)?;
        }
        positive("sites.radius", self.sites.radius)?;
        if self.sites.radius > 100.0 {
            return Err(Error::config(
                "sites.radius",
                self.sites.radius,
                "at most 100 m",
            ));
        }
        non_negative("sites.flatness", self.sites.flatness)?;
        non_negative("sites.standing_clearance", self.sites.standing_clearance)?;
        if self.sites.count > 10_000 {
            return Err(Error::config("sites.count", self.sites.count, "0 to 10000"));
        }
        if let Some(o) = &self.overhangs {
            non_negative("overhangs.density", o.density)?;
            if o.density > 1000.0 {
                return Err(Error::config(
                    "overhangs.density",
                    o.density,
                    "at most 1000 per 100 m²",
                ));
            }
            if o.tries == 0 || o.tries > 10_000 {
                return Err(Error::config("overhangs.tries", o.tries, "1 to 10000"));
            }
            range("overhangs.clearance", o.clearance, 0.01)?;
            range("overhangs.thickness", o.thickness, 0.01)?;
            range("overhangs.ceiling_size", o.ceiling_size, 0.05)?;
            range("overhangs.beam_length", o.beam_length, 0.05)?;
            range("overhangs.beam_width", o.beam_width, 0.01)?;
            range("overhangs.plate_size", o.plate_size, 0.05)?;
            range("overhangs.opening", o.opening, 0.0)?;
            non_negative("overhangs.gap", o.gap)?;
            if !(o.max_tilt_deg.is_finite() && (0.0..=80.0).contains(&o.max_tilt_deg)) {
                return Err(Error::config(
                    "overhangs.max_tilt_deg",
                    o.max_tilt_deg,
                    "0 to 80 degrees",
                ));
            }
            let k = o.kinds;
            for (name, v) in [
                ("ceiling", k.ceiling),
                ("beam", k.beam),
                ("tilted_plate", k.tilted_plate),
                ("opening_pair", k.opening_pair),
            ] {
                non_negative(&format!("overhangs.kinds.{name}"), v)?;
            }
            if k.ceiling + k.beam + k.tilted_plate + k.opening_pair <= 0.0 && o.density > 0.0 {
                return Err(Error::config(
                    "overhangs.kinds",
                    "all 0",
                    "at least one kind with a weight above 0",
                ));
            }
            if let Some(p) = &o.passability {
                positive("overhangs.passability.clearance", p.clearance)?;
                positive("overhangs.passability.width", p.width)?;
                positive("overhangs.passability.max_step", p.max_step)?;
                positive("overhangs.passability.resolution", p.resolution)?;
                if p.resolution < 0.02 {
                    return Err(Error::config(
                        "overhangs.passability.resolution",
                        p.resolution,
                        "at least 0.02 m",
                    ));
                }
            }
        }
        Ok(())
    }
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
