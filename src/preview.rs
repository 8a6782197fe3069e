//! Preview pictures: a top-down map of a terrain that shows at a glance where the confined
//! spaces are, and contact sheets of the tile families.
//!
//! [`render`] draws the ground as shaded relief (a terrain colour ramp over the floor height,
//! shaded by a hillshade lit from the north-west at 45°), tints every place with an
//! overhang above it by its clearance (red where it is lowest, through yellow, to cyan at
//! [`CLEARANCE_HIGH`] and above) with a dark outline around each covered region, and marks the
//! spawn area, spawn points (green discs) and goal points (magenta targets). A header names the
//! seed and size; a legend strip below the map holds a scale bar, the colour bars and a key to
//! the markers. North is up: image row 0 is the largest y. Text uses a small built-in 5 × 7
//! bitmap font (digits, lower-case letters, a few signs).
//!
//! [`tile_sheet`] draws every tile of one family as a thumbnail with the same colours, over the
//! whole library's height range so that sheets of different families compare; [`save_png`] and
//! [`save_tile_sheets`] write PNG files atomically. All output is deterministic: the same input
//! gives the same PNG bytes.

use std::path::{Path, PathBuf};

use glam::Vec2;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, Rgb, RgbImage};
use rayon::prelude::*;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::export::write_atomic;
use crate::maps::{vertical_extent, ElevationMap, GridMap};
use crate::sites::Sites;
use crate::solid::{Shape, Tag};
use crate::terrain::Terrain;
use crate::tiles::{TileLibrary, TileShape};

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
/// Height of the label strip at the top of a tile sheet, pixels.
pub const LABEL_H: u32 = 26;
/// Height of the header line above the map, pixels (when the legend is drawn).
pub const HEADER_H: u32 = 26;
/// Height of the legend strip below the map, pixels (when the legend is drawn).
pub const LEGEND_H: u32 = 68;
/// Longest side of the map part of a preview, pixels; a larger `pixels_per_metre` is reduced.
pub const MAX_MAP_SIDE: u32 = 8192;
/// Largest margin, pixels.
pub const MAX_MARGIN: u32 = 256;

/// Text colour.
pub(crate) const INK: [f32; 3] = [34.0, 34.0, 38.0];
/// Opacity of the clearance tint over the ground.
const OVERHANG_ALPHA: f32 = 0.6;
/// Vertical exaggeration of the hillshade.
const RELIEF_EXAGGERATION: f32 = 1.5;
/// Scale of the legend and header text (a 5 × 7 glyph becomes 10 × 14 pixels).
const TEXT_SCALE: u32 = 2;
/// Length of a legend colour bar, pixels.
const BAR_W: u32 = 180;
/// Thickness of a legend colour bar, pixels.
const BAR_H: u32 = 12;
/// Space between legend items, pixels.
const LEGEND_GAP: u32 = 28;
/// Spawn points: fill and outline.
const SPAWN: [f32; 3] = [46.0, 196.0, 74.0];
const SPAWN_DARK: [f32; 3] = [14.0, 56.0, 24.0];
/// Goal points: ring and cross, and the halo around them.
const GOAL: [f32; 3] = [226.0, 18.0, 110.0];
const HALO: [f32; 3] = [255.0, 255.0, 255.0];

/// How a preview is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewOptions {
    /// Pixels per metre of terrain (a non-finite or non-positive value means the default, 20;
    /// the map is at most [`MAX_MAP_SIDE`] pixels on its longer side).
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

// ---------------------------------------------------------------------------------------------
// Colours

pub(crate) type Colour = [f32; 3];

/// A colour ramp over t ∈ [0, 1].
type RampFn<'a> = &'a dyn Fn(f32) -> Colour;

pub(crate) fn lerp(a: Colour, b: Colour, s: f32) -> Colour {
    [
        a[0] + (b[0] - a[0]) * s,
        a[1] + (b[1] - a[1]) * s,
        a[2] + (b[2] - a[2]) * s,
    ]
}

fn scaled(c: Colour, f: f32) -> Colour {
    [c[0] * f, c[1] * f, c[2] * f]
}

fn to_rgb(c: Colour) -> [u8; 3] {
    // `as u8` saturates (and maps NaN to 0), so no value can panic here; + 0.5 rounds
    [(c[0] + 0.5) as u8, (c[1] + 0.5) as u8, (c[2] + 0.5) as u8]
}

/// Piecewise-linear colour ramp through `stops` (positions ascending in [0, 1]).
pub(crate) fn ramp(stops: &[(f32, Colour)], t: f32) -> Colour {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            return lerp(c0, c1, ((t - t0) / (t1 - t0)).clamp(0.0, 1.0));
        }
    }
    stops[stops.len() - 1].1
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

// ---------------------------------------------------------------------------------------------
// Drawing primitives (all clipped to the image)

fn put(img: &mut RgbImage, x: i64, y: i64, c: Colour) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, Rgb(to_rgb(c)));
    }
}

pub(crate) fn fill_rect(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, c: Colour) {
    let (x0, y0) = (x.max(0), y.max(0));
    let (x1, y1) = (
        (x + w).min(img.width() as i64),
        (y + h).min(img.height() as i64),
    );
    let px = Rgb(to_rgb(c));
    for yy in y0..y1 {
        for xx in x0..x1 {
            img.put_pixel(xx as u32, yy as u32, px);
        }
    }
}

/// Outline of the rectangle `[x, x + w) × [y, y + h)`, `t` pixels thick, drawn inside it.
pub(crate) fn frame(img: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, t: i64, c: Colour) {
    fill_rect(img, x, y, w, t, c);
    fill_rect(img, x, y + h - t, w, t, c);
    fill_rect(img, x, y, t, h, c);
    fill_rect(img, x + w - t, y, t, h, c);
}

/// Pixels whose centre lies within `r_out` of the centre of pixel `(cx, cy)` but not within
/// `r_in`.
fn ring(img: &mut RgbImage, cx: i64, cy: i64, r_in: f32, r_out: f32, c: Colour) {
    let r = r_out.ceil() as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            let d = ((dx * dx + dy * dy) as f32).sqrt();
            if d <= r_out && d > r_in {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

/// A spawn marker: a green disc of radius `r` with a dark rim, centred on pixel `(cx, cy)`.
fn spawn_marker(img: &mut RgbImage, cx: i64, cy: i64, r: f32) {
    ring(img, cx, cy, -1.0, r + 0.4, SPAWN_DARK);
    ring(img, cx, cy, -1.0, r - 1.1, SPAWN);
}

/// A goal marker of outer radius `r`: a magenta ring with a cross through its centre, edged in
/// white, centred on pixel `(cx, cy)`.
fn goal_marker(img: &mut RgbImage, cx: i64, cy: i64, r: f32) {
    let arm = (r - 1.0).round() as i64;
    ring(img, cx, cy, r - 3.6, r + 1.4, HALO);
    fill_rect(img, cx - arm, cy - 2, 2 * arm + 1, 5, HALO);
    fill_rect(img, cx - 2, cy - arm, 5, 2 * arm + 1, HALO);
    ring(img, cx, cy, r - 2.6, r + 0.4, GOAL);
    fill_rect(img, cx - arm, cy - 1, 2 * arm + 1, 3, GOAL);
    fill_rect(img, cx - 1, cy - arm, 3, 2 * arm + 1, GOAL);
}

// ---------------------------------------------------------------------------------------------
// Text: a 5 × 7 bitmap font

/// The glyph of `c`: 5 columns, 7 rows above the baseline and 2 for descenders, one byte per
/// row (bit 4 = leftmost column). Upper case is drawn as lower case; characters without a
/// glyph are drawn as `?`.
fn glyph(c: char) -> [u8; 9] {
    match c.to_ascii_lowercase() {
        ' ' => [0; 9],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E, 0x00, 0x00],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E, 0x00, 0x00],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02, 0x00, 0x00],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E, 0x00, 0x00],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E, 0x00, 0x00],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0x00, 0x00],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E, 0x00, 0x00],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C, 0x00, 0x00],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x00, 0x00],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00, 0x00, 0x00],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F, 0x00, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0x00, 0x00],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0x00, 0x00],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00, 0x00],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02, 0x00, 0x00],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08, 0x00, 0x00],
        'a' => [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F, 0x00, 0x00],
        'b' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E, 0x00, 0x00],
        'c' => [0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E, 0x00, 0x00],
        'd' => [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F, 0x00, 0x00],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E, 0x00, 0x00],
        'f' => [0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08, 0x00, 0x00],
        'g' => [0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E],
        'h' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00],
        'i' => [0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        'j' => [0x02, 0x00, 0x06, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'k' => [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0x00, 0x00],
        'l' => [0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00],
        'm' => [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11, 0x00, 0x00],
        'n' => [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00],
        'o' => [0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E, 0x00, 0x00],
        'p' => [0x00, 0x00, 0x1E, 0x11, 0x11, 0x11, 0x1E, 0x10, 0x10],
        'q' => [0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x01],
        'r' => [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10, 0x00, 0x00],
        's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E, 0x00, 0x00],
        't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06, 0x00, 0x00],
        'u' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D, 0x00, 0x00],
        'v' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04, 0x00, 0x00],
        'w' => [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A, 0x00, 0x00],
        'x' => [0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x00, 0x00],
        'y' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E],
        'z' => [0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04, 0x00, 0x00],
    }
}

/// Width of `s` drawn at `scale`, pixels (glyphs 5 wide with 1 column between them).
pub(crate) fn text_width(s: &str, scale: u32) -> u32 {
    let n = s.chars().count() as u32;
    (n * 6 * scale).saturating_sub(scale)
}

/// Draws `s` with its top-left corner at `(x, y)`; glyphs are 7 · `scale` pixels tall above
/// the baseline, descenders reach 2 · `scale` below it.
pub(crate) fn draw_text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: u32, c: Colour) {
    let sc = scale as i64;
    for (k, ch) in s.chars().enumerate() {
        let gx = x + k as i64 * 6 * sc;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    fill_rect(img, gx + col * sc, y + row as i64 * sc, sc, sc, c);
                }
            }
        }
    }
}

/// A length or height for a label: at most two decimals, trailing zeros dropped.
fn fmt_num(x: f32) -> String {
    let s = format!("{x:.2}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

// ---------------------------------------------------------------------------------------------
// The terrain preview

/// Where everything goes in a preview.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    /// Terrain extent, metres.
    extent: Vec2,
    /// Pixels per metre along x and y (the map's size divided by the extent).
    scale: Vec2,
    /// Map's top-left pixel.
    map_x: u32,
    map_y: u32,
    /// Map size, pixels.
    map_w: u32,
    map_h: u32,
    /// Whole image, pixels.
    width: u32,
    height: u32,
    margin: u32,
    legend: bool,
    /// Scale bar length, metres and pixels.
    bar_m: f32,
    bar_px: u32,
    /// Height range of the colour ramp, metres.
    range: (f32, f32),
    header: String,
}

/// The longest "round" length (1, 2 or 5 × 10^k metres) not above `target`.
fn nice_length(target: f32) -> f32 {
    if !(target.is_finite() && target > 0.0) {
        return 1.0;
    }
    let base = 10f32.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * base)
        .find(|&l| l <= target * 1.0001)
        .unwrap_or(base)
}

/// The marker key in the legend: its rows' labels.
const KEY_LABELS: [&str; 3] = ["spawn", "goal", "spawn area"];

/// Titles of the two colour bars.
const LEGEND_TITLES: [&str; 2] = ["height (m)", "clearance (m)"];

impl Layout {
    fn new(terrain: &Terrain, maps: &ElevationMap, options: &PreviewOptions) -> Layout {
        let ext = terrain.extent();
        let extent = Vec2::new(
            if ext.x.is_finite() && ext.x > 0.0 {
                ext.x
            } else {
                1.0
            },
            if ext.y.is_finite() && ext.y > 0.0 {
                ext.y
            } else {
                1.0
            },
        );
        let mut ppm = options.pixels_per_metre;
        if !(ppm.is_finite() && ppm > 0.0) {
            ppm = PreviewOptions::default().pixels_per_metre;
        }
        ppm = ppm.min(MAX_MAP_SIDE as f32 / extent.max_element());
        let side = |len: f32| ((len * ppm).round() as u32).clamp(1, MAX_MAP_SIDE);
        let (map_w, map_h) = (side(extent.x), side(extent.y));
        let scale = Vec2::new(map_w as f32 / extent.x, map_h as f32 / extent.y);
        let bar_m = nice_length(extent.x / 4.0);
        let bar_px = ((bar_m * scale.x).round() as u32).max(1);
        let (lo, hi) = maps.floor.finite_range().unwrap_or((0.0, 1.0));
        let range = ramp_range(lo, hi);
        let plural = |n: usize| if n == 1 { "" } else { "s" };
        let (tiles, overhangs) = (
            terrain.grid.width.saturating_mul(terrain.grid.height),
            terrain.overhangs.len(),
        );
        let header = format!(
            "seed {}   {} x {} m   {} x {} tile{}   {} overhang{}",
            terrain.seed,
            fmt_num(extent.x),
            fmt_num(extent.y),
            terrain.grid.width,
            terrain.grid.height,
            plural(tiles),
            overhangs,
            plural(overhangs)
        );
        let margin = options.margin.min(MAX_MARGIN);
        let mut content_w = map_w;
        if options.legend {
            content_w = content_w
                .max(legend_width(bar_m, bar_px))
                .max(text_width(&header, TEXT_SCALE));
        }
        let header_h = if options.legend { HEADER_H } else { 0 };
        let legend_h = if options.legend { LEGEND_H } else { 0 };
        Layout {
            extent,
            scale,
            map_x: margin + (content_w - map_w) / 2,
            map_y: margin + header_h,
            map_w,
            map_h,
            width: content_w + 2 * margin,
            height: map_h + header_h + legend_h + 2 * margin,
            margin,
            legend: options.legend,
            bar_m,
            bar_px,
            range,
            header,
        }
    }

    /// The image pixel holding world point `p` (possibly outside the map).
    fn pixel(&self, p: Vec2) -> (i64, i64) {
        (
            self.map_x as i64 + (p.x * self.scale.x).floor() as i64,
            self.map_y as i64 + ((self.extent.y - p.y) * self.scale.y).floor() as i64,
        )
    }

    /// Image column where world x = `x` starts (the boundary between two pixel columns).
    fn edge_x(&self, x: f32) -> i64 {
        self.map_x as i64 + (x * self.scale.x).round() as i64
    }

    /// Image row where world y = `y` starts.
    fn edge_y(&self, y: f32) -> i64 {
        self.map_y as i64 + ((self.extent.y - y) * self.scale.y).round() as i64
    }
}

/// Width of the scale bar's legend item.
fn scale_item_width(bar_m: f32, bar_px: u32) -> u32 {
    bar_px.max(text_width(&format!("{} m", fmt_num(bar_m)), TEXT_SCALE))
}

/// Width of the marker key.
fn key_width() -> u32 {
    let text = KEY_LABELS
        .iter()
        .map(|s| text_width(s, TEXT_SCALE))
        .max()
        .unwrap_or(0);
    26 + text
}

fn legend_width(bar_m: f32, bar_px: u32) -> u32 {
    let bars = LEGEND_TITLES
        .iter()
        .map(|t| BAR_W.max(text_width(t, TEXT_SCALE)))
        .sum::<u32>();
    scale_item_width(bar_m, bar_px) + bars + key_width() + 3 * LEGEND_GAP
}

/// Index of the cell of `map` nearest to world coordinate `v` along one axis.
fn cell_of(v: f32, origin: f32, resolution: f32, n: usize) -> usize {
    let q = ((v - origin) / resolution).floor();
    if q.is_finite() && q > 0.0 {
        (q as usize).min(n - 1)
    } else {
        0
    }
}

/// Whether `floor` and `ceiling` are usable rasters of the same shape.
fn maps_usable(floor: &GridMap, ceiling: &GridMap) -> bool {
    let n = floor.nx.checked_mul(floor.ny);
    floor.nx > 0
        && floor.ny > 0
        && floor.resolution.is_finite()
        && floor.resolution > 0.0
        && floor.origin.is_finite()
        && (ceiling.nx, ceiling.ny) == (floor.nx, floor.ny)
        && n.is_some_and(|n| floor.data.len() >= n && ceiling.data.len() >= n)
}

/// Floor gradient `(dz/dx, dz/dy)` at cell `(ix, iy)` by central differences (one-sided at
/// the raster's border).
fn floor_gradient(floor: &GridMap, ix: usize, iy: usize) -> (f32, f32) {
    let (x0, x1) = (ix.saturating_sub(1), (ix + 1).min(floor.nx - 1));
    let (y0, y1) = (iy.saturating_sub(1), (iy + 1).min(floor.ny - 1));
    let r = floor.resolution;
    let dzdx = if x1 > x0 {
        (floor.get(x1, iy) - floor.get(x0, iy)) / ((x1 - x0) as f32 * r)
    } else {
        0.0
    };
    let dzdy = if y1 > y0 {
        (floor.get(ix, y1) - floor.get(ix, y0)) / ((y1 - y0) as f32 * r)
    } else {
        0.0
    };
    (dzdx, dzdy)
}

/// Entries of the height colour look-up table.
const LUT_SIZE: usize = 1024;

/// No overhang identified at a pixel.
const NO_ID: u32 = u32::MAX;

/// One overhang solid prepared for many vertical-line queries.
struct Probe<'a> {
    /// Index in `terrain.solids`.
    id: u32,
    shape: &'a Shape,
    /// Map pixel columns and rows its footprint may cover.
    xs: std::ops::Range<usize>,
    ys: std::ops::Range<usize>,
}

impl Probe<'_> {
    /// Bottom of the solid on the vertical line through `p`, if the line enters it.
    fn bottom(&self, p: Vec2) -> Option<f32> {
        vertical_extent(self.shape, p).map(|(lo, _)| lo)
    }
}

/// Per map pixel, the index in `terrain.solids` of the overhang whose bottom is the ceiling of
/// the pixel's cell ([`NO_ID`] where open, or where no solid of `terrain` matches `maps`).
fn overhang_ids(
    lay: &Layout,
    terrain: &Terrain,
    maps: &ElevationMap,
    cols: &[usize],
    rows: &[usize],
    clear: &[f32],
) -> Vec<u32> {
    let (w, h) = (cols.len(), rows.len());
    let (floor, ceiling) = (&maps.floor, &maps.ceiling);
    // a pixel's cell centre may lie up to one cell away from the pixel
    let pad = (floor.resolution * lay.scale.max_element()).ceil() as i64 + 1;
    let span = |a: f32, b: f32, n: usize| {
        let lo = (a.floor() as i64).saturating_sub(pad).clamp(0, n as i64) as usize;
        let hi = (b.ceil() as i64).saturating_add(pad).clamp(0, n as i64) as usize;
        lo..hi
    };
    let probes: Vec<Probe> = terrain
        .solids
        .iter()
        .enumerate()
        .filter(|(_, s)| s.tag == Tag::Overhang)
        .map(|(k, s)| {
            let b = s.shape.aabb();
            Probe {
                id: k as u32,
                shape: &s.shape,
                xs: span(b.min.x * lay.scale.x, b.max.x * lay.scale.x, w),
                ys: span(
                    (lay.extent.y - b.max.y) * lay.scale.y,
                    (lay.extent.y - b.min.y) * lay.scale.y,
                    h,
                ),
            }
        })
        .collect();
    let ext = terrain.extent();
    let mut ids = vec![NO_ID; w * h];
    ids.par_chunks_mut(w).enumerate().for_each(|(py, line)| {
        let iy = rows[py];
        for probe in probes.iter().filter(|p| p.ys.contains(&py)) {
            for px in probe.xs.clone() {
                if !clear[py * w + px].is_finite() {
                    continue;
                }
                let ix = cols[px];
                // the point ElevationMap::new sampled for this cell
                let p = floor.cell_center(ix, iy).min(ext);
                if probe
                    .bottom(p)
                    .is_some_and(|lo| (lo - ceiling.get(ix, iy)).abs() <= 1e-4)
                {
                    line[px] = probe.id;
                }
            }
        }
    });
    ids
}

/// Draws the map into `img` (leaving it blank if the rasters of `maps` are unusable).
fn draw_map(img: &mut RgbImage, lay: &Layout, terrain: &Terrain, maps: &ElevationMap) {
    let (floor, ceiling) = (&maps.floor, &maps.ceiling);
    if !maps_usable(floor, ceiling) {
        return;
    }
    let (w, h) = (lay.map_w as usize, lay.map_h as usize);
    let cols: Vec<usize> = (0..w)
        .map(|px| {
            let x = (px as f32 + 0.5) / lay.scale.x;
            cell_of(x, floor.origin.x, floor.resolution, floor.nx)
        })
        .collect();
    let rows: Vec<usize> = (0..h)
        .map(|py| {
            let y = lay.extent.y - (py as f32 + 0.5) / lay.scale.y;
            cell_of(y, floor.origin.y, floor.resolution, floor.ny)
        })
        .collect();
    // clearance per pixel, +∞ where nothing hangs above
    let mut clear = vec![f32::INFINITY; w * h];
    clear
        .par_chunks_mut(w)
        .zip(rows.par_iter())
        .for_each(|(out, &iy)| {
            let (f, c) = (&floor.data[iy * floor.nx..], &ceiling.data[iy * floor.nx..]);
            for (o, &ix) in out.iter_mut().zip(&cols) {
                *o = c[ix] - f[ix];
            }
        });
    let (lo, hi) = lay.range;
    let lut: Vec<Colour> = (0..LUT_SIZE)
        .map(|k| height_colour(k as f32 / (LUT_SIZE - 1) as f32))
        .collect();
    let lut_scale = (LUT_SIZE - 1) as f32 / (hi - lo);
    let ids = overhang_ids(lay, terrain, maps, &cols, &rows, &clear);
    // an overhang pixel is on an outline if a 4-neighbour is open or under another overhang
    let other = |q: usize, x: usize, y: usize| {
        let r = y * w + x;
        !clear[r].is_finite() || ids[r] != ids[q]
    };
    let stride = lay.width as usize * 3;
    let x0 = lay.map_x as usize * 3;
    img.par_chunks_mut(stride)
        .skip(lay.map_y as usize)
        .take(h)
        .enumerate()
        .for_each(|(py, line)| {
            let iy = rows[py];
            let out = &mut line[x0..x0 + 3 * w];
            for (px, (o, &ix)) in out.chunks_exact_mut(3).zip(&cols).enumerate() {
                let f = floor.get(ix, iy);
                let (gx, gy) = floor_gradient(floor, ix, iy);
                let t = ((f - lo) * lut_scale).clamp(0.0, (LUT_SIZE - 1) as f32);
                // NaN casts to 0
                let mut col = shade(lut[(t + 0.5) as usize], hillshade(gx, gy));
                let c = clear[py * w + px];
                if c.is_finite() {
                    let tint = clearance_colour(c);
                    let q = py * w + px;
                    let edge = px == 0
                        || py == 0
                        || px + 1 == w
                        || py + 1 == h
                        || other(q, px - 1, py)
                        || other(q, px + 1, py)
                        || other(q, px, py - 1)
                        || other(q, px, py + 1);
                    col = if edge {
                        scaled(tint, 0.45)
                    } else {
                        lerp(col, tint, OVERHANG_ALPHA)
                    };
                }
                o.copy_from_slice(&to_rgb(col));
            }
        });
}

/// Renders a top-down picture of `terrain` (north up): shaded relief of the floor of `maps`,
/// overhangs tinted by their clearance, the spawn area, the points of `sites`, and (with
/// `options.legend`) a header line and a legend strip with a scale bar and colour bars.
///
/// The map is `extent × pixels_per_metre` pixels (rounded), sampled at pixel centres from the
/// nearest cell of `maps`, with `margin` pixels around it. With the legend the image is
/// [`HEADER_H`] + [`LEGEND_H`] pixels taller, and wider if the legend needs it (the map is then
/// centred). Maps whose floor
/// and ceiling rasters do not match leave the map blank.
pub fn render(
    terrain: &Terrain,
    maps: &ElevationMap,
    sites: &Sites,
    options: &PreviewOptions,
) -> RgbImage {
    let lay = Layout::new(terrain, maps, options);
    let mut img = RgbImage::from_pixel(lay.width, lay.height, BACKGROUND);
    draw_map(&mut img, &lay, terrain, maps);
    if lay.margin > 0 {
        let (x, y) = (lay.map_x as i64 - 1, lay.map_y as i64 - 1);
        frame(
            &mut img,
            x,
            y,
            lay.map_w as i64 + 2,
            lay.map_h as i64 + 2,
            1,
            INK,
        );
    }
    draw_spawn_area(&mut img, &lay, terrain.spawn);
    let r = marker_radius(&lay);
    for p in &sites.spawns {
        if p.is_finite() {
            let (x, y) = lay.pixel(p.truncate());
            spawn_marker(&mut img, x, y, r);
        }
    }
    for p in &sites.goals {
        if p.is_finite() {
            let (x, y) = lay.pixel(p.truncate());
            goal_marker(&mut img, x, y, r + 3.0);
        }
    }
    if lay.legend {
        draw_text(
            &mut img,
            lay.margin as i64,
            lay.margin as i64 + 2,
            &lay.header,
            TEXT_SCALE,
            INK,
        );
        draw_legend(&mut img, &lay);
    }
    img
}

/// Marker radius, pixels: 0.3 m, but at least 5 and at most 24 pixels.
fn marker_radius(lay: &Layout) -> f32 {
    (0.3 * lay.scale.x).clamp(5.0, 24.0)
}

/// The spawn area's outline: 2 green pixels inside its boundary, 1 dark pixel on each side.
fn draw_spawn_area(img: &mut RgbImage, lay: &Layout, spawn: [Vec2; 2]) {
    let [a, b] = spawn;
    if !(a.is_finite() && b.is_finite()) {
        return;
    }
    let (lo, hi) = (a.min(b), a.max(b));
    let (x0, x1) = (lay.edge_x(lo.x), lay.edge_x(hi.x));
    let (y0, y1) = (lay.edge_y(hi.y), lay.edge_y(lo.y));
    let (w, h) = ((x1 - x0).max(4), (y1 - y0).max(4));
    frame(img, x0 - 1, y0 - 1, w + 2, h + 2, 1, SPAWN_DARK);
    frame(img, x0, y0, w, h, 2, SPAWN);
    frame(img, x0 + 2, y0 + 2, w - 4, h - 4, 1, SPAWN_DARK);
}

/// A horizontal colour bar with a dark frame, coloured by `colour(t)` for t ∈ [0, 1].
fn colour_bar(img: &mut RgbImage, x: i64, y: i64, colour: impl Fn(f32) -> Colour) {
    for k in 0..BAR_W as i64 {
        let t = (k as f32 + 0.5) / BAR_W as f32;
        fill_rect(img, x + k, y, 1, BAR_H as i64, colour(t));
    }
    frame(
        img,
        x - 1,
        y - 1,
        BAR_W as i64 + 2,
        BAR_H as i64 + 2,
        1,
        INK,
    );
}

/// The legend strip below the map: scale bar, height bar, clearance bar, marker key.
fn draw_legend(img: &mut RgbImage, lay: &Layout) {
    let s = TEXT_SCALE;
    let y0 = (lay.map_y + lay.map_h) as i64;
    let (title_y, bar_y, label_y) = (y0 + 10, y0 + 30, y0 + 46);
    let mut x = lay.margin as i64;

    // scale bar: two halves, dark and white, with the length above
    let label = format!("{} m", fmt_num(lay.bar_m));
    let item = scale_item_width(lay.bar_m, lay.bar_px) as i64;
    let bar = lay.bar_px as i64;
    draw_text(
        img,
        x + (bar - text_width(&label, s) as i64).max(0) / 2,
        title_y,
        &label,
        s,
        INK,
    );
    fill_rect(img, x, bar_y + 2, bar, 8, [255.0; 3]);
    fill_rect(img, x, bar_y + 2, bar / 2, 8, INK);
    frame(img, x, bar_y + 2, bar, 8, 1, INK);
    fill_rect(img, x, bar_y - 2, 1, 16, INK);
    fill_rect(img, x + bar - 1, bar_y - 2, 1, 16, INK);
    x += item + LEGEND_GAP as i64;

    // height and clearance colour bars with their end values
    let [ht, ct] = LEGEND_TITLES;
    let (lo, hi) = lay.range;
    let bars: [(&str, String, String, RampFn); 2] = [
        (ht, fmt_num(lo), fmt_num(hi), &height_colour),
        (
            ct,
            fmt_num(CLEARANCE_LOW),
            format!("{}+", fmt_num(CLEARANCE_HIGH)),
            &|t| clearance_colour(CLEARANCE_LOW + t * (CLEARANCE_HIGH - CLEARANCE_LOW)),
        ),
    ];
    for (title, left, right, colour) in bars {
        draw_text(img, x, title_y, title, s, INK);
        colour_bar(img, x, bar_y, colour);
        draw_text(img, x, label_y, &left, s, INK);
        let rx = x + BAR_W as i64 - text_width(&right, s) as i64;
        draw_text(img, rx, label_y, &right, s, INK);
        x += BAR_W.max(text_width(title, s)) as i64 + LEGEND_GAP as i64;
    }

    // marker key
    let rows = [y0 + 14, y0 + 35, y0 + 56];
    spawn_marker(img, x + 9, rows[0], 6.0);
    goal_marker(img, x + 9, rows[1], 9.0);
    frame(img, x + 1, rows[2] - 7, 17, 15, 1, SPAWN_DARK);
    frame(img, x + 2, rows[2] - 6, 15, 13, 2, SPAWN);
    frame(img, x + 4, rows[2] - 4, 11, 9, 1, SPAWN_DARK);
    for (label, cy) in KEY_LABELS.iter().zip(rows) {
        draw_text(img, x + 26, cy - 7, label, s, INK);
    }
}

/// Writes `image` as a PNG file (atomically: a failed write leaves no partial file).
pub fn save_png(path: impl AsRef<Path>, image: &RgbImage) -> Result<()> {
    write_atomic(path, |w| write_png(w, image))
}

/// Encodes `image` as PNG into `w`.
pub fn write_png(w: &mut dyn std::io::Write, image: &RgbImage) -> std::io::Result<()> {
    PngEncoder::new(w)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            ExtendedColorType::Rgb8,
        )
        .map_err(std::io::Error::other)
}

// ---------------------------------------------------------------------------------------------
// Tile sheets

/// Columns and rows of a sheet of `n` thumbnails: `ceil(√n)` columns (at least 1).
fn sheet_grid(n: usize) -> (usize, usize) {
    let mut cols = (n as f64).sqrt().ceil() as usize;
    while cols * cols < n {
        cols += 1;
    }
    let cols = cols.max(1);
    (cols, n.div_ceil(cols))
}

/// One tile as a `THUMB × THUMB` thumbnail (north up), row-major RGB, coloured over the
/// height interval `range` and shaded as on a tile `tile_size` metres wide.
fn thumbnail(shape: &TileShape, range: (f32, f32), tile_size: f32) -> Vec<[u8; 3]> {
    let n = THUMB as usize;
    // heights at pixel centres with a one-pixel border (clamped into the tile by `top`)
    let m = n + 2;
    let heights: Vec<f32> = (0..m * m)
        .map(|k| {
            let (i, j) = ((k % m) as f64 - 1.0, (k / m) as f64 - 1.0);
            let u = (i + 0.5) / n as f64;
            let v = 1.0 - (j + 0.5) / n as f64;
            shape.top(u, v) as f32
        })
        .collect();
    let d = 2.0 * tile_size / n as f32;
    let at = |i: usize, j: usize| heights[j * m + i];
    (0..n * n)
        .map(|k| {
            let (i, j) = (k % n + 1, k / n + 1);
            let dzdx = (at(i + 1, j) - at(i - 1, j)) / d;
            // row j − 1 is north of row j
            let dzdy = (at(i, j - 1) - at(i, j + 1)) / d;
            to_rgb(relief(at(i, j), dzdx, dzdy, range))
        })
        .collect()
}

/// Renders every tile of the family called `family` as a thumbnail on one sheet, in library
/// order, `ceil(√n)` columns of [`THUMB`]-pixel tiles with [`GAP`]-pixel gaps (also around
/// them), under a [`LABEL_H`]-pixel strip naming the family and its tile count. Colours and
/// shading are those of [`render`], over the whole library's height range, shaded as on tiles
/// of the default size. `None` if the library has no such family.
pub fn tile_sheet(library: &TileLibrary, family: &str) -> Option<RgbImage> {
    library.families().iter().find(|f| f.name == family)?;
    let tiles: Vec<usize> = library.family_tiles(family).collect();
    let (cols, rows) = sheet_grid(tiles.len());
    let step = THUMB + GAP;
    let width = cols as u32 * step + GAP;
    let height = LABEL_H + rows as u32 * step + GAP;
    let mut img = RgbImage::from_pixel(width, height, BACKGROUND);

    let (lo, hi) = library.height_range();
    let range = ramp_range(lo as f32, hi as f32);
    let tile_size = Config::default().tile_size as f32;
    let thumbs: Vec<Vec<[u8; 3]>> = tiles
        .par_iter()
        .map(|&t| thumbnail(&library.tiles()[t].shape, range, tile_size))
        .collect();
    for (k, thumb) in thumbs.iter().enumerate() {
        let x0 = GAP + (k % cols) as u32 * step;
        let y0 = LABEL_H + GAP + (k / cols) as u32 * step;
        for (p, c) in thumb.iter().enumerate() {
            let (x, y) = (p as u32 % THUMB, p as u32 / THUMB);
            img.put_pixel(x0 + x, y0 + y, Rgb(*c));
        }
    }

    let n = tiles.len();
    let mut label = format!("{family}   {n} tile{}", if n == 1 { "" } else { "s" });
    let room = width.saturating_sub(2 * GAP);
    let scale = if text_width(&label, 2) <= room { 2 } else { 1 };
    while text_width(&label, scale) > room && label.pop().is_some() {}
    let ty = (LABEL_H - 9 * scale) as i64 / 2;
    draw_text(&mut img, GAP as i64, ty, &label, scale, INK);
    Some(img)
}

/// A family name made safe as a file name: anything but ASCII letters, digits, `_` and `-`
/// becomes `_`.
fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// Writes one tile sheet per family as `DIR/<family>.png` (creating `dir`; characters other
/// than ASCII letters, digits, `_` and `-` in a name become `_`) and returns the paths in
/// family order.
pub fn save_tile_sheets(library: &TileLibrary, dir: impl AsRef<Path>) -> Result<Vec<PathBuf>> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|cause| Error::Write {
        path: dir.to_path_buf(),
        cause,
    })?;
    let mut paths = Vec::with_capacity(library.families().len());
    for family in library.families() {
        let Some(sheet) = tile_sheet(library, &family.name) else {
            continue;
        };
        let path = dir.join(format!("{}.png", file_stem(&family.name)));
        save_png(&path, &sheet)?;
        paths.push(path);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate;
    use glam::Vec3;

    fn terrain(w: usize, h: usize, seed: u64) -> (Terrain, ElevationMap) {
        let cfg = Config {
            grid: (w, h),
            ..Config::default()
        };
        let t = generate(&TileLibrary::default(), &cfg, seed).unwrap();
        let maps = ElevationMap::new(&t, 0.05).unwrap();
        (t, maps)
    }

    fn pixel(img: &RgbImage, (x, y): (i64, i64)) -> [u8; 3] {
        img.get_pixel(x as u32, y as u32).0
    }

    #[test]
    fn image_size_is_extent_times_scale_plus_margins() {
        let (t, maps) = terrain(20, 20, 3);
        let none = Sites::default();
        let img = render(&t, &maps, &none, &PreviewOptions::default());
        assert_eq!(img.dimensions(), (800 + 16, 800 + 16 + HEADER_H + LEGEND_H));
        let bare = PreviewOptions {
            pixels_per_metre: 10.0,
            margin: 0,
            legend: false,
        };
        assert_eq!(render(&t, &maps, &none, &bare).dimensions(), (400, 400));
        // a terrain narrower than the legend: the legend sets the width, the map is centred
        let (t, maps) = terrain(4, 3, 3);
        let img = render(&t, &maps, &none, &PreviewOptions::default());
        let lay = Layout::new(&t, &maps, &PreviewOptions::default());
        assert_eq!((lay.map_w, lay.map_h), (160, 120));
        assert_eq!(img.height(), 120 + 16 + HEADER_H + LEGEND_H);
        assert_eq!(img.width(), lay.width);
        assert!(lay.width > 160 + 16);
        assert_eq!(lay.map_x, (lay.width - 160) / 2);
    }

    #[test]
    fn bad_options_and_maps_do_not_panic() {
        let (t, maps) = terrain(4, 3, 3);
        for ppm in [f32::NAN, -1.0, 0.0, f32::INFINITY] {
            let o = PreviewOptions {
                pixels_per_metre: ppm,
                ..PreviewOptions::default()
            };
            assert_eq!(Layout::new(&t, &maps, &o).map_w, 160, "{ppm}");
        }
        let huge = PreviewOptions {
            pixels_per_metre: 1e9,
            margin: u32::MAX,
            legend: true,
        };
        let lay = Layout::new(&t, &maps, &huge);
        assert_eq!(lay.map_w, MAX_MAP_SIDE);
        assert!(lay.map_h < MAX_MAP_SIDE);
        assert_eq!(lay.margin, MAX_MARGIN);
        // rasters that do not fit together leave the map blank
        let mut broken = maps.clone();
        broken.floor.data.truncate(7);
        let img = render(&t, &broken, &Sites::default(), &PreviewOptions::default());
        assert_eq!(pixel(&img, (100, 100)), BACKGROUND.0);
    }

    #[test]
    fn low_overhangs_change_their_pixels_and_nothing_else() {
        let (t, maps) = terrain(10, 10, 3);
        let mut bare = t.clone();
        bare.solids.retain(|s| s.tag != Tag::Overhang);
        bare.overhangs.clear();
        let bare_maps = ElevationMap::new(&bare, 0.05).unwrap();
        let (o, none) = (PreviewOptions::default(), Sites::default());
        let (with, without) = (
            render(&t, &maps, &none, &o),
            render(&bare, &bare_maps, &none, &o),
        );
        let lay = Layout::new(&t, &maps, &o);
        let clearance = maps.clearance();
        let (mut low, mut open) = (0, 0);
        for py in 0..lay.map_h {
            for px in 0..lay.map_w {
                let p = Vec2::new(px as f32 + 0.5, lay.extent.y * 20.0 - py as f32 - 0.5) / 20.0;
                let c = clearance.sample(p).unwrap();
                let q = (lay.map_x + px, lay.map_y + py);
                let (a, b) = (with.get_pixel(q.0, q.1), without.get_pixel(q.0, q.1));
                if c < 0.5 {
                    assert_ne!(a, b, "pixel {q:?} under an overhang {c} m high");
                    low += 1;
                } else if !c.is_finite() {
                    assert_eq!(a, b, "open pixel {q:?}");
                    open += 1;
                }
            }
        }
        assert!(low > 100 && open > 100_000, "{low} {open}");
    }

    #[test]
    fn spawns_are_green_and_goals_red() {
        let (t, maps) = terrain(10, 10, 3);
        let spawn = (t.spawn[0] + t.spawn[1]) * 0.5;
        let goal = Vec2::new(19.0, 10.0);
        let sites = Sites {
            spawns: vec![spawn.extend(0.0)],
            goals: vec![goal.extend(0.0)],
        };
        let o = PreviewOptions::default();
        let img = render(&t, &maps, &sites, &o);
        let lay = Layout::new(&t, &maps, &o);
        let [r, g, b] = pixel(&img, lay.pixel(spawn));
        assert!(
            g as i32 > r as i32 + 60 && g as i32 > b as i32 + 60,
            "{r} {g} {b}"
        );
        let [r, g, b] = pixel(&img, lay.pixel(goal));
        assert!(
            r as i32 > g as i32 + 60 && r as i32 > b as i32 + 60,
            "{r} {g} {b}"
        );
        // without the sites those pixels are ground
        let plain = render(&t, &maps, &Sites::default(), &o);
        assert_ne!(pixel(&plain, lay.pixel(goal)), [r, g, b]);
    }

    #[test]
    fn higher_floor_gets_another_ramp_colour() {
        let (t, _) = terrain(4, 4, 3);
        let (n, res) = (80, 0.1);
        let floor = GridMap {
            origin: Vec2::ZERO,
            resolution: res,
            nx: n,
            ny: n,
            data: (0..n * n)
                .map(|k| if k % n < n / 2 { 0.0 } else { 0.8 })
                .collect(),
        };
        let ceiling = GridMap {
            data: vec![f32::INFINITY; n * n],
            ..floor.clone()
        };
        let maps = ElevationMap { floor, ceiling };
        let o = PreviewOptions::default();
        let img = render(&t, &maps, &Sites::default(), &o);
        let lay = Layout::new(&t, &maps, &o);
        let (low, high) = (
            pixel(&img, lay.pixel(Vec2::new(3.0, 1.0))),
            pixel(&img, lay.pixel(Vec2::new(6.0, 1.0))),
        );
        assert_ne!(low, high);
        // level ground is the bare ramp colour: bottom and top of the range
        let close = |a: [u8; 3], b: [u8; 3]| a.iter().zip(b).all(|(x, y)| x.abs_diff(y) <= 1);
        assert!(close(low, to_rgb(height_colour(0.0))), "{low:?}");
        assert!(close(high, to_rgb(height_colour(1.0))), "{high:?}");
    }

    #[test]
    fn hillshade_lights_slopes_facing_north_west() {
        assert_eq!(hillshade(0.0, 0.0), 1.0);
        // z = x faces west, z = −y faces north: both toward the light
        assert!(hillshade(1.0, 0.0) > 1.1 && hillshade(0.0, -1.0) > 1.1);
        assert!(hillshade(-1.0, 0.0) < 0.9 && hillshade(0.0, 1.0) < 0.9);
        assert!(hillshade(f32::NAN, 0.0).is_finite());
    }

    #[test]
    fn tile_sheet_has_a_thumbnail_per_tile_and_background_gaps() {
        let lib = TileLibrary::default();
        assert!(tile_sheet(&lib, "no_such_family").is_none());
        assert_eq!(sheet_grid(0), (1, 0));
        assert_eq!(sheet_grid(1), (1, 1));
        assert_eq!(sheet_grid(5), (3, 2));
        assert_eq!(sheet_grid(152), (13, 12));
        let step = THUMB + GAP;
        for (family, cols, rows) in [("flat", 5, 5), ("mound", 4, 3)] {
            let n = lib.family_tiles(family).count();
            assert_eq!(sheet_grid(n), (cols, rows));
            let sheet = tile_sheet(&lib, family).unwrap();
            let (w, h) = (cols as u32 * step + GAP, LABEL_H + rows as u32 * step + GAP);
            assert_eq!(sheet.dimensions(), (w, h), "{family}");
            let mut tile_px = 0;
            for y in LABEL_H..h {
                for x in 0..w {
                    let (c, r) = (x / step, (y - LABEL_H) / step);
                    let gap = x % step < GAP || (y - LABEL_H) % step < GAP;
                    let slot = (r * cols as u32 + c) as usize;
                    let p = *sheet.get_pixel(x, y);
                    if gap || slot >= n {
                        assert_eq!(p, BACKGROUND, "{family} ({x}, {y})");
                    } else if p != BACKGROUND {
                        tile_px += 1;
                    }
                }
            }
            assert!(
                tile_px as u32 > n as u32 * THUMB * THUMB * 9 / 10,
                "{family}"
            );
            // the label strip has text in it
            let ink = (0..LABEL_H)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .filter(|&(x, y)| *sheet.get_pixel(x, y) != BACKGROUND)
                .count();
            assert!(ink > 50, "{family}: {ink}");
        }
    }

    #[test]
    fn same_input_gives_identical_png_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let lib = TileLibrary::default();
        let (mut bytes, mut last) = (Vec::new(), RgbImage::new(1, 1));
        for k in 0..2 {
            let (t, maps) = terrain(8, 6, 11);
            let sites = Sites {
                spawns: vec![Vec3::new(1.0, 7.0, 0.0)],
                goals: vec![Vec3::new(15.0, 5.0, 0.0)],
            };
            let img = render(&t, &maps, &sites, &PreviewOptions::default());
            let (a, b) = (
                dir.path().join(format!("{k}.png")),
                dir.path().join(format!("{k}s.png")),
            );
            save_png(&a, &img).unwrap();
            save_png(&b, &tile_sheet(&lib, "stairs").unwrap()).unwrap();
            bytes.push((std::fs::read(a).unwrap(), std::fs::read(b).unwrap()));
            last = img;
        }
        assert_eq!(bytes[0], bytes[1]);
        assert!(bytes[0].0.starts_with(b"\x89PNG\r\n\x1a\n"));
        let back = image::load_from_memory(&bytes[0].0).unwrap();
        assert_eq!(back.to_rgb8(), last);
    }

    #[test]
    fn tile_sheets_are_saved_per_family_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sheets/new");
        let lib = TileLibrary::default();
        let paths = save_tile_sheets(&lib, &out).unwrap();
        let names: Vec<String> = paths
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        let expected: Vec<String> = lib
            .families()
            .iter()
            .map(|f| format!("{}.png", f.name))
            .collect();
        assert_eq!(names, expected);
        for p in &paths {
            assert!(p.starts_with(&out));
            assert!(std::fs::read(p).unwrap().starts_with(b"\x89PNG"));
        }
        assert_eq!(file_stem("../a b"), "___a_b");
        // a file where the folder should be
        let blocked = dir.path().join("file");
        std::fs::write(&blocked, "x").unwrap();
        assert!(save_tile_sheets(&lib, &blocked).is_err());
    }

    #[test]
    fn font_covers_every_label() {
        let lib = TileLibrary::default();
        let unknown = glyph('\u{1}');
        let mut text: String = "0123456789.-+_() xm".into();
        text += &KEY_LABELS.concat();
        text += &LEGEND_TITLES.concat();
        text += "seed tiles overhangs";
        for f in lib.families() {
            text += &f.name;
        }
        for c in text.chars().filter(|&c| c != ' ') {
            assert_ne!(glyph(c), unknown, "no glyph for {c:?}");
            assert_ne!(glyph(c), [0; 9], "blank glyph for {c:?}");
        }
        assert_eq!(text_width("ab", 2), 22);
        assert_eq!(fmt_num(10.0), "10");
        assert_eq!(fmt_num(-0.45), "-0.45");
        assert_eq!(fmt_num(0.30), "0.3");
        assert_eq!(fmt_num(-0.001), "0");
        assert_eq!(nice_length(10.0), 10.0);
        assert_eq!(nice_length(4.9), 2.0);
        assert_eq!(nice_length(0.3), 0.2);
    }
}
