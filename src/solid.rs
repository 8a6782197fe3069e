//! Solids: the canonical geometry of a terrain.
//!
//! A terrain is a list of closed, non-overlapping solids, each tagged [`Tag::Ground`] or
//! [`Tag::Overhang`]. Meshes, exports, voxel grids and physics colliders are all derived from
//! these. Coordinates are metres, Z up, in `f32` glam types (the types parry3d and rapier3d use
//! at their boundary).

use glam::{Quat, Vec2, Vec3};
use serde::ser::SerializeStructVariant as _;
use serde::Serialize;

mod heightfield;

pub use heightfield::{Heightfield, HeightfieldError};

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
#[derive(Debug, Clone, PartialEq)]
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
    /// A block whose top is a triangulated height grid (rough ground); see [`Heightfield`]
    /// for its layout and invariants.
    ///
    /// Serialised exactly as the struct variant it replaced (`{"Heightfield": {"min": ..,
    /// "max": .., "nx": .., "ny": .., "heights": .., "bottom": .., "flipped": ..}}` in JSON).
    Heightfield(Heightfield),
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
            Shape::Heightfield(hf) => Aabb {
                min: hf.min().extend(hf.bottom()),
                max: hf.max().extend(hf.highest()),
            },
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
            Shape::Heightfield(hf) => hf.volume(),
        }
    }
}

impl Solid {
    /// Bytes the solid takes, itself and the vertex data it owns.
    pub fn heap_bytes(&self) -> u64 {
        let owned = match &self.shape {
            Shape::AxisBox { .. } | Shape::Cuboid { .. } => 0,
            Shape::Prism { footprint, top, .. } => footprint.len() * 8 + top.len() * 4,
            Shape::Heightfield(hf) => hf.heights().len() * 4,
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

/// Written by hand so that [`Shape::Heightfield`] keeps the form of the struct variant it
/// was before [`Heightfield`] existed: the same bytes in every serde format.
impl Serialize for Shape {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Shape::AxisBox { min, max } => {
                let mut v = serializer.serialize_struct_variant("Shape", 0, "AxisBox", 2)?;
                v.serialize_field("min", min)?;
                v.serialize_field("max", max)?;
                v.end()
            }
            Shape::Cuboid {
                center,
                half_extents,
                rotation,
            } => {
                let mut v = serializer.serialize_struct_variant("Shape", 1, "Cuboid", 3)?;
                v.serialize_field("center", center)?;
                v.serialize_field("half_extents", half_extents)?;
                v.serialize_field("rotation", rotation)?;
                v.end()
            }
            Shape::Prism {
                footprint,
                top,
                bottom,
            } => {
                let mut v = serializer.serialize_struct_variant("Shape", 2, "Prism", 3)?;
                v.serialize_field("footprint", footprint)?;
                v.serialize_field("top", top)?;
                v.serialize_field("bottom", bottom)?;
                v.end()
            }
            Shape::Heightfield(hf) => {
                let mut v = serializer.serialize_struct_variant("Shape", 3, "Heightfield", 7)?;
                v.serialize_field("min", &hf.min())?;
                v.serialize_field("max", &hf.max())?;
                v.serialize_field("nx", &hf.nx())?;
                v.serialize_field("ny", &hf.ny())?;
                v.serialize_field("heights", hf.heights())?;
                v.serialize_field("bottom", &hf.bottom())?;
                v.serialize_field("flipped", &hf.flipped())?;
                v.end()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shape enum as it was derived before [`Heightfield`]: the reference form.
    #[derive(Serialize)]
    #[serde(rename = "Shape")]
    enum OldShape {
        AxisBox {
            min: Vec3,
            max: Vec3,
        },
        Cuboid {
            center: Vec3,
            half_extents: Vec3,
            rotation: Quat,
        },
        Prism {
            footprint: Vec<Vec2>,
            top: Vec<f32>,
            bottom: f32,
        },
        Heightfield {
            min: Vec2,
            max: Vec2,
            nx: usize,
            ny: usize,
            heights: Vec<f32>,
            bottom: f32,
            flipped: bool,
        },
    }

    #[derive(Serialize)]
    #[serde(rename = "Solid")]
    struct OldSolid {
        tag: Tag,
        shape: OldShape,
    }

    fn old(s: &Shape) -> OldShape {
        match s.clone() {
            Shape::AxisBox { min, max } => OldShape::AxisBox { min, max },
            Shape::Cuboid {
                center,
                half_extents,
                rotation,
            } => OldShape::Cuboid {
                center,
                half_extents,
                rotation,
            },
            Shape::Prism {
                footprint,
                top,
                bottom,
            } => OldShape::Prism {
                footprint,
                top,
                bottom,
            },
            Shape::Heightfield(hf) => OldShape::Heightfield {
                min: hf.min(),
                max: hf.max(),
                nx: hf.nx(),
                ny: hf.ny(),
                heights: hf.heights().to_vec(),
                bottom: hf.bottom(),
                flipped: hf.flipped(),
            },
        }
    }

    /// A generated terrain (every ground solid kind, rotated boxes on top) serialises to the
    /// same JSON and RON bytes as with the derived struct variant.
    #[test]
    fn serialised_solids_are_byte_identical_to_the_struct_variant() {
        let library = crate::TileLibrary::default();
        let config = crate::Config {
            grid: (8, 8),
            ..crate::Config::default()
        };
        let terrain = crate::generate(&library, &config, 11).unwrap();
        let kinds = |f: fn(&Shape) -> bool| terrain.solids().iter().filter(|s| f(&s.shape)).count();
        assert!(kinds(|s| matches!(s, Shape::Heightfield(_))) > 0);
        assert!(kinds(|s| matches!(s, Shape::Prism { .. })) > 0);
        assert!(kinds(|s| matches!(s, Shape::Cuboid { .. })) > 0);
        let olds: Vec<OldSolid> = terrain
            .solids()
            .iter()
            .map(|s| OldSolid {
                tag: s.tag,
                shape: old(&s.shape),
            })
            .collect();
        assert_eq!(
            serde_json::to_string(terrain.solids()).unwrap(),
            serde_json::to_string(&olds).unwrap()
        );
        assert_eq!(
            ron::to_string(terrain.solids()).unwrap(),
            ron::to_string(&olds).unwrap()
        );
        let pretty = ron::ser::PrettyConfig::new().struct_names(true);
        assert_eq!(
            ron::ser::to_string_pretty(terrain.solids(), pretty.clone()).unwrap(),
            ron::ser::to_string_pretty(&olds, pretty).unwrap()
        );
    }
}
