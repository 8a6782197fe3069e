//! Wavefront OBJ: one object per mesh (`ground`, `overhangs`), metres, Z up by default.
//!
//! Vertices are welded within each solid (the mesh stage's output), faces are
//! counter-clockwise seen from outside, and numbers are printed in Rust's shortest round-trip
//! form, so the same terrain always gives the same bytes.

use std::io::Write;
use std::path::Path;

use glam::Vec3;

use crate::error::Result;
use crate::mesh::TerrainMesh;

/// OBJ output options.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ObjOptions {
    /// Write Y up (x, z, −y) for consumers that expect it, instead of Z up.
    pub y_up: bool,
}

/// Writes `mesh` as OBJ text to `w`. `header` lines are written as `#` comments first.
pub fn write_obj(
    w: &mut dyn Write,
    mesh: &TerrainMesh,
    options: ObjOptions,
    header: &[String],
) -> std::io::Result<()> {
    for line in header {
        writeln!(w, "# {line}")?;
    }
    writeln!(
        w,
        "# units: metres; up axis: {}",
        if options.y_up { "+Y" } else { "+Z" }
    )?;
    let mut base = 1u64;
    for (name, m) in mesh.objects() {
        // `o` names the object; `g` repeats it for readers that split by group
        writeln!(w, "o {name}")?;
        writeln!(w, "g {name}")?;
        for v in &m.vertices {
            let v = if options.y_up {
                Vec3::new(v.x, v.z, -v.y)
            } else {
                *v
            };
            writeln!(w, "v {} {} {}", v.x, v.y, v.z)?;
        }
        for t in &m.triangles {
            writeln!(
                w,
                "f {} {} {}",
                t[0] as u64 + base,
                t[1] as u64 + base,
                t[2] as u64 + base
            )?;
        }
        base += m.vertices.len() as u64;
    }
    Ok(())
}

/// Writes `mesh` to the file `path` atomically.
pub fn save_obj(
    path: impl AsRef<Path>,
    mesh: &TerrainMesh,
    options: ObjOptions,
    header: &[String],
) -> Result<()> {
    super::write_atomic(path, |w| write_obj(w, mesh, options, header))
}
