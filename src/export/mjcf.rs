//! TODO(mjcf): being written.

use std::io::Write;

use crate::terrain::Terrain;

/// Writes `terrain` as an MJCF model named `model` to `w`.
pub fn write_mjcf(w: &mut dyn Write, terrain: &Terrain, model: &str) -> std::io::Result<()> {
    let _ = (w, terrain, model);
    Err(std::io::Error::other("mjcf export is not written yet"))
}
