//! TODO(ply): being written.

use std::io::Write;

use crate::mesh::TerrainMesh;

/// Writes `mesh` to `w`.
pub fn write_ply(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let _ = (w, mesh);
    Err(std::io::Error::other("ply export is not written yet"))
}
