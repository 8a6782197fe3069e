//! Solids: the canonical geometry of a terrain.
//!
//! A terrain is a list of closed, non-overlapping solids, each tagged [`Tag::Ground`] or
//! [`Tag::Overhang`]. Meshes, exports, voxel grids and physics colliders are all derived from
//! these. Coordinates are metres, Z up, in `f32` glam types (the types parry3d and rapier3d use
//! at their boundary).

use glam::{Quat, Vec2, Vec3};
use serde::Serialize;

/// What a solid is part of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tag {
    /// Walkable ground (tiles).
    Ground,
    /// Something hanging above the ground.
    Overhang,
}

/// The shape of one solid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Shape {
    /// An axis-aligned box given by its corners (ground blocks), so that neighbouring boxes
    /// share bit-identical faces.
    AxisBox {
        /// Minimum corner.
        min: Vec3,
        /// Maximum corner.
        max: Vec3,
    },
    /// A rotated box (overhangs).
    Cuboid {
        /// Centre.
        center: Vec3,
        /// Half extents along the box's own axes.
        half_extents: Vec3,
        /// Orientation.
        rotation: Quat,
    },
    /// A vertical prism over a convex footprint with a planar, possibly sloped, top
    /// (ramps, wedges).
    Prism {
        /// Footprint vertices, counter-clockwise seen from above.
        footprint: Vec<Vec2>,
        /// Top height above each footprint vertex.
        top: Vec<f32>,
        /// Height of the flat bottom.
        bottom: f32,
    },
    /// A block whose top is a triangulated height grid (rough ground): `(nx + 1) × (ny + 1)`
    /// vertex heights, row-major, over the rectangle `[min, max]`; each cell is split along its
    /// (i, j)–(i+1, j+1) diagonal, or along (i+1, j)–(i, j+1) when `flipped`.
    Heightfield {
        /// Minimum x, y corner.
        min: Vec2,
        /// Maximum x, y corner.
        max: Vec2,
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Vertex heights.
        heights: Vec<f32>,
        /// Height of the flat bottom.
        bottom: f32,
        /// Which diagonal splits the cells.
        flipped: bool,
    },
}

/// Position of vertex `(i, j)` of a heightfield over `[min, max]` with `nx × ny` cells. The
/// boundary vertices are exactly `min` and `max`, so neighbouring solids share their edges.
pub fn grid_point(min: Vec2, max: Vec2, nx: usize, ny: usize, i: usize, j: usize) -> Vec2 {
    let at = |lo: f32, hi: f32, k: usize, n: usize| {
        if k == n {
            hi
        } else {
            lo + (hi - lo) * (k as f32 / n as f32)
        }
    };
    Vec2::new(at(min.x, max.x, i, nx), at(min.y, max.y, j, ny))
}

/// The two triangles of heightfield cell `(i, j)` as vertex `(i, j)` pairs, counter-clockwise
/// seen from above.
pub fn cell_triangles(i: usize, j: usize, flipped: bool) -> [[(usize, usize); 3]; 2] {
    let (a, b, c, d) = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1));
    if flipped {
        [[a, b, d], [b, c, d]]
    } else {
        [[a, b, c], [a, c, d]]
    }
}

/// A closed solid with its tag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solid {
    /// Ground or overhang.
    pub tag: Tag,
    /// Geometry.
    pub shape: Shape,
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (grows with [`Aabb::union`]).
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Smallest box holding both.
    pub fn union(self, o: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
}

impl Shape {
    /// The eight corners of a cuboid (bit 0: +x, bit 1: +y, bit 2: +z in its own frame).
    pub fn cuboid_corners(center: Vec3, half: Vec3, rotation: Quat) -> [Vec3; 8] {
        std::array::from_fn(|k| {
            let s = Vec3::new(
                if k & 1 != 0 { 1.0 } else { -1.0 },
                if k & 2 != 0 { 1.0 } else { -1.0 },
                if k & 4 != 0 { 1.0 } else { -1.0 },
            );
            center + rotation * (s * half)
        })
    }

    /// Bounding box.
    pub fn aabb(&self) -> Aabb {
        match self {
            Shape::AxisBox { min, max } => Aabb {
                min: *min,
                max: *max,
            },
            Shape::Cuboid {
                center,
                half_extents,
                rotation,
            } => Shape::cuboid_corners(*center, *half_extents, *rotation)
                .iter()
                .fold(Aabb::EMPTY, |b, p| b.union(Aabb { min: *p, max: *p })),
            Shape::Prism {
                footprint,
                top,
                bottom,
            } => {
                let (lo, hi) = crate::geometry::bounds(footprint);
                let ztop = top.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                Aabb {
                    min: lo.extend(*bottom),
                    max: hi.extend(ztop),
                }
            }
            Shape::Heightfield {
                min,
                max,
                heights,
                bottom,
                ..
            } => {
                let ztop = heights.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                Aabb {
                    min: min.extend(*bottom),
                    max: max.extend(ztop),
                }
            }
        }
    }

    /// Volume in cubic metres.
    pub fn volume(&self) -> f32 {
        match self {
            Shape::AxisBox { min, max } => (*max - *min).element_product(),
            Shape::Cuboid { half_extents, .. } => {
                8.0 * half_extents.x * half_extents.y * half_extents.z
            }
            Shape::Prism {
                footprint,
                top,
                bottom,
            } => {
                // fan triangulation from vertex 0: area times mean height of each triangle
                (1..footprint.len() - 1)
                    .map(|i| {
                        let (a, b, c) = (footprint[0], footprint[i], footprint[i + 1]);
                        let area = 0.5 * (b - a).perp_dot(c - a);
                        area * ((top[0] + top[i] + top[i + 1]) / 3.0 - bottom)
                    })
                    .sum()
            }
            Shape::Heightfield {
                min,
                max,
                nx,
                ny,
                heights,
                bottom,
                flipped,
            } => {
                let w = nx + 1;
                let cell = (*max - *min) / Vec2::new(*nx as f32, *ny as f32);
                let tri = 0.5 * cell.x * cell.y;
                let mut v = 0.0;
                for j in 0..*ny {
                    for i in 0..*nx {
                        for t in cell_triangles(i, j, *flipped) {
                            let mean = t
                                .iter()
                                .map(|&(a, b)| heights[b * w + a] - bottom)
                                .sum::<f32>()
                                / 3.0;
                            v += tri * mean;
                        }
                    }
                }
                v
            }
        }
    }
}

impl Solid {
    /// Bytes the solid takes, itself and the vertex data it owns.
    pub fn heap_bytes(&self) -> u64 {
        let owned = match &self.shape {
            Shape::AxisBox { .. } | Shape::Cuboid { .. } => 0,
            Shape::Prism { footprint, top, .. } => footprint.len() * 8 + top.len() * 4,
            Shape::Heightfield { heights, .. } => heights.len() * 4,
        };
        (std::mem::size_of::<Solid>() + owned) as u64
    }

    /// A ground solid.
    pub fn ground(shape: Shape) -> Solid {
        Solid {
            tag: Tag::Ground,
            shape,
        }
    }
}
