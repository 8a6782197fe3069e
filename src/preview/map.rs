//! The terrain preview: lays out the map, header and legend ([`Layout`]), draws the shaded
//! relief with overhangs tinted by clearance, the spawn area, spawn and goal markers, and the
//! legend strip (scale bar, colour bars, marker key).

use glam::Vec2;
use image::RgbImage;
use rayon::prelude::*;

use super::draw::{
    draw_text, fill_rect, fmt_num, frame, lerp, ring, scaled, text_width, to_rgb, Colour, RampFn,
    INK,
};
use super::{
    clearance_colour, height_colour, hillshade, ramp_range, shade, PreviewOptions, BACKGROUND,
    CLEARANCE_HIGH, CLEARANCE_LOW, HEADER_H, LEGEND_H, MAX_MAP_SIDE, MAX_MARGIN, MIN_MAP_SIDE,
};
use crate::maps::{vertical_extent, ElevationMap, GridMap};
use crate::sites::Sites;
use crate::solid::{Shape, Tag};
use crate::terrain::Terrain;

/// Opacity of the clearance tint over the ground.
const OVERHANG_ALPHA: f32 = 0.6;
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
    /// Whether the legend has the clearance colour bar (only when there are overhangs).
    clearance_bar: bool,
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
        ppm = ppm
            .max(MIN_MAP_SIDE as f32 / extent.max_element())
            .min(MAX_MAP_SIDE as f32 / extent.max_element());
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
            terrain.overhangs().len(),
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
                .max(legend_width(bar_m, bar_px, overhangs > 0))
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
            clearance_bar: overhangs > 0,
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

/// Width of the legend strip; `clearance_bar` says whether it has the clearance colour bar.
fn legend_width(bar_m: f32, bar_px: u32, clearance_bar: bool) -> u32 {
    let bars = &LEGEND_TITLES[..1 + clearance_bar as usize];
    let width = bars
        .iter()
        .map(|t| BAR_W.max(text_width(t, TEXT_SCALE)))
        .sum::<u32>();
    scale_item_width(bar_m, bar_px) + width + key_width() + (1 + bars.len() as u32) * LEGEND_GAP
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
    /// Index in `terrain.solids()`.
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

/// Per map pixel, the index in `terrain.solids()` of the overhang whose bottom is the ceiling of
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
        .solids()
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
    let shown = 1 + lay.clearance_bar as usize;
    for (title, left, right, colour) in bars.into_iter().take(shown) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::generate;
    use crate::preview::draw::{glyph, has_glyph};
    use crate::preview::{height_colour, save_png, tile_sheet};
    use crate::tiles::TileLibrary;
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
        // 40 m at 10 pixels per metre is under the minimum side: scaled up to it
        assert_eq!(
            render(&t, &maps, &none, &bare).dimensions(),
            (MIN_MAP_SIDE, MIN_MAP_SIDE)
        );
        // a small terrain (8 m × 6 m) is scaled up too, and is narrower than the legend: the
        // legend sets the width, the map is centred
        let (t, maps) = terrain(4, 3, 3);
        let img = render(&t, &maps, &none, &PreviewOptions::default());
        let lay = Layout::new(&t, &maps, &PreviewOptions::default());
        assert_eq!((lay.map_w, lay.map_h), (640, 480));
        assert_eq!(img.height(), 480 + 16 + HEADER_H + LEGEND_H);
        assert_eq!(img.width(), lay.width);
        assert!(lay.width > 640 + 16);
        assert_eq!(lay.map_x, (lay.width - 640) / 2);
    }

    #[test]
    fn the_clearance_bar_is_drawn_only_with_overhangs() {
        // cyan: the clearance bar's high end; no height colour or marker is cyan
        let cyan = |img: &RgbImage, lay: &Layout| {
            (lay.map_y + lay.map_h..img.height())
                .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    let [r, g, b] = img.get_pixel(x, y).0;
                    r < 90 && g > 180 && b > 200
                })
                .count()
        };
        let o = PreviewOptions::default();
        let (t, maps) = terrain(10, 10, 3);
        assert!(!t.overhangs().is_empty());
        let lay = Layout::new(&t, &maps, &o);
        assert!(lay.clearance_bar);
        assert!(cyan(&render(&t, &maps, &Sites::default(), &o), &lay) > 50);
        let bare = t.without_overhangs();
        let bare_maps = ElevationMap::new(&bare, 0.05).unwrap();
        let lay = Layout::new(&bare, &bare_maps, &o);
        assert!(!lay.clearance_bar);
        assert_eq!(
            cyan(&render(&bare, &bare_maps, &Sites::default(), &o), &lay),
            0
        );
    }

    #[test]
    fn bad_options_and_maps_do_not_panic() {
        let (t, maps) = terrain(4, 3, 3);
        for ppm in [f32::NAN, -1.0, 0.0, f32::INFINITY] {
            let o = PreviewOptions {
                pixels_per_metre: ppm,
                ..PreviewOptions::default()
            };
            assert_eq!(Layout::new(&t, &maps, &o).map_w, 640, "{ppm}");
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
        let bare = t.without_overhangs();
        let bare_maps = ElevationMap::new(&bare, 0.05).unwrap();
        let (o, none) = (PreviewOptions::default(), Sites::default());
        let (with, without) = (
            render(&t, &maps, &none, &o),
            render(&bare, &bare_maps, &none, &o),
        );
        // without overhangs the legend has no clearance bar, so the map may sit elsewhere
        let (lay, lay_bare) = (
            Layout::new(&t, &maps, &o),
            Layout::new(&bare, &bare_maps, &o),
        );
        assert_eq!((lay.map_w, lay.map_h), (lay_bare.map_w, lay_bare.map_h));
        let clearance = maps.clearance();
        let (mut low, mut open) = (0, 0);
        for py in 0..lay.map_h {
            for px in 0..lay.map_w {
                let p = Vec2::new(
                    (px as f32 + 0.5) / lay.scale.x,
                    lay.extent.y - (py as f32 + 0.5) / lay.scale.y,
                );
                let c = clearance.sample(p).unwrap();
                let q = (lay.map_x + px, lay.map_y + py);
                let a = with.get_pixel(q.0, q.1);
                let b = without.get_pixel(lay_bare.map_x + px, lay_bare.map_y + py);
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
    fn font_covers_every_label() {
        let lib = TileLibrary::default();
        let mut text: String = "0123456789.-+_() xm".into();
        text += &KEY_LABELS.concat();
        text += &LEGEND_TITLES.concat();
        text += "seed tiles overhangs";
        for f in lib.families() {
            text += &f.name;
        }
        for c in text.chars().filter(|&c| c != ' ') {
            assert!(has_glyph(c), "no glyph for {c:?}");
            assert_ne!(glyph(c), [0; 9], "blank glyph for {c:?}");
        }
        // every printable ASCII character has a glyph of its own, all different
        let ascii: Vec<char> = (' '..='~').collect();
        assert_eq!(ascii.len(), 95);
        for (k, &a) in ascii.iter().enumerate() {
            assert!(has_glyph(a), "{a:?}");
            for &b in &ascii[k + 1..] {
                assert_ne!(glyph(a), glyph(b), "{a:?} and {b:?} look alike");
            }
        }
        assert!(!has_glyph('é') && !has_glyph('ß'));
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
