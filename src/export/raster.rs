//! Raster exports of the [`crate::maps`] products: the heightmap as `float32` `.npy` and as a
//! 16-bit grayscale PNG, the clearance map as `float32` `.npy` (`inf` where nothing hangs
//! above), and the occupancy voxel grid as `uint8` `.npy`.
//!
//! The `.npy` arrays keep the maps' layout: `[iy][ix]` with row 0 at the minimum y, and
//! `[ix][iy][iz]` for voxels. The PNG is a picture seen from above, north up: image row 0 is the
//! maximum y, and pixel value `v` means height `offset + v · scale` ([`png_encoding`]; both
//! numbers are in the metadata JSON).

use std::io::Write;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

use super::npy::write_npy;
use crate::maps::{GridMap, VoxelGrid};

/// Fails with `InvalidInput` naming the cell if a map value is NaN or `−∞`: a height is
/// finite, and only "nothing above" (a ceiling or clearance) is `+∞`.
fn check_map(map: &GridMap) -> std::io::Result<()> {
    let values = map
        .data
        .iter()
        .map(|&v| if v == f32::INFINITY { 0.0 } else { v });
    let nx = map.nx.max(1);
    super::ensure_finite("the map", values, |k| {
        format!("cell (ix {}, iy {})", k % nx, k / nx)
    })
}

/// Writes a 2D map as a `(ny, nx)` `float32` array.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if a value is NaN or `−∞` (`+∞`, "nothing
/// above", is kept).
pub fn write_map_npy(w: &mut dyn Write, map: &GridMap) -> std::io::Result<()> {
    check_map(map)?;
    write_npy(w, &[map.ny, map.nx], &map.data)
}

/// Writes a voxel grid as an `(nx, ny, nz)` `uint8` array.
pub fn write_voxels_npy(w: &mut dyn Write, voxels: &VoxelGrid) -> std::io::Result<()> {
    write_npy(w, &voxels.dims, &voxels.data)
}

/// The `(offset, scale)` of a 16-bit heightmap PNG: value 0 is the lowest finite height and
/// 65535 the highest (a flat map uses scale 1e-5 m).
pub fn png_encoding(map: &GridMap) -> (f64, f64) {
    let (lo, hi) = map.finite_range().unwrap_or((0.0, 0.0));
    let span = (hi as f64 - lo as f64).max(0.0);
    let scale = if span > 0.0 { span / 65535.0 } else { 1e-5 };
    (lo as f64, scale)
}

/// Writes a 2D map as a 16-bit grayscale PNG, north up, encoded with [`png_encoding`]; `+∞`
/// becomes 65535.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if a value is NaN or `−∞`.
pub fn write_map_png(w: &mut dyn Write, map: &GridMap) -> std::io::Result<()> {
    check_map(map)?;
    let (offset, scale) = png_encoding(map);
    let mut bytes = Vec::with_capacity(map.nx * map.ny * 2);
    for row in (0..map.ny).rev() {
        for ix in 0..map.nx {
            let h = map.get(ix, row) as f64;
            let v = if h.is_finite() {
                ((h - offset) / scale).round().clamp(0.0, 65535.0) as u16
            } else {
                u16::MAX
            };
            // PNG stores 16-bit samples big-endian; image's encoder takes native-endian u16s
            bytes.extend_from_slice(&v.to_ne_bytes());
        }
    }
    let (width, height) = (
        u32::try_from(map.nx).map_err(std::io::Error::other)?,
        u32::try_from(map.ny).map_err(std::io::Error::other)?,
    );
    PngEncoder::new_with_quality(w, CompressionType::Fast, FilterType::Sub)
        .write_image(&bytes, width, height, ExtendedColorType::L16)
        .map_err(std::io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn png_round_trips_heights_north_up() {
        let map = GridMap {
            origin: Vec2::ZERO,
            resolution: 0.5,
            nx: 3,
            ny: 2,
            data: vec![0.0, 0.1, 0.2, 1.0, 1.1, 1.2],
        };
        let mut out = Vec::new();
        write_map_png(&mut out, &map).unwrap();
        let img = image::load_from_memory(&out).unwrap().into_luma16();
        assert_eq!(img.dimensions(), (3, 2));
        let (offset, scale) = png_encoding(&map);
        assert_eq!(offset, 0.0);
        // image row 0 is the map's last row (maximum y)
        for (ix, iy, row) in [(0, 1, 0), (2, 1, 0), (0, 0, 1), (2, 0, 1)] {
            let v = img.get_pixel(ix as u32, row).0[0] as f64;
            let h = offset + v * scale;
            assert!((h - map.get(ix, iy) as f64).abs() < 2e-5, "{ix} {iy}: {h}");
        }
        assert_eq!(img.get_pixel(2, 0).0[0], 65535);
        assert_eq!(img.get_pixel(0, 1).0[0], 0);
    }

    #[test]
    fn maps_with_nan_or_minus_infinity_are_refused_and_plus_infinity_is_kept() {
        let mut map = GridMap {
            origin: Vec2::ZERO,
            resolution: 0.5,
            nx: 3,
            ny: 2,
            data: vec![0.0, 0.1, f32::INFINITY, 1.0, 1.1, 1.2],
        };
        write_map_npy(&mut Vec::new(), &map).unwrap();
        write_map_png(&mut Vec::new(), &map).unwrap();
        for bad in [f32::NAN, f32::NEG_INFINITY] {
            map.data[4] = bad;
            for write in [write_map_npy, write_map_png] {
                let mut out = Vec::new();
                let e = write(&mut out, &map).unwrap_err();
                assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
                assert!(e.to_string().contains("cell (ix 1, iy 1)"), "{e}");
                assert!(out.is_empty(), "nothing is written");
            }
        }
    }
}
