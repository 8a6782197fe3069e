//! Binary STL: one triangle soup, ground triangles first, then overhangs; metres, Z up.
//!
//! Layout: an 80-byte header (a space-padded description that never starts with `solid`, so
//! readers do not mistake the file for ASCII STL), the triangle count as a little-endian `u32`,
//! then 50 bytes per triangle: its unit normal and three vertices as little-endian `f32`
//! triples and a zero `u16` attribute. Vertices are listed counter-clockwise seen from outside
//! and the normal is computed from them, so winding and normal always agree. STL keeps no
//! object names and no shared vertices; the whole file is built in memory and written at once,
//! so the same terrain always gives the same bytes.

use std::io::Write;

use glam::Vec3;

use crate::mesh::TerrainMesh;

/// The fixed 80-byte header text (space padded).
pub const STL_HEADER: &str = "terraingen binary STL; metres; Z up; ground then overhangs";

/// Bytes per triangle record.
const RECORD: usize = 50;

/// Writes `mesh` as binary STL to `w`.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if the mesh has more than `u32::MAX`
/// triangles or a vertex coordinate that is not finite.
pub fn write_stl(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let count = u32::try_from(mesh.triangle_count()).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "too many triangles for STL (more than 2^32 - 1)",
        )
    })?;
    let mut out = Vec::with_capacity(84 + RECORD * count as usize);
    let mut header = [b' '; 80];
    header[..STL_HEADER.len()].copy_from_slice(STL_HEADER.as_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&count.to_le_bytes());
    super::check_finite(mesh)?;
    for (_, m) in mesh.objects() {
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.vertices[i as usize]);
            for v in [normal(a, b, c), a, b, c] {
                for x in v.to_array() {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            out.extend_from_slice(&0u16.to_le_bytes());
        }
    }
    w.write_all(&out)
}

/// The unit normal of the counter-clockwise triangle `a, b, c` (computed in `f64`; zero for a
/// degenerate triangle rather than NaN).
fn normal(a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    (b - a).cross(c - a).normalize_or_zero().as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::{small_mesh, written};
    use crate::mesh::TriMesh;

    /// A parsed STL triangle: normal, then three vertices.
    type Record = [Vec3; 4];

    fn parse(bytes: &[u8]) -> ([u8; 80], Vec<Record>) {
        assert!(bytes.len() >= 84);
        let header: [u8; 80] = bytes[..80].try_into().unwrap();
        let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
        assert_eq!(
            bytes.len(),
            84 + RECORD * n,
            "file length vs triangle count"
        );
        let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
        let records = (0..n)
            .map(|k| {
                let o = 84 + RECORD * k;
                assert_eq!(&bytes[o + 48..o + 50], &[0, 0], "attribute bytes");
                std::array::from_fn(|j| {
                    let p = o + 12 * j;
                    Vec3::new(f(p), f(p + 4), f(p + 8))
                })
            })
            .collect();
        (header, records)
    }

    fn write(mesh: &TerrainMesh) -> Vec<u8> {
        written(write_stl, mesh)
    }

    #[test]
    fn stl_round_trips_every_triangle_bit_for_bit_with_unit_normals_matching_the_winding() {
        let mesh = small_mesh();
        assert!(!mesh.ground.triangles.is_empty() && !mesh.overhangs.triangles.is_empty());
        let bytes = write(&mesh);
        let (header, records) = parse(&bytes);
        assert!(
            !header.starts_with(b"solid"),
            "readers would take it for ASCII"
        );
        assert!(header.starts_with(STL_HEADER.as_bytes()));
        assert_eq!(records.len(), mesh.triangle_count());
        let expected = mesh.objects().into_iter().flat_map(|(_, m)| {
            m.triangles
                .iter()
                .map(|t| t.map(|i| m.vertices[i as usize]))
        });
        for (r, tri) in records.iter().zip(expected) {
            for j in 0..3 {
                assert_eq!(
                    r[j + 1].to_array().map(f32::to_bits),
                    tri[j].to_array().map(f32::to_bits)
                );
            }
            let [n, a, b, c] = *r;
            assert!(n.is_finite() && a.is_finite() && b.is_finite() && c.is_finite());
            assert!((n.length() - 1.0).abs() < 1e-5, "normal {n} not unit");
            let cross = (b - a).cross(c - a);
            assert!(
                n.dot(cross.normalize()) > 0.999,
                "normal {n} vs winding {cross}"
            );
        }
    }

    #[test]
    fn stl_of_a_unit_cube_has_outward_axis_normals() {
        let cube = crate::mesh::solid_mesh(&crate::Solid::ground(crate::Shape::AxisBox {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        }));
        let mesh = TerrainMesh {
            ground: cube,
            overhangs: TriMesh::default(),
        };
        let (_, records) = parse(&write(&mesh));
        assert_eq!(records.len(), 12);
        for [n, a, b, c] in records {
            let centroid = (a + b + c) / 3.0;
            // outward: the normal points away from the cube's centre, along one axis
            assert!(
                n.dot(centroid - Vec3::splat(0.5)) > 0.0,
                "{n} at {centroid}"
            );
            assert_eq!(n.abs().max_element(), 1.0);
        }
    }

    #[test]
    fn stl_is_deterministic_and_handles_empty_meshes() {
        let mesh = small_mesh();
        assert_eq!(write(&mesh), write(&mesh));
        let ground_only = TerrainMesh {
            ground: mesh.ground.clone(),
            overhangs: TriMesh::default(),
        };
        let (_, records) = parse(&write(&ground_only));
        assert_eq!(records.len(), mesh.ground.triangles.len());
        let (header, records) = parse(&write(&TerrainMesh::default()));
        assert!(records.is_empty());
        assert!(!header.starts_with(b"solid"));
    }

    #[test]
    fn stl_rejects_non_finite_vertices() {
        let mut mesh = small_mesh();
        mesh.overhangs.vertices[0].z = f32::NAN;
        let e = write_stl(&mut Vec::new(), &mesh).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("overhangs"), "{e}");
    }
}
