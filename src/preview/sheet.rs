//! Tile sheets: every tile of a family as a thumbnail on one contact sheet, coloured and
//! shaded like the terrain preview over the whole library's height range.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use rayon::prelude::*;

use super::draw::{draw_text, text_width, to_rgb, INK};
use super::{ramp_range, relief, save_png, BACKGROUND, GAP, LABEL_H, THUMB};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::tiles::{TileLibrary, TileShape};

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
/// shading are those of [`render`](super::render), over the whole library's height range, shaded as on tiles
/// of the default size. `None` if the library has no such family.
pub fn tile_sheet(library: &TileLibrary, family: &str) -> Option<RgbImage> {
    library.families.iter().find(|f| f.name == family)?;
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
        .map(|&t| thumbnail(&library.tiles[t].shape, range, tile_size))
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
    let mut paths = Vec::with_capacity(library.families.len());
    for family in &library.families {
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
            .families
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
