//! Difficulty levels: a config graded from easy (level 0) to the full ranges (top level), as
//! the curriculum rows of Isaac Lab's and legged_gym's terrain generators.
//!
//! Difficulty `d = level / (levels − 1)` (1 when there is one level) scales, linearly:
//! - the largest height jump allowed inside a tile ([`Config::max_riser`]), from
//!   [`EASY_RISER`] at `d = 0` to the config's own limit (or the library's largest riser);
//! - the overhang clearance range `(lo, hi)`, whose low end rises to `hi` at `d = 0` (high,
//!   easy overhangs) and is `lo` at `d = 1`;
//! - the opening between the slabs of a pair, the same way (wide at `d = 0`);
//! - the largest tilt of tilted plates, from 0° to the configured maximum.
//!
//! At the top level the config is returned unchanged.

use crate::config::Config;
use crate::tiles::TileLibrary;

/// Largest riser at level 0, metres (flat ground, gentle ramps, low steps).
pub const EASY_RISER: f64 = 0.05;

/// Difficulty in `[0, 1]` of `level` out of `levels`.
pub fn difficulty(level: usize, levels: usize) -> f64 {
    if levels <= 1 {
        1.0
    } else {
        level.min(levels - 1) as f64 / (levels - 1) as f64
    }
}

/// `config` graded to `level` of `levels` for tiles from `library`.
///
/// ```
/// use terraingen::{levels::graded, Config, TileLibrary};
/// let lib = TileLibrary::default();
/// let base = Config::default();
/// let easy = graded(&base, &lib, 0, 5);
/// assert_eq!(easy.max_riser, Some(terraingen::levels::EASY_RISER));
/// assert_eq!(easy.overhangs.unwrap().clearance, (1.0, 1.0));
/// assert_eq!(graded(&base, &lib, 4, 5), base);
/// ```
pub fn graded(config: &Config, library: &TileLibrary, level: usize, levels: usize) -> Config {
    let d = difficulty(level, levels);
    if d >= 1.0 {
        return config.clone();
    }
    // rounded to 0.1 mm so configs print short
    let lerp = |a: f64, b: f64| ((a + (b - a) * d) * 1e4).round() / 1e4;
    let mut c = config.clone();
    let full = config
        .max_riser
        .unwrap_or_else(|| library.risers().iter().copied().fold(0.0, f64::max));
    c.max_riser = Some(lerp(EASY_RISER.min(full), full));
    if let Some(o) = &mut c.overhangs {
        o.clearance.0 = lerp(o.clearance.1, o.clearance.0);
        o.opening.0 = lerp(o.opening.1, o.opening.0);
        o.max_tilt_deg = lerp(0.0, o.max_tilt_deg);
    }
    c
}
