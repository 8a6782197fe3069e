//! Wavefront OBJ: one object per mesh (`ground`, `overhangs`), metres, Z up by default.
//!
//! Vertices are welded within each solid (the mesh stage's output), faces are
//! counter-clockwise seen from outside, and numbers are printed in Rust's shortest round-trip
//! form, so the same terrain always gives the same bytes.

use std::io::Write;
use std::path::Path;

use glam::Vec3;

use crate::error::Result;
use crate::mesh::{TerrainMesh, TriMesh};

/// OBJ output options.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ObjOptions {
    /// Write Y up (x, z, −y) for consumers that expect it, instead of Z up.
    pub y_up: bool,
}

/// Writes `mesh` as OBJ text to `w`. `header` lines are written as `#` comments first.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`], writing nothing, if a vertex coordinate is
/// not finite (OBJ would print `inf` or `NaN`, which readers reject or misread).
pub fn write_obj(
    w: &mut dyn Write,
    mesh: &TerrainMesh,
    options: ObjOptions,
    header: &[String],
) -> std::io::Result<()> {
    super::check_finite(mesh)?;
    write_objects(w, &mesh.objects(), options, header)
}

/// Writes named meshes as OBJ objects (their vertices already checked finite).
pub(crate) fn write_objects(
    w: &mut dyn Write,
    objects: &[(&str, &TriMesh)],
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
    for &(name, m) in objects {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::small_mesh;

    #[test]
    fn obj_refuses_non_finite_vertices_naming_the_mesh_and_vertex_and_writes_nothing() {
        for (bad, text) in [(f32::NEG_INFINITY, "-inf"), (f32::NAN, "NaN")] {
            let mut mesh = small_mesh();
            mesh.ground.vertices[2].z = bad;
            let mut out = Vec::new();
            let e = write_obj(&mut out, &mesh, ObjOptions::default(), &[]).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
            let e = e.to_string();
            assert!(
                e.contains("ground mesh") && e.contains("vertex 2 z") && e.contains(text),
                "{e}"
            );
            assert!(out.is_empty(), "nothing written before the refusal");
        }
        let mut out = Vec::new();
        write_obj(&mut out, &small_mesh(), ObjOptions::default(), &[]).unwrap();
        assert!(!String::from_utf8(out).unwrap().contains("inf"));
    }
}
