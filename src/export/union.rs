//! The union of a terrain's solids (cargo feature `union`): one closed, oriented 2-manifold
//! triangle mesh (`--formats union`, `S_union.obj`) and the signed distance to it on the voxel
//! grid (`--formats sdf`, `S_sdf.npy`), for consumers that need inside/outside tests, booleans
//! or distance fields. Every solid's own mesh is closed, but the concatenated meshes of the
//! other formats have coincident internal faces where solids touch, so whole-mesh
//! inside/outside tests on them are wrong; the union has none. The boolean is manifold-rust's
//! (a pure-Rust port of the Manifold kernel, exact on our meshes' shared coordinates).

use glam::Vec3;
use manifold_rust::manifold::Manifold;
use manifold_rust::types::{Error as ManifoldError, MeshGL64, OpType};
use parry3d::query::PointQuery;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::maps::VoxelGrid;
use crate::mesh::{solid_mesh, TriMesh};
use crate::terrain::Terrain;

/// The union of every solid of `terrain` as one closed manifold mesh (vertices welded, faces
/// counter-clockwise seen from outside). Fails with [`Error::Union`] if the boolean kernel
/// reports a problem (it names it).
pub fn union_mesh(terrain: &Terrain) -> Result<TriMesh> {
    let parts: Vec<Manifold> = terrain
        .solids()
        .par_iter()
        .map(|s| {
            let m = solid_mesh(s);
            let gl = MeshGL64 {
                num_prop: 3,
                vert_properties: m
                    .vertices
                    .iter()
                    .flat_map(|v| v.as_dvec3().to_array())
                    .collect(),
                tri_verts: m
                    .triangles
                    .iter()
                    .flatten()
                    .map(|&i| u64::from(i))
                    .collect(),
                ..MeshGL64::default()
            };
            Manifold::from_mesh_gl64(&gl)
        })
        .collect();
    for (k, p) in parts.iter().enumerate() {
        if p.status() != ManifoldError::NoError {
            return Err(Error::Union(format!("solid {k}: {:?}", p.status())));
        }
    }
    let u = Manifold::batch_boolean(&parts, OpType::Add);
    if u.status() != ManifoldError::NoError {
        return Err(Error::Union(format!("{:?}", u.status())));
    }
    let gl = u.get_mesh_gl64(-1);
    let n = gl.num_prop as usize;
    Ok(TriMesh {
        vertices: gl
            .vert_properties
            .chunks(n)
            .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
            .collect(),
        triangles: gl
            .tri_verts
            .chunks(3)
            .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
            .collect(),
    })
}

/// Signed distance, metres, from every voxel centre of `grid` to the surface of `union`:
/// negative inside a solid (where `grid` is occupied), positive outside; the layout of
/// [`VoxelGrid`] (`a[ix][iy][iz]`, centre `origin + (i + 0.5) · size`). Exact up to `f32`
/// rounding: the distance to the nearest triangle of the union (parry's point projection on a
/// triangle mesh), the sign from the solids themselves.
pub fn signed_distance(union: &TriMesh, grid: &VoxelGrid) -> Result<Vec<f32>> {
    let mesh = parry3d::shape::TriMesh::new(union.vertices.clone(), union.triangles.clone())
        .map_err(|e| Error::Union(format!("the union mesh: {e}")))?;
    let [_, ny, nz] = grid.dims;
    let mut out = vec![0.0f32; grid.data.len()];
    out.par_chunks_mut(ny * nz)
        .zip(grid.data.par_chunks(ny * nz))
        .enumerate()
        .for_each(|(ix, (slab, occupied))| {
            for (k, (d, &inside)) in slab.iter_mut().zip(occupied).enumerate() {
                let (iy, iz) = (k / nz, k % nz);
                let p =
                    grid.origin + (Vec3::new(ix as f32, iy as f32, iz as f32) + 0.5) * grid.size;
                let q = mesh.project_local_point(p, false).point;
                let dist = p.distance(q);
                *d = if inside != 0 { -dist } else { dist };
            }
        });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::terrain;
    use crate::maps::VoxelGrid;

    /// Each undirected edge of a closed 2-manifold is used by exactly two triangles, once in
    /// each direction.
    fn assert_closed_manifold(m: &TriMesh) {
        let mut edges = std::collections::BTreeMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a, b)).or_insert(0u32) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} has no twin");
        }
    }

    fn volume(m: &TriMesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn the_union_is_a_closed_manifold_with_the_solids_volume() {
        let t = terrain(4, 3);
        let u = union_mesh(&t).unwrap();
        assert_closed_manifold(&u);
        let solids: f64 = t.solids().iter().map(|s| s.shape.volume() as f64).sum();
        let v = volume(&u);
        assert!((v - solids).abs() < 1e-4 * solids, "{v} vs {solids}");
        // fewer triangles than the concatenated solids: the shared faces are gone
        let parts: usize = t
            .solids()
            .iter()
            .map(|s| solid_mesh(s).triangles.len())
            .sum();
        assert!(
            u.triangles.len() < parts,
            "{} vs {parts}",
            u.triangles.len()
        );
    }

    #[test]
    fn signed_distance_matches_parry_distances_to_the_solids_outside_and_is_negative_inside() {
        let t = terrain(3, 5);
        let u = union_mesh(&t).unwrap();
        let grid = VoxelGrid::new(&t, 0.2).unwrap();
        let sdf = signed_distance(&u, &grid).unwrap();
        let [nx, ny, nz] = grid.dims;
        assert_eq!(sdf.len(), nx * ny * nz);
        // each solid on its own, as parry sees its closed mesh
        let shapes: Vec<_> = t
            .solids()
            .iter()
            .map(|s| {
                let m = solid_mesh(s);
                parry3d::shape::TriMesh::new(m.vertices, m.triangles).unwrap()
            })
            .collect();
        let (mut outside, mut inside) = (0, 0);
        for ix in (0..nx).step_by(3) {
            for iy in (0..ny).step_by(3) {
                for iz in 0..nz {
                    let i = (ix * ny + iy) * nz + iz;
                    let p = grid.origin
                        + (Vec3::new(ix as f32, iy as f32, iz as f32) + 0.5) * grid.size;
                    let d = sdf[i];
                    if grid.data[i] != 0 {
                        assert!(d <= 0.0, "{p}: {d} inside");
                        inside += 1;
                    } else {
                        // outside the union: the distance to the nearest solid
                        let nearest = shapes
                            .iter()
                            .map(|s| s.distance_to_local_point(p, false))
                            .fold(f32::INFINITY, f32::min);
                        assert!((d - nearest).abs() < 1e-4, "{p}: {d} vs {nearest}");
                        outside += 1;
                    }
                }
            }
        }
        assert!(outside > 100 && inside > 100, "{outside} {inside}");
    }

    #[test]
    fn union_and_sdf_are_formats_with_their_layout_in_the_metadata() {
        use crate::export::bundle::{ExportOptions, Exporter, Format};
        let t = terrain(3, 2);
        let config = crate::Config {
            grid: (3, 3),
            ..crate::Config::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let opts = ExportOptions {
            voxel_size: 0.25,
            ..ExportOptions::default()
        };
        let ex = Exporter::new(&t, &config, opts).unwrap();
        let formats = Format::parse_list("union,sdf,meta").unwrap();
        let artifacts: Vec<_> = formats
            .iter()
            .flat_map(|f| f.artifacts())
            .copied()
            .collect();
        let files = ex.write(&artifacts, dir.path(), "t").unwrap();
        let names: Vec<&str> = files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(names, ["t_union.obj", "t_sdf.npy", "t.json"]);
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("t.json")).unwrap()).unwrap();
        let grid = VoxelGrid::new(&t, 0.25).unwrap();
        assert_eq!(meta["sdf"]["npy"], "t_sdf.npy");
        assert_eq!(meta["sdf"]["shape"], serde_json::json!(grid.dims));
        let npy = std::fs::read(dir.path().join("t_sdf.npy")).unwrap();
        let n: usize = grid.dims.iter().product();
        assert_eq!(npy.len() % 16, 0);
        assert!(npy.len() >= 4 * n + 10 && npy.len() < 4 * n + 256);
        let obj = std::fs::read_to_string(dir.path().join("t_union.obj")).unwrap();
        let u = union_mesh(&t).unwrap();
        assert_eq!(
            obj.lines().filter(|l| l.starts_with("v ")).count(),
            u.vertices.len()
        );
        assert_eq!(
            obj.lines().filter(|l| l.starts_with("f ")).count(),
            u.triangles.len()
        );
        // `all` leaves them out
        let all = Format::parse_list("all").unwrap();
        assert!(!all.contains(&Format::Union) && !all.contains(&Format::Sdf));
    }
}
