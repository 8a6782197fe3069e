//! Triangle meshes derived from solids.
//!
//! Every solid becomes a closed, consistently oriented (outward normals, counter-clockwise seen
//! from outside) triangle mesh whose vertices are welded within the solid. A [`TerrainMesh`]
//! holds one [`TriMesh`] for the ground and one for the overhangs.

use glam::Vec3;
use rayon::prelude::*;

use crate::solid::{Heightfield, Shape, Solid, Tag};

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Appends `other`, offsetting its indices.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    /// Signed volume enclosed (positive for outward-facing triangles).
    pub fn signed_volume(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum::<f64>() as f32
    }

    /// Area of triangle `k`.
    pub fn triangle_area(&self, k: usize) -> f32 {
        let [a, b, c] = self.triangles[k].map(|i| self.vertices[i as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32) {
        self.triangles.push([a, b, c]);
        self.triangles.push([a, c, d]);
    }
}

/// A terrain's meshes, one per tag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TerrainMesh {
    /// All ground solids.
    pub ground: TriMesh,
    /// All overhang solids.
    pub overhangs: TriMesh,
}

impl TerrainMesh {
    /// Total triangle count.
    pub fn triangle_count(&self) -> usize {
        self.ground.triangles.len() + self.overhangs.triangles.len()
    }

    /// The meshes with their object names, in export order.
    pub fn objects(&self) -> [(&'static str, &TriMesh); 2] {
        [("ground", &self.ground), ("overhangs", &self.overhangs)]
    }
}

/// Meshes `solids` into one mesh per tag (in parallel; the result does not depend on the
/// thread count). [`crate::Terrain::to_mesh`] calls this on a terrain's solids.
pub fn tagged_meshes(solids: &[Solid]) -> TerrainMesh {
    let meshes: Vec<(Tag, TriMesh)> = solids.par_iter().map(|s| (s.tag, solid_mesh(s))).collect();
    let mut out = TerrainMesh::default();
    for (tag, m) in &meshes {
        match tag {
            Tag::Ground => out.ground.append(m),
            Tag::Overhang => out.overhangs.append(m),
        }
    }
    out
}

/// The closed mesh of one solid.
pub fn solid_mesh(solid: &Solid) -> TriMesh {
    match &solid.shape {
        Shape::AxisBox { min, max } => box_mesh(std::array::from_fn(|k| {
            Vec3::new(
                if k & 1 != 0 { max.x } else { min.x },
                if k & 2 != 0 { max.y } else { min.y },
                if k & 4 != 0 { max.z } else { min.z },
            )
        })),
        Shape::Cuboid {
            center,
            half_extents,
            rotation,
        } => box_mesh(Shape::cuboid_corners(*center, *half_extents, *rotation)),
        Shape::Prism {
            footprint,
            top,
            bottom,
        } => {
            let n = footprint.len() as u32;
            let mut m = TriMesh::default();
            m.vertices
                .extend(footprint.iter().map(|p| p.extend(*bottom)));
            m.vertices
                .extend(footprint.iter().zip(top).map(|(p, z)| p.extend(*z)));
            for i in 1..n - 1 {
                m.triangles.push([0, i + 1, i]); // bottom, facing down
                m.triangles.push([n, n + i, n + i + 1]); // top, facing up
            }
            for i in 0..n {
                let j = (i + 1) % n;
                m.quad(i, j, n + j, n + i);
            }
            m
        }
        Shape::Heightfield(hf) => heightfield_mesh(hf),
    }
}

/// A box from its corners (bit 0: +x, bit 1: +y, bit 2: +z).
fn box_mesh(corners: [Vec3; 8]) -> TriMesh {
    let mut m = TriMesh {
        vertices: corners.to_vec(),
        triangles: Vec::with_capacity(12),
    };
    // faces counter-clockwise from outside
    m.quad(0, 2, 3, 1); // -z
    m.quad(4, 5, 7, 6); // +z
    m.quad(0, 1, 5, 4); // -y
    m.quad(2, 6, 7, 3); // +y
    m.quad(0, 4, 6, 2); // -x
    m.quad(1, 3, 7, 5); // +x
    m
}

fn heightfield_mesh(hf: &Heightfield) -> TriMesh {
    let (nx, ny, bottom) = (hf.nx(), hf.ny(), hf.bottom());
    let w = nx + 1;
    let xy = |i: usize, j: usize| hf.point(i, j);
    let mut m = TriMesh::default();
    for j in 0..=ny {
        for i in 0..=nx {
            m.vertices.push(hf.vertex(i, j));
        }
    }
    let top = |i: usize, j: usize| (j * w + i) as u32;
    for j in 0..ny {
        for i in 0..nx {
            for t in hf.cell_triangles(i, j) {
                m.triangles.push(t.map(|(a, b)| top(a, b)));
            }
        }
    }
    // the boundary of the top grid, counter-clockwise seen from above
    let mut ring: Vec<(usize, usize)> = Vec::new();
    ring.extend((0..nx).map(|i| (i, 0)));
    ring.extend((0..ny).map(|j| (nx, j)));
    ring.extend((1..=nx).rev().map(|i| (i, ny)));
    ring.extend((1..=ny).rev().map(|j| (0, j)));
    let base = m.vertices.len() as u32;
    for &(i, j) in &ring {
        m.vertices.push(xy(i, j).extend(bottom));
    }
    let centre = m.vertices.len() as u32;
    m.vertices
        .push(((hf.min() + hf.max()) * 0.5).extend(bottom));
    let r = ring.len() as u32;
    for k in 0..r {
        let l = (k + 1) % r;
        let (ti, tj) = ring[k as usize];
        let (ui, uj) = ring[l as usize];
        // side wall between the top boundary and the bottom ring
        m.quad(base + k, base + l, top(ui, uj), top(ti, tj));
        // bottom fan, facing down
        m.triangles.push([centre, base + l, base + k]);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec2};
    use std::collections::HashMap;

    /// Every edge used exactly twice, once in each direction: closed and consistently oriented.
    pub(crate) fn assert_closed(m: &TriMesh) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a, b)).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}->{b} used {n} times");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}->{b} has no twin");
        }
    }

    #[test]
    fn every_shape_is_closed_outward_and_has_the_right_volume() {
        let shapes = [
            Shape::Cuboid {
                center: Vec3::new(1.0, 2.0, 3.0),
                half_extents: Vec3::new(0.5, 1.0, 0.25),
                rotation: Quat::from_rotation_z(0.3) * Quat::from_rotation_x(0.4),
            },
            Shape::Prism {
                footprint: vec![
                    Vec2::ZERO,
                    Vec2::new(2.0, 0.0),
                    Vec2::new(2.0, 2.0),
                    Vec2::new(0.0, 2.0),
                ],
                top: vec![0.0, 1.0, 1.0, 0.0],
                bottom: -0.5,
            },
        ];
        let heightfields = [false, true].map(|flipped| {
            Shape::Heightfield(
                Heightfield::new(
                    Vec2::new(2.0, 0.0),
                    Vec2::new(4.0, 1.5),
                    4,
                    3,
                    (0..20).map(|k| (k % 3) as f32 * 0.05).collect(),
                    -0.5,
                    flipped,
                )
                .unwrap(),
            )
        });
        for shape in shapes.into_iter().chain(heightfields) {
            let m = solid_mesh(&Solid::ground(shape.clone()));
            assert_closed(&m);
            let v = m.signed_volume();
            assert!(
                (v - shape.volume()).abs() < 1e-3 * v.abs().max(1.0),
                "{v} vs {}",
                shape.volume()
            );
            assert!(v > 0.0);
            for k in 0..m.triangles.len() {
                assert!(m.triangle_area(k) > 1e-6);
            }
        }
    }
}
