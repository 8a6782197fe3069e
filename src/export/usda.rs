//! TODO(usda): being written.

use std::io::Write;

use crate::mesh::TerrainMesh;

/// Writes `mesh` to `w`.
pub fn write_usda(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let _ = (w, mesh);
    Err(std::io::Error::other("usda export is not written yet"))
}
