//! Tile sheets: every tile of a family as a thumbnail on one contact sheet, coloured and
//! shaded like the terrain preview over the whole library's height range.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use rayon::prelude::*;

use super::draw::{
    count, draw_text, fill_rect, fmt_num, frame, line, text_width, to_rgb, triangle, INK,
};
use super::{height_colour, ramp_range, relief, save_png, BACKGROUND, GAP, LABEL_H, THUMB};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::tiles::{TileLibrary, TileShape};

/// Scale of the thumbnail numbers, the key and the name list (5 × 7 pixel glyphs).
const SMALL: u32 = 1;
/// Height of a thumbnail's number strip below it, pixels.
const NUMBER_H: u32 = 11;
/// Horizontal and vertical distance between thumbnails, pixels.
const STEP_X: u32 = THUMB + GAP;
const STEP_Y: u32 = THUMB + NUMBER_H + GAP;
/// Height of a line of the name list, pixels.
const LIST_LINE: u32 = 11;
/// Space between columns of the name list (and above it), pixels.
const LIST_GAP: u32 = 16;
/// Length of the height scale's colour bar, pixels.
const SCALE_BAR_W: u32 = 160;
/// Smallest rise across a tile, metres, that gets an uphill arrow.
const MIN_RISE: f32 = 0.02;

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

/// The direction a tile rises in, `(east, north)` in metres of rise across the tile, from a
/// least-squares plane through its top; `None` when that plane rises less than
/// [`MIN_RISE`] across the tile (level tiles, mounds, pits, symmetric bumps).
fn uphill(shape: &TileShape) -> Option<(f32, f32)> {
    const N: usize = 16;
    let (mut su, mut sv, mut norm) = (0.0, 0.0, 0.0);
    for j in 0..N {
        for i in 0..N {
            let (u, v) = ((i as f64 + 0.5) / N as f64, (j as f64 + 0.5) / N as f64);
            let z = shape.top(u, v);
            su += z * (u - 0.5);
            sv += z * (v - 0.5);
            norm += (u - 0.5) * (u - 0.5);
        }
    }
    let (a, b) = ((su / norm) as f32, (sv / norm) as f32);
    ((a * a + b * b).sqrt() >= MIN_RISE && a.is_finite() && b.is_finite()).then_some((a, b))
}

/// Draws the uphill arrow of a thumbnail whose top-left pixel is `(x0, y0)`: white with a
/// dark edge, through the thumbnail's centre, pointing to the higher side.
fn draw_uphill(img: &mut RgbImage, x0: u32, y0: u32, (east, north): (f32, f32)) {
    let len = (east * east + north * north).sqrt();
    // image y grows southward
    let (dx, dy) = (east / len, -north / len);
    let c = (
        x0 as f32 + THUMB as f32 / 2.0,
        y0 as f32 + THUMB as f32 / 2.0,
    );
    let half = THUMB as f32 * 0.3;
    let tail = (c.0 - dx * half, c.1 - dy * half);
    let tip = (c.0 + dx * half, c.1 + dy * half);
    let head = |w: f32, back: f32| {
        let base = (tip.0 - dx * back, tip.1 - dy * back);
        [
            (tip.0 + dx * (w - 5.0) * 0.5, tip.1 + dy * (w - 5.0) * 0.5),
            (base.0 - dy * w, base.1 + dx * w),
            (base.0 + dy * w, base.1 - dx * w),
        ]
    };
    let neck = (tip.0 - dx * 8.0, tip.1 - dy * 8.0);
    line(img, tail, neck, 6.0, INK);
    triangle(img, head(8.0, 14.0), INK);
    line(img, tail, neck, 3.0, [255.0; 3]);
    triangle(img, head(5.5, 11.0), [255.0; 3]);
}

/// Where the parts of a sheet go.
struct SheetLayout {
    cols: usize,
    /// Left edge of the thumbnail grid.
    grid_x: u32,
    /// Top of the name list.
    list_y: u32,
    /// Columns of the name list and the width of one.
    list_cols: usize,
    entry_w: u32,
    width: u32,
    height: u32,
}

impl SheetLayout {
    fn new(n: usize, header_w: u32, entries: &[String]) -> SheetLayout {
        let (cols, rows) = sheet_grid(n);
        let grid_w = cols as u32 * STEP_X + GAP;
        let entry_w = entries
            .iter()
            .map(|e| text_width(e, SMALL))
            .max()
            .unwrap_or(0);
        let width = grid_w.max(header_w + 2 * GAP).max(entry_w + 2 * GAP);
        let list_cols = (((width - 2 * GAP + LIST_GAP) / (entry_w + LIST_GAP)) as usize).max(1);
        let list_y = LABEL_H + rows as u32 * STEP_Y + GAP + LIST_GAP / 2;
        let list_rows = n.div_ceil(list_cols) as u32;
        SheetLayout {
            cols,
            grid_x: (width - grid_w) / 2,
            list_y,
            list_cols,
            entry_w,
            width,
            height: list_y + list_rows * LIST_LINE + GAP,
        }
    }

    /// Top-left pixel of thumbnail `k`.
    fn thumb(&self, k: usize) -> (u32, u32) {
        (
            self.grid_x + GAP + (k % self.cols) as u32 * STEP_X,
            LABEL_H + GAP + (k / self.cols) as u32 * STEP_Y,
        )
    }

    /// Top-left pixel of entry `k` of the name list (filled column by column).
    fn entry(&self, k: usize, n: usize) -> (u32, u32) {
        let rows = n.div_ceil(self.list_cols);
        let (c, r) = (k / rows, k % rows);
        (
            GAP + c as u32 * (self.entry_w + LIST_GAP),
            self.list_y + r as u32 * LIST_LINE,
        )
    }
}

/// The header lines of a sheet: the title, the height scale's end labels and the key.
fn header_lines(family: &str, n: usize, range: (f32, f32)) -> [String; 4] {
    [
        format!("{family}   {}", count(n, "tile", "tiles")),
        format!("height (m)  {}", fmt_num(range.0)),
        fmt_num(range.1),
        "arrow: uphill.  numbers: tile names listed below".to_string(),
    ]
}

/// Width of the header: the widest of the title, the height scale line and the key.
fn header_width(lines: &[String; 4]) -> u32 {
    let scale_line = text_width(&lines[1], 2) + 8 + SCALE_BAR_W + 8 + text_width(&lines[2], 2);
    text_width(&lines[0], 2)
        .max(scale_line)
        .max(text_width(&lines[3], SMALL))
}

/// A tile's thumbnail pixels and its uphill direction, if it slopes.
type Thumb = (Vec<[u8; 3]>, Option<(f32, f32)>);

/// What a sheet shows and where.
struct Sheet {
    /// The family's tiles, in library order.
    tiles: Vec<usize>,
    /// The height range of the colour ramp, metres.
    range: (f32, f32),
    header: [String; 4],
    /// The name list: `number name` per tile.
    entries: Vec<String>,
    lay: SheetLayout,
}

impl Sheet {
    fn new(library: &TileLibrary, family: &str) -> Option<Sheet> {
        library.families().iter().find(|f| f.name == family)?;
        let tiles: Vec<usize> = library.family_tiles(family).collect();
        let n = tiles.len();
        let (lo, hi) = library.height_range();
        let range = ramp_range(lo as f32, hi as f32);
        let header = header_lines(family, n, range);
        let digits = n.to_string().len();
        let entries: Vec<String> = tiles
            .iter()
            .enumerate()
            .map(|(k, &t)| format!("{:>digits$} {}", k + 1, library.tiles()[t].name))
            .collect();
        let lay = SheetLayout::new(n, header_width(&header), &entries);
        Some(Sheet {
            tiles,
            range,
            header,
            entries,
            lay,
        })
    }
}

/// Renders every tile of the family called `family` as a thumbnail on one sheet, in library
/// order, `ceil(√n)` columns of [`THUMB`]-pixel tiles, each numbered below (from 1) and, if
/// it slopes, crossed by a white arrow pointing uphill. A [`LABEL_H`]-pixel strip on top
/// names the family and its tile count and shows the height scale (the colour ramp from the
/// library's lowest to highest tile top, metres); the list of numbers and tile names (such as
/// `12 stairs_n4_r0.15_h0.20_rot90`) follows the thumbnails. Colours and shading are those of
/// [`render`](super::render), over the whole library's height range, shaded as on tiles of
/// the default size. `None` if the library has no such family.
pub fn tile_sheet(library: &TileLibrary, family: &str) -> Option<RgbImage> {
    let Sheet {
        tiles,
        range,
        header,
        entries,
        lay,
    } = Sheet::new(library, family)?;
    let n = tiles.len();
    let mut img = RgbImage::from_pixel(lay.width, lay.height, BACKGROUND);

    let tile_size = Config::default().tile_size as f32;
    let thumbs: Vec<Thumb> = tiles
        .par_iter()
        .map(|&t| {
            let shape = &library.tiles()[t].shape;
            (thumbnail(shape, range, tile_size), uphill(shape))
        })
        .collect();
    for (k, (thumb, rise)) in thumbs.iter().enumerate() {
        let (x0, y0) = lay.thumb(k);
        for (p, c) in thumb.iter().enumerate() {
            let (x, y) = (p as u32 % THUMB, p as u32 / THUMB);
            img.put_pixel(x0 + x, y0 + y, Rgb(*c));
        }
        if let Some(rise) = rise {
            draw_uphill(&mut img, x0, y0, *rise);
        }
        let number = (k + 1).to_string();
        let tx = x0 as i64 + (THUMB as i64 - text_width(&number, SMALL) as i64) / 2;
        draw_text(&mut img, tx, (y0 + THUMB + 2) as i64, &number, SMALL, INK);
    }

    // header: title; height scale; key
    let x = GAP as i64;
    draw_text(&mut img, x, 4, &header[0], 2, INK);
    let bar_y = 26;
    draw_text(&mut img, x, bar_y, &header[1], 2, INK);
    let bx = x + text_width(&header[1], 2) as i64 + 8;
    for k in 0..SCALE_BAR_W as i64 {
        let t = (k as f32 + 0.5) / SCALE_BAR_W as f32;
        fill_rect(&mut img, bx + k, bar_y, 1, 14, height_colour(t));
    }
    frame(
        &mut img,
        bx - 1,
        bar_y - 1,
        SCALE_BAR_W as i64 + 2,
        16,
        1,
        INK,
    );
    draw_text(
        &mut img,
        bx + SCALE_BAR_W as i64 + 8,
        bar_y,
        &header[2],
        2,
        INK,
    );
    draw_text(&mut img, x, 48, &header[3], SMALL, INK);

    for (k, e) in entries.iter().enumerate() {
        let (ex, ey) = lay.entry(k, n);
        draw_text(&mut img, ex as i64, ey as i64, e, SMALL, INK);
    }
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

    /// Pixels of `img` in `[x, x + w) × [y, y + h)` that are not the background.
    fn ink(img: &RgbImage, x: u32, y: u32, w: u32, h: u32) -> usize {
        (y..y + h)
            .flat_map(|yy| (x..x + w).map(move |xx| (xx, yy)))
            .filter(|&(xx, yy)| *img.get_pixel(xx, yy) != BACKGROUND)
            .count()
    }

    #[test]
    fn tile_sheet_numbers_every_thumbnail_and_lists_the_names() {
        let lib = TileLibrary::default();
        assert!(tile_sheet(&lib, "no_such_family").is_none());
        assert_eq!(sheet_grid(0), (1, 0));
        assert_eq!(sheet_grid(1), (1, 1));
        assert_eq!(sheet_grid(5), (3, 2));
        assert_eq!(sheet_grid(152), (13, 12));
        for family in ["flat", "mound", "stairs"] {
            let sheet = tile_sheet(&lib, family).unwrap();
            let Sheet {
                tiles,
                header,
                entries,
                lay,
                ..
            } = Sheet::new(&lib, family).unwrap();
            let n = tiles.len();
            assert_eq!(
                entries[0],
                format!(
                    "{:>w$} {}",
                    1,
                    lib.tiles()[tiles[0]].name,
                    w = n.to_string().len()
                )
            );
            assert_eq!(sheet.dimensions(), (lay.width, lay.height), "{family}");
            for (k, entry) in entries.iter().enumerate() {
                let (x, y) = lay.thumb(k);
                // the thumbnail is tile, its number strip has the number, the gaps are blank
                assert!(
                    ink(&sheet, x, y, THUMB, THUMB) as u32 > THUMB * THUMB * 9 / 10,
                    "{family} {k}"
                );
                assert!(
                    ink(&sheet, x, y + THUMB, THUMB, NUMBER_H) > 5,
                    "{family} {k}"
                );
                assert_eq!(ink(&sheet, x + THUMB, y, GAP, THUMB), 0, "{family} {k}");
                // the name list holds its entry, inside the picture
                let (ex, ey) = lay.entry(k, n);
                let ew = text_width(entry, SMALL);
                assert!(
                    ex + ew <= lay.width - GAP && ey + 9 <= lay.height,
                    "{family} {k}"
                );
                assert!(ink(&sheet, ex, ey, ew, 9) > 3 * entry.len(), "{family} {k}");
            }
            // the header: the title and the height scale fit; the bar runs the height ramp
            assert!(header_width(&header) + 2 * GAP <= lay.width);
            let bx = GAP + text_width(&header[1], 2) + 8;
            let [l, r] = [bx, bx + SCALE_BAR_W - 1].map(|x| sheet.get_pixel(x, 30).0);
            assert_eq!(
                l,
                to_rgb(height_colour(0.5 / SCALE_BAR_W as f32)),
                "{family}"
            );
            assert_eq!(
                r,
                to_rgb(height_colour(1.0 - 0.5 / SCALE_BAR_W as f32)),
                "{family}"
            );
            assert!(ink(&sheet, 0, 0, lay.width, LABEL_H) > 500, "{family}");
        }
    }

    /// The angle of `(x, y)`, degrees counter-clockwise from +x.
    fn angle((x, y): (f32, f32)) -> f32 {
        y.atan2(x).to_degrees()
    }

    #[test]
    fn arrows_point_uphill_and_turn_with_the_tile() {
        let lib = TileLibrary::default();
        let mut turned = 0;
        for tile in lib
            .tiles()
            .iter()
            .filter(|t| t.rotation == crate::tiles::Rotation::R90)
        {
            let base = tile.name.replace("_rot90", "_rot0");
            let Some(t0) = lib.tiles().iter().find(|x| x.name == base) else {
                continue;
            };
            let (Some(up0), Some(up90)) = (uphill(&t0.shape), uphill(&tile.shape)) else {
                assert_eq!(uphill(&t0.shape).is_some(), uphill(&tile.shape).is_some());
                continue;
            };
            let d = (angle(up90) - angle(up0) + 360.0) % 360.0;
            assert!((d - 90.0).abs() < 5.0, "{}: {d}", tile.name);
            turned += 1;
        }
        assert!(turned > 20, "{turned}");
        // a ramp-like tile: the arrow's side is higher than the opposite side
        for t in lib.family_tiles("stairs") {
            let shape = &lib.tiles()[t].shape;
            let (a, b) = uphill(shape).expect("stairs rise");
            let len = (a * a + b * b).sqrt();
            let (du, dv) = ((a / len) as f64 * 0.4, (b / len) as f64 * 0.4);
            assert!(
                shape.top(0.5 + du, 0.5 + dv) > shape.top(0.5 - du, 0.5 - dv),
                "{}",
                lib.tiles()[t].name
            );
        }
        // level tiles get none
        for t in lib.family_tiles("flat") {
            assert_eq!(
                uphill(&lib.tiles()[t].shape),
                None,
                "{}",
                lib.tiles()[t].name
            );
        }
    }

    #[test]
    fn only_sloping_tiles_get_a_white_arrow() {
        let lib = TileLibrary::default();
        for family in ["flat", "stairs"] {
            let sheet = tile_sheet(&lib, family).unwrap();
            let Sheet { tiles, lay, .. } = Sheet::new(&lib, family).unwrap();
            for (k, &t) in tiles.iter().enumerate() {
                let (x, y) = lay.thumb(k);
                let white = (y..y + THUMB)
                    .flat_map(|yy| (x..x + THUMB).map(move |xx| (xx, yy)))
                    .filter(|&(xx, yy)| sheet.get_pixel(xx, yy).0 == [255; 3])
                    .count();
                let slopes = uphill(&lib.tiles()[t].shape).is_some();
                assert_eq!(white > 30, slopes, "{} {white}", lib.tiles()[t].name);
            }
        }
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
}
