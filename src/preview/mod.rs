//! Preview pictures: a top-down map of a terrain that shows at a glance where the confined
//! spaces are, and contact sheets of the tile families.
//!
//! [`render`] draws the ground as shaded relief (a terrain colour ramp over the floor height,
//! shaded by a hillshade lit from the north-west at 45°), tints every place with an
//! overhang above it by its clearance (red where it is lowest, through yellow, to cyan at
//! [`CLEARANCE_HIGH`] and above) with a dark outline around each covered region, and marks the
//! spawn area, spawn points (green discs) and goal points (magenta targets). A header names the
//! seed and size; a legend strip below the map holds a scale bar, the colour bars and a key to
//! the markers (the clearance bar only when the terrain has overhangs). North is up: image row
//! 0 is the largest y. Text uses a small built-in 5 × 7 bitmap font (all printable ASCII).
//!
//! [`tile_sheet`] draws every tile of one family as a numbered thumbnail with the same colours,
//! over the whole library's height range so that sheets of different families compare, with
//! an arrow pointing uphill on sloping tiles, the height scale, and the list of tile names; [`save_png`] and
//! [`save_tile_sheets`] write PNG files atomically. All output is deterministic: the same input
//! gives the same PNG bytes.
//!
//! This module owns the terrain colour scheme (height ramp, clearance tints, hillshade) that
//! both pictures share; `map` lays out and draws the terrain preview, `sheet` the tile sheets,
//! and `draw` holds the drawing kit (canvas primitives, bitmap font, colour ramps, PNG
//! encoding) that the evaluation's heatmap uses too.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::atomic::write_atomic;
use crate::error::Result;

pub(crate) mod draw;
mod map;
mod sheet;

pub use draw::write_png;
pub use map::render;
pub use sheet::{save_tile_sheets, tile_sheet};

use draw::{lerp, ramp, scaled, Colour};

/// Colour of margins, legends and the gaps of a tile sheet.
pub const BACKGROUND: Rgb<u8> = Rgb([246, 245, 240]);
/// Clearance drawn in the reddest colour (and anything lower), metres.
pub const CLEARANCE_LOW: f32 = 0.3;
/// Clearance drawn in the cyan colour (and anything higher), metres.
pub const CLEARANCE_HIGH: f32 = 1.0;
/// Edge of one tile thumbnail on a tile sheet, pixels.
pub const THUMB: u32 = 64;
/// Gap between (and around) tile thumbnails, pixels.
pub const GAP: u32 = 4;
/// Height of the header strip at the top of a tile sheet (title, height scale, key), pixels.
pub const LABEL_H: u32 = 64;
/// Height of the header line above the map, pixels (when the legend is drawn).
pub const HEADER_H: u32 = 26;
/// Height of the legend strip below the map, pixels (when the legend is drawn).
pub const LEGEND_H: u32 = 68;
/// Longest side of the map part of a preview, pixels; a larger `pixels_per_metre` is reduced.
pub const MAX_MAP_SIDE: u32 = 8192;
/// Shortest longer side of the map part of a preview, pixels: a smaller `pixels_per_metre`
/// (or a small terrain) is scaled up to it.
pub const MIN_MAP_SIDE: u32 = 640;
/// Largest margin, pixels.
pub const MAX_MARGIN: u32 = 256;

/// Vertical exaggeration of the hillshade.
const RELIEF_EXAGGERATION: f32 = 1.5;

/// How a preview is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewOptions {
    /// Pixels per metre of terrain (a non-finite or non-positive value means the default, 20;
    /// the map is at least [`MIN_MAP_SIDE`] and at most [`MAX_MAP_SIDE`] pixels on its longer
    /// side, so small terrains are scaled up).
    pub pixels_per_metre: f32,
    /// Blank border around everything, pixels (at most [`MAX_MARGIN`]).
    pub margin: u32,
    /// Draw the header line and the legend strip (scale bar, colour bars, marker key).
    pub legend: bool,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions {
            pixels_per_metre: 20.0,
            margin: 8,
            legend: true,
        }
    }
}

/// Ground colour at relative height `t` ∈ [0, 1]: muted slate (pits) → sage → sand → clay →
/// pale stone, unsaturated so that the clearance tints stand out.
fn height_colour(t: f32) -> Colour {
    const STOPS: [(f32, Colour); 6] = [
        (0.0, [58.0, 72.0, 110.0]),
        (0.22, [78.0, 124.0, 128.0]),
        (0.42, [124.0, 160.0, 112.0]),
        (0.62, [196.0, 190.0, 138.0]),
        (0.82, [176.0, 132.0, 98.0]),
        (1.0, [238.0, 232.0, 224.0]),
    ];
    ramp(&STOPS, t)
}

/// Tint for an overhang `clearance` metres above the floor: red → orange → yellow → cyan.
fn clearance_colour(clearance: f32) -> Colour {
    const STOPS: [(f32, Colour); 4] = [
        (0.0, [224.0, 26.0, 28.0]),
        (0.35, [255.0, 136.0, 0.0]),
        (0.65, [255.0, 228.0, 40.0]),
        (1.0, [30.0, 214.0, 240.0]),
    ];
    ramp(
        &STOPS,
        (clearance - CLEARANCE_LOW) / (CLEARANCE_HIGH - CLEARANCE_LOW),
    )
}

/// Illumination of a surface with gradient `(dz/dx, dz/dy)` lit from the north-west at 45°
/// elevation, relative to level ground: 1 on level ground, up to √2 facing the light, 0 facing
/// away from it. Slopes steeper than 45° (after the vertical exaggeration) are shaded as 45°,
/// so that the near-vertical faces of steps light up or darken fully instead of catching as
/// little light as level ground.
fn hillshade(dzdx: f32, dzdy: f32) -> f32 {
    // unit vector toward the light: azimuth north-west (−x, +y), elevation 45°
    const L: [f32; 3] = [-0.5, 0.5, std::f32::consts::FRAC_1_SQRT_2];
    let (mut gx, mut gy) = (dzdx * RELIEF_EXAGGERATION, dzdy * RELIEF_EXAGGERATION);
    let steep = (gx * gx + gy * gy).sqrt();
    if steep > 1.0 {
        (gx, gy) = (gx / steep, gy / steep);
    }
    let d = (-gx * L[0] - gy * L[1] + L[2]) / (gx * gx + gy * gy + 1.0).sqrt();
    let f = d / L[2];
    if f.is_finite() {
        f.clamp(0.0, std::f32::consts::SQRT_2)
    } else {
        1.0
    }
}

/// Applies illumination `f` (see [`hillshade`]) to `c`: slopes facing away are darkened (to
/// 30 % at worst), slopes facing the light are blended toward white, so that step edges read
/// on either side and on dark or light ground.
fn shade(c: Colour, f: f32) -> Colour {
    if f < 1.0 {
        scaled(c, 0.3 + 0.7 * f)
    } else {
        lerp(c, [255.0; 3], (1.4 * (f - 1.0)).min(0.6))
    }
}

/// The height interval the ramp spans: `(lo, hi)` widened to at least 1 mm.
fn ramp_range(lo: f32, hi: f32) -> (f32, f32) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo < 1e-3 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// Shaded-relief colour of a surface at height `h` with gradient `(dzdx, dzdy)`.
fn relief(h: f32, dzdx: f32, dzdy: f32, (lo, hi): (f32, f32)) -> Colour {
    shade(height_colour((h - lo) / (hi - lo)), hillshade(dzdx, dzdy))
}

/// Writes `image` as a PNG file (atomically: a failed write leaves no partial file).
pub fn save_png(path: impl AsRef<Path>, image: &RgbImage) -> Result<()> {
    write_atomic(path, |w| write_png(w, image))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hillshade_lights_slopes_facing_north_west() {
        assert_eq!(hillshade(0.0, 0.0), 1.0);
        // z = x faces west, z = −y faces north: both toward the light
        assert!(hillshade(1.0, 0.0) > 1.1 && hillshade(0.0, -1.0) > 1.1);
        assert!(hillshade(-1.0, 0.0) < 0.9 && hillshade(0.0, 1.0) < 0.9);
        assert!(hillshade(f32::NAN, 0.0).is_finite());
    }
}
