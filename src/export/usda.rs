//! USD text layer (`.usda`): `/World` with meshes `ground` and `overhangs` as triangle-mesh
//! colliders; metres (`metersPerUnit = 1`), Z up (`upAxis = "Z"`).
//!
//! Layer metadata sets `defaultPrim = "World"`, the units, the up axis and a doc string.
//! `def Xform "World"` holds `def Mesh "ground"` and `def Mesh "overhangs"` (both always
//! written; an empty one has empty arrays and no `extent`). Each mesh applies
//! `PhysicsCollisionAPI` and `PhysicsMeshCollisionAPI` with `physics:approximation = "none"`
//! (used as a triangle mesh, as Isaac Sim and Isaac Lab read it), has collision enabled, no
//! subdivision, and `rightHanded` orientation: faces are counter-clockwise seen from outside.
//! Arrays are written one per line; floats are printed in their shortest round-trip form
//! (serde_json's printer, e.g. `0.1`, `1.0`, `1e-7`), so the same terrain always gives the
//! same bytes.

use std::io::Write;

use crate::mesh::{TerrainMesh, TriMesh};

/// Writes `mesh` as a USDA layer to `w`.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if a mesh has more vertices than an `int`
/// index can address or a vertex coordinate that is not finite.
pub fn write_usda(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let invalid = |msg: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, msg);
    super::check_finite(mesh)?;
    let capacity: usize = mesh
        .objects()
        .iter()
        .map(|(_, m)| 36 * m.vertices.len() + 24 * m.triangles.len() + 1024)
        .sum();
    let mut out = Vec::with_capacity(capacity);
    write!(
        out,
        "#usda 1.0\n\
         (\n    \
             defaultPrim = \"World\"\n    \
             doc = \"terraingen {}: procedural terrain; ground and overhangs as triangle-mesh colliders; metres, Z up\"\n    \
             metersPerUnit = 1\n    \
             upAxis = \"Z\"\n\
         )\n\
         \n\
         def Xform \"World\"\n\
         {{\n",
        env!("CARGO_PKG_VERSION")
    )?;
    for (k, (name, m)) in mesh.objects().into_iter().enumerate() {
        if k > 0 {
            out.push(b'\n');
        }
        if i32::try_from(m.vertices.len()).is_err() {
            return Err(invalid(format!(
                "the {name} mesh has too many vertices for USD int indices"
            )));
        }
        write_mesh(&mut out, name, m)?;
    }
    out.extend_from_slice(b"}\n");
    w.write_all(&out)
}

/// Appends `def Mesh "name"` for `m` (vertices finite, indices fitting `int`).
fn write_mesh(out: &mut Vec<u8>, name: &str, m: &TriMesh) -> std::io::Result<()> {
    write!(
        out,
        "    def Mesh \"{name}\" (\n        \
             prepend apiSchemas = [\"PhysicsCollisionAPI\", \"PhysicsMeshCollisionAPI\"]\n    \
         )\n    \
         {{\n"
    )?;
    if let Some((min, max)) = extent(m) {
        out.extend_from_slice(b"        float3[] extent = [");
        tuple(out, min)?;
        out.extend_from_slice(b", ");
        tuple(out, max)?;
        out.extend_from_slice(b"]\n");
    }
    out.extend_from_slice(b"        int[] faceVertexCounts = [");
    for k in 0..m.triangles.len() {
        out.extend_from_slice(if k == 0 { b"3" } else { b", 3" });
    }
    out.extend_from_slice(b"]\n        int[] faceVertexIndices = [");
    for (k, t) in m.triangles.iter().enumerate() {
        // one triangle's ", a, b, c" in a stack buffer, copied out at once
        let mut buf = [0u8; 36];
        let mut len = 0;
        for (j, &i) in t.iter().enumerate() {
            if k + j > 0 {
                buf[len..len + 2].copy_from_slice(b", ");
                len += 2;
            }
            len += decimal(i, &mut buf[len..]);
        }
        out.extend_from_slice(&buf[..len]);
    }
    out.extend_from_slice(
        b"]\n        \
          uniform token orientation = \"rightHanded\"\n        \
          bool physics:collisionEnabled = 1\n        \
          uniform token physics:approximation = \"none\"\n        \
          point3f[] points = [",
    );
    for (k, v) in m.vertices.iter().enumerate() {
        if k > 0 {
            out.extend_from_slice(b", ");
        }
        tuple(out, v.to_array())?;
    }
    out.extend_from_slice(
        b"]\n        \
          uniform token subdivisionScheme = \"none\"\n    \
          }\n",
    );
    Ok(())
}

/// Appends `(x, y, z)`.
fn tuple(out: &mut Vec<u8>, v: [f32; 3]) -> std::io::Result<()> {
    out.push(b'(');
    for (k, x) in v.iter().enumerate() {
        if k > 0 {
            out.extend_from_slice(b", ");
        }
        float(out, *x)?;
    }
    out.push(b')');
    Ok(())
}

/// Appends a finite `x` as serde_json prints it, in its shortest round-trip form (`0.1`,
/// `1.0`, `-0.0`, `1e-7`, `1e20`), all valid USD float literals. Several times faster than
/// `write!` for the hundreds of thousands of coordinates in a terrain.
fn float(out: &mut Vec<u8>, x: f32) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, &x).map_err(std::io::Error::other)
}

/// Writes `n` in decimal at the start of `buf` (at least 10 bytes), returning the length.
fn decimal(mut n: u32, buf: &mut [u8]) -> usize {
    let mut digits = [0u8; 10];
    let mut start = digits.len();
    loop {
        start -= 1;
        digits[start] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    let len = digits.len() - start;
    buf[..len].copy_from_slice(&digits[start..]);
    len
}

/// Per-axis minimum and maximum of the vertices, `None` for an empty mesh.
fn extent(m: &TriMesh) -> Option<([f32; 3], [f32; 3])> {
    let first = *m.vertices.first()?;
    let (min, max) = m
        .vertices
        .iter()
        .fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    Some((min.to_array(), max.to_array()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::{small_mesh, written};
    use glam::Vec3;

    /// What the test reader collects for one mesh prim.
    #[derive(Debug, Default)]
    struct MeshPrim {
        api_schemas: String,
        attributes: Vec<(String, String)>,
    }

    impl MeshPrim {
        fn attr(&self, decl: &str) -> &str {
            let found: Vec<&str> = self
                .attributes
                .iter()
                .filter(|(d, _)| d == decl)
                .map(|(_, v)| v.as_str())
                .collect();
            assert_eq!(found.len(), 1, "attribute {decl}: {found:?}");
            found[0]
        }

        fn ints(&self, decl: &str) -> Vec<i64> {
            list(self.attr(decl))
                .split(',')
                .filter(|s| !s.trim().is_empty())
                .map(|s| s.trim().parse().unwrap())
                .collect()
        }

        fn vec3s(&self, decl: &str) -> Vec<Vec3> {
            let inner = list(self.attr(decl));
            if inner.trim().is_empty() {
                return vec![];
            }
            inner
                .trim()
                .strip_prefix('(')
                .unwrap()
                .strip_suffix(')')
                .unwrap()
                .split("), (")
                .map(|t| {
                    let c: Vec<f32> = t.split(", ").map(|x| x.parse().unwrap()).collect();
                    assert_eq!(c.len(), 3);
                    Vec3::new(c[0], c[1], c[2])
                })
                .collect()
        }
    }

    fn list(value: &str) -> &str {
        value.strip_prefix('[').unwrap().strip_suffix(']').unwrap()
    }

    /// A line-based reader for exactly the layout the writer promises: layer metadata, then
    /// `/World` with its mesh prims.
    fn parse(text: &str) -> (Vec<String>, Vec<(String, MeshPrim)>) {
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("#usda 1.0"));
        assert_eq!(lines.next(), Some("("));
        let mut metadata = vec![];
        for line in lines.by_ref() {
            if line == ")" {
                break;
            }
            metadata.push(line.trim().to_string());
        }
        assert_eq!(lines.next(), Some(""));
        assert_eq!(lines.next(), Some("def Xform \"World\""));
        assert_eq!(lines.next(), Some("{"));
        let mut prims: Vec<(String, MeshPrim)> = vec![];
        let mut closed = false;
        while let Some(line) = lines.next() {
            if line == "}" {
                closed = true;
                break;
            }
            if line.is_empty() {
                continue;
            }
            let name = line
                .strip_prefix("    def Mesh \"")
                .and_then(|l| l.strip_suffix("\" ("))
                .unwrap_or_else(|| panic!("unexpected line {line:?}"));
            let mut prim = MeshPrim {
                api_schemas: lines.next().unwrap().trim().to_string(),
                ..MeshPrim::default()
            };
            assert_eq!(lines.next(), Some("    )"));
            assert_eq!(lines.next(), Some("    {"));
            for line in lines.by_ref() {
                if line == "    }" {
                    break;
                }
                let (decl, value) = line.trim().split_once(" = ").unwrap();
                prim.attributes.push((decl.to_string(), value.to_string()));
            }
            prims.push((name.to_string(), prim));
        }
        assert!(closed, "World not closed");
        assert_eq!(lines.next(), None, "text after World");
        (metadata, prims)
    }

    fn write(mesh: &TerrainMesh) -> String {
        String::from_utf8(written(write_usda, mesh)).unwrap()
    }

    #[test]
    fn usda_round_trips_both_meshes_with_physics_collision_and_z_up_metres() {
        let mesh = small_mesh();
        assert!(!mesh.ground.triangles.is_empty() && !mesh.overhangs.triangles.is_empty());
        let text = write(&mesh);
        let (metadata, prims) = parse(&text);
        assert_eq!(metadata[0], "defaultPrim = \"World\"");
        assert!(
            metadata[1].starts_with("doc = \"terraingen "),
            "{}",
            metadata[1]
        );
        assert_eq!(metadata[2..], ["metersPerUnit = 1", "upAxis = \"Z\""]);
        let names: Vec<&str> = prims.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["ground", "overhangs"]);
        for ((_, prim), (name, m)) in prims.iter().zip(mesh.objects()) {
            assert_eq!(
                prim.api_schemas,
                "prepend apiSchemas = [\"PhysicsCollisionAPI\", \"PhysicsMeshCollisionAPI\"]"
            );
            assert_eq!(prim.attr("uniform token physics:approximation"), "\"none\"");
            assert_eq!(prim.attr("bool physics:collisionEnabled"), "1");
            assert_eq!(prim.attr("uniform token subdivisionScheme"), "\"none\"");
            assert_eq!(prim.attr("uniform token orientation"), "\"rightHanded\"");
            let counts = prim.ints("int[] faceVertexCounts");
            assert_eq!(counts.len(), m.triangles.len(), "{name}");
            assert!(counts.iter().all(|&c| c == 3));
            let indices = prim.ints("int[] faceVertexIndices");
            let expected: Vec<i64> = m.triangles.iter().flatten().map(|&i| i as i64).collect();
            assert_eq!(indices, expected, "{name}");
            let points = prim.vec3s("point3f[] points");
            assert_eq!(points, m.vertices, "{name}: parsed points differ");
            assert!(points.iter().all(|p| p.is_finite()));
            let extent = prim.vec3s("float3[] extent");
            let lo = points.iter().copied().fold(Vec3::INFINITY, Vec3::min);
            let hi = points.iter().copied().fold(Vec3::NEG_INFINITY, Vec3::max);
            assert_eq!(extent, [lo, hi], "{name}");
        }
        assert!(!text.contains("NaN") && !text.contains("inf"));
    }

    #[test]
    fn usda_writes_an_empty_overhangs_mesh_and_is_deterministic() {
        let mesh = small_mesh();
        assert_eq!(write(&mesh), write(&mesh));
        let ground_only = TerrainMesh {
            ground: mesh.ground.clone(),
            overhangs: TriMesh::default(),
        };
        let (_, prims) = parse(&write(&ground_only));
        assert_eq!(prims.len(), 2);
        assert_eq!(prims[0].1.vec3s("point3f[] points"), mesh.ground.vertices);
        let (name, empty) = &prims[1];
        assert_eq!(name, "overhangs");
        assert_eq!(empty.attr("int[] faceVertexCounts"), "[]");
        assert_eq!(empty.attr("int[] faceVertexIndices"), "[]");
        assert_eq!(empty.attr("point3f[] points"), "[]");
        assert!(empty.attributes.iter().all(|(d, _)| !d.contains("extent")));
        assert_eq!(
            empty.attr("uniform token physics:approximation"),
            "\"none\""
        );
    }

    #[test]
    fn usda_prints_extreme_coordinates_so_they_parse_back_bit_for_bit() {
        let vertices = vec![
            Vec3::new(1e-7, 1e20, -0.0),
            Vec3::new(f32::MAX, 1.0, f32::from_bits(1)),
            Vec3::new(0.1, -2.5e-8, 1.0 / 3.0),
        ];
        let mesh = TerrainMesh {
            ground: TriMesh {
                vertices: vertices.clone(),
                triangles: vec![[0, 1, 2]],
            },
            overhangs: TriMesh::default(),
        };
        let (_, prims) = parse(&write(&mesh));
        let points = prims[0].1.vec3s("point3f[] points");
        let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
            v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
        };
        assert_eq!(bits(&points), bits(&vertices));
        assert_eq!(prims[0].1.ints("int[] faceVertexIndices"), [0, 1, 2]);
    }

    #[test]
    fn usda_rejects_non_finite_vertices() {
        let mut mesh = small_mesh();
        mesh.overhangs.vertices[1].x = f32::NEG_INFINITY;
        let e = write_usda(&mut Vec::new(), &mesh).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("overhangs"), "{e}");
    }
}
