//! TODO(urdf): being written.

use std::io::Write;

/// Writes a URDF robot named `name` with one fixed link whose geometry is `mesh_file`.
pub fn write_urdf(w: &mut dyn Write, name: &str, mesh_file: &str) -> std::io::Result<()> {
    let _ = (w, name, mesh_file);
    Err(std::io::Error::other("urdf export is not written yet"))
}
