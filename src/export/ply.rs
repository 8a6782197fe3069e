//! Binary PLY (`binary_little_endian 1.0`): one indexed mesh, ground then overhangs; metres,
//! Z up.
//!
//! The ASCII header's `comment` lines name the generator and version, the units and up axis,
//! and which vertex and face index ranges belong to the ground and which to the overhangs
//! (PLY has no objects). The body is `element vertex` with `float x, y, z`, then
//! `element face` with `list uchar int vertex_indices`: ground vertices first, overhang
//! vertices after them with their face indices offset accordingly. Faces are
//! counter-clockwise seen from outside, vertices welded within each solid. The whole file is
//! built in memory and written at once, so the same terrain always gives the same bytes.

use std::io::Write;

use crate::mesh::TerrainMesh;

/// Writes `mesh` as binary little-endian PLY to `w`.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if the mesh has more vertices than an
/// `int` index can address or a vertex coordinate that is not finite.
pub fn write_ply(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let (g, o) = (&mesh.ground, &mesh.overhangs);
    let vertices = g.vertices.len() + o.vertices.len();
    let faces = mesh.triangle_count();
    if i32::try_from(vertices).is_err() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "too many vertices for PLY int indices (more than 2^31 - 1)",
        ));
    }
    let range = |start: usize, len: usize| {
        if len == 0 {
            "none".to_string()
        } else {
            format!("{start}..={}", start + len - 1)
        }
    };
    let header = format!(
        "ply\n\
         format binary_little_endian 1.0\n\
         comment generator: terraingen {version}\n\
         comment units: metres; up axis: +Z; faces counter-clockwise seen from outside\n\
         comment ground: vertices {gv}, faces {gf}\n\
         comment overhangs: vertices {ov}, faces {of}\n\
         element vertex {vertices}\n\
         property float x\n\
         property float y\n\
         property float z\n\
         element face {faces}\n\
         property list uchar int vertex_indices\n\
         end_header\n",
        version = env!("CARGO_PKG_VERSION"),
        gv = range(0, g.vertices.len()),
        gf = range(0, g.triangles.len()),
        ov = range(g.vertices.len(), o.vertices.len()),
        of = range(g.triangles.len(), o.triangles.len()),
    );
    let mut out = Vec::with_capacity(header.len() + 12 * vertices + 13 * faces);
    out.extend_from_slice(header.as_bytes());
    super::check_finite(mesh)?;
    for (_, m) in mesh.objects() {
        for v in &m.vertices {
            for x in v.to_array() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    let mut base = 0u32;
    for (_, m) in mesh.objects() {
        for t in &m.triangles {
            out.push(3);
            for i in t {
                // fits: the total vertex count was checked against i32::MAX
                out.extend_from_slice(&((i + base) as i32).to_le_bytes());
            }
        }
        base += m.vertices.len() as u32;
    }
    w.write_all(&out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::{small_mesh, written};
    use crate::mesh::TriMesh;
    use glam::Vec3;

    struct Ply {
        comments: Vec<String>,
        vertices: Vec<Vec3>,
        faces: Vec<[i32; 3]>,
    }

    /// A reader for exactly the layout the writer promises (and nothing else).
    fn parse(bytes: &[u8]) -> Ply {
        let end = b"end_header\n";
        let split = bytes
            .windows(end.len())
            .position(|w| w == end)
            .expect("end_header")
            + end.len();
        let header = std::str::from_utf8(&bytes[..split]).unwrap();
        let lines: Vec<&str> = header.lines().collect();
        assert_eq!(lines[0], "ply");
        assert_eq!(lines[1], "format binary_little_endian 1.0");
        let comments = lines
            .iter()
            .filter_map(|l| l.strip_prefix("comment "))
            .map(str::to_string)
            .collect();
        let rest: Vec<&str> = lines
            .iter()
            .copied()
            .filter(|l| !l.starts_with("comment"))
            .skip(2)
            .collect();
        let nv: usize = rest[0]
            .strip_prefix("element vertex ")
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(
            rest[1..4],
            ["property float x", "property float y", "property float z"]
        );
        let nf: usize = rest[4]
            .strip_prefix("element face ")
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(
            rest[5..],
            ["property list uchar int vertex_indices", "end_header"]
        );
        let body = &bytes[split..];
        assert_eq!(body.len(), 12 * nv + 13 * nf, "body length");
        let word = |o: usize| -> [u8; 4] { body[o..o + 4].try_into().unwrap() };
        let vertices = (0..nv)
            .map(|k| {
                let f = |j: usize| f32::from_le_bytes(word(12 * k + 4 * j));
                Vec3::new(f(0), f(1), f(2))
            })
            .collect();
        let faces = (0..nf)
            .map(|k| {
                let o = 12 * nv + 13 * k;
                assert_eq!(body[o], 3, "face {k} is not a triangle");
                std::array::from_fn(|j| i32::from_le_bytes(word(o + 1 + 4 * j)))
            })
            .collect();
        Ply {
            comments,
            vertices,
            faces,
        }
    }

    fn write(mesh: &TerrainMesh) -> Vec<u8> {
        written(write_ply, mesh)
    }

    #[test]
    fn ply_round_trips_vertices_bit_for_bit_and_faces_with_offset_indices() {
        let mesh = small_mesh();
        let (g, o) = (&mesh.ground, &mesh.overhangs);
        assert!(!g.triangles.is_empty() && !o.triangles.is_empty());
        let ply = parse(&write(&mesh));
        let expected: Vec<Vec3> = g.vertices.iter().chain(&o.vertices).copied().collect();
        assert_eq!(ply.vertices.len(), expected.len());
        for (a, b) in ply.vertices.iter().zip(&expected) {
            assert!(a.is_finite());
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits)
            );
        }
        assert_eq!(ply.faces.len(), mesh.triangle_count());
        let ng = g.vertices.len() as i32;
        for (f, t) in ply.faces.iter().zip(&g.triangles) {
            assert_eq!(*f, t.map(|i| i as i32));
        }
        for (f, t) in ply.faces[g.triangles.len()..].iter().zip(&o.triangles) {
            assert_eq!(*f, t.map(|i| i as i32 + ng));
            // overhang faces use only overhang vertices, with the same coordinates
            for (&k, &i) in f.iter().zip(t) {
                assert_eq!(ply.vertices[k as usize], o.vertices[i as usize]);
            }
        }
        let comments = ply.comments.join("\n");
        assert!(comments.contains(concat!("terraingen ", env!("CARGO_PKG_VERSION"))));
        assert!(
            comments.contains("metres") && comments.contains("+Z"),
            "{comments}"
        );
        let (nv, nf) = (expected.len(), ply.faces.len());
        assert!(
            comments.contains(&format!(
                "ground: vertices 0..={}, faces 0..={}",
                ng - 1,
                g.triangles.len() - 1
            )),
            "{comments}"
        );
        assert!(
            comments.contains(&format!(
                "overhangs: vertices {ng}..={}, faces {}..={}",
                nv - 1,
                g.triangles.len(),
                nf - 1
            )),
            "{comments}"
        );
    }

    #[test]
    fn ply_is_deterministic_and_handles_empty_overhangs() {
        let mesh = small_mesh();
        assert_eq!(write(&mesh), write(&mesh));
        let ground_only = TerrainMesh {
            ground: mesh.ground.clone(),
            overhangs: TriMesh::default(),
        };
        let ply = parse(&write(&ground_only));
        assert_eq!(ply.vertices.len(), mesh.ground.vertices.len());
        assert_eq!(ply.faces.len(), mesh.ground.triangles.len());
        assert!(ply
            .comments
            .iter()
            .any(|c| c == "overhangs: vertices none, faces none"));
        let empty = parse(&write(&TerrainMesh::default()));
        assert!(empty.vertices.is_empty() && empty.faces.is_empty());
    }

    #[test]
    fn ply_rejects_non_finite_vertices() {
        let mut mesh = small_mesh();
        mesh.ground.vertices[3].x = f32::INFINITY;
        let e = write_ply(&mut Vec::new(), &mesh).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("ground"), "{e}");
    }
}
