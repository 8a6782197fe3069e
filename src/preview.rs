//! TODO(preview): being written.

use image::RgbImage;

use crate::maps::ElevationMap;
use crate::sites::Sites;
use crate::terrain::Terrain;
use crate::tiles::TileLibrary;

/// Preview options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewOptions {
    /// Pixels per metre.
    pub pixels_per_metre: f32,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions {
            pixels_per_metre: 20.0,
        }
    }
}

/// Renders a top-down picture of `terrain`.
pub fn render(
    terrain: &Terrain,
    maps: &ElevationMap,
    sites: &Sites,
    options: &PreviewOptions,
) -> RgbImage {
    let _ = (terrain, maps, sites, options);
    RgbImage::new(1, 1)
}

/// Renders the tiles of family `family` on one sheet.
pub fn tile_sheet(library: &TileLibrary, family: &str) -> Option<RgbImage> {
    let _ = (library, family);
    None
}

/// Writes `image` as PNG.
pub fn save_png(path: impl AsRef<std::path::Path>, image: &RgbImage) -> crate::error::Result<()> {
    let _ = (path, image);
    Ok(())
}

/// Writes one sheet per family.
pub fn save_tile_sheets(
    library: &TileLibrary,
    dir: impl AsRef<std::path::Path>,
) -> crate::error::Result<Vec<std::path::PathBuf>> {
    let _ = (library, dir);
    Ok(vec![])
}
