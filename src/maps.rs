//! Rasters sampled exactly from a terrain's solids: the ground heightmap (floor), the ceiling
//! and clearance maps (a two-layer elevation map), and the occupancy voxel grid.
//!
//! Everything here is computed from vertical lines through the solids: for a point `(x, y)`,
//! [`vertical_extent`] gives the closed height interval where the line is inside a solid,
//! exactly (boxes, prisms with planar tops, triangulated heightfields, rotated cuboids). No
//! mesh and no ray-casting library is involved, so the maps agree with every export to float
//! precision.
//!
//! Conventions, shared by the `.npy` exports:
//! - 2D maps are row-major `[iy][ix]`: `data[iy * nx + ix]` is the value at the centre of
//!   cell `(ix, iy)`, `x = origin.x + (ix + 0.5) · resolution`, `y = origin.y + (iy + 0.5) ·
//!   resolution` (row 0 is the minimum y). The origin is the terrain's minimum corner (0, 0).
//!   When the resolution does not divide the extent, the last column (row) reaches past the
//!   terrain's edge and is sampled at the edge.
//! - The voxel grid is `[ix][iy][iz]`: `data[(ix * ny + iy) * nz + iz]` is 1 when the centre of
//!   voxel `(ix, iy, iz)` lies inside (or on the surface of) any solid; its minimum corner is
//!   `origin` (the terrain's minimum corner at the ground's bottom height).

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::geometry::tolerance::CELL_SNAP;
pub use crate::index::{vertical_extent, SolidIndex, MAX_INDEX_ENTRIES};
use crate::terrain::Terrain;

/// Most cells a 2D map or voxel grid may have (keeps a typo in a resolution from allocating
/// all memory): 400 million, 1.6 GB for one `f32` map.
pub const MAX_RASTER_CELLS: usize = 400_000_000;

/// A row-major 2D raster over the terrain (see the module docs for the layout).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridMap {
    /// World x, y of the raster's minimum corner.
    pub origin: Vec2,
    /// Cell edge length, metres.
    pub resolution: f32,
    /// Cells along x (columns).
    pub nx: usize,
    /// Cells along y (rows).
    pub ny: usize,
    /// Values, `data[iy * nx + ix]`.
    #[serde(skip)]
    pub data: Vec<f32>,
}

impl GridMap {
    /// World x, y of the centre of cell `(ix, iy)`.
    pub fn cell_center(&self, ix: usize, iy: usize) -> Vec2 {
        self.origin + (Vec2::new(ix as f32, iy as f32) + 0.5) * self.resolution
    }

    /// Value of cell `(ix, iy)`.
    pub fn get(&self, ix: usize, iy: usize) -> f32 {
        self.data[iy * self.nx + ix]
    }

    /// Value of the cell holding world point `p`, or `None` outside the raster.
    pub fn sample(&self, p: Vec2) -> Option<f32> {
        let q = (p - self.origin) / self.resolution;
        if q.x < 0.0 || q.y < 0.0 {
            return None;
        }
        let (ix, iy) = (q.x as usize, q.y as usize);
        (ix < self.nx && iy < self.ny).then(|| self.get(ix, iy))
    }

    /// Smallest and largest finite value.
    pub fn finite_range(&self) -> Option<(f32, f32)> {
        self.data
            .iter()
            .filter(|v| v.is_finite())
            .fold(None, |r, &v| {
                Some(r.map_or((v, v), |(lo, hi): (f32, f32)| (lo.min(v), hi.max(v))))
            })
    }
}

/// Checks `r` (a cell or voxel edge, named `field` in errors) and returns the cells per axis
/// for `lengths` metres ([`cells_for`]); their product must be at most [`MAX_RASTER_CELLS`],
/// checked before anything is allocated.
fn raster_dims<const N: usize>(field: &str, r: f32, lengths: [f32; N]) -> Result<[usize; N]> {
    if !(r.is_finite() && r > 0.0) {
        return Err(Error::config(
            field,
            r,
            "a finite number of metres greater than 0",
        ));
    }
    let per_axis = lengths.map(|len| ((len / r) - CELL_SNAP).ceil().max(1.0) as f64);
    let cells: f64 = per_axis.iter().product();
    if cells.is_nan() || cells > MAX_RASTER_CELLS as f64 {
        let shape: Vec<String> = per_axis.iter().map(|n| format!("{n:.0}")).collect();
        return Err(Error::too_large(
            field,
            r,
            format!("{cells:.0} cells ({})", shape.join(" x ")),
            format!("{MAX_RASTER_CELLS} cells"),
        ));
    }
    Ok(lengths.map(|len| cells_for(len, r)))
}

/// Cells needed to cover `len` metres at `res` (the last one may stick out; its sample point is
/// clamped onto the terrain).
fn cells_for(len: f32, res: f32) -> usize {
    ((len / res) - CELL_SNAP).ceil().max(1.0) as usize
}

/// The two-layer elevation map: the ground's top (floor) and the lowest overhang above it
/// (ceiling), sampled at cell centres.
#[derive(Debug, Clone, PartialEq)]
pub struct ElevationMap {
    /// Height of the ground's top surface, ignoring overhangs.
    pub floor: GridMap,
    /// Height of the lowest overhang bottom above the floor; `+∞` where nothing hangs above.
    pub ceiling: GridMap,
}

impl ElevationMap {
    /// Samples `terrain` at `resolution` metres (in parallel; the result does not depend on the
    /// thread count).
    pub fn new(terrain: &Terrain, resolution: f32) -> Result<ElevationMap> {
        let ext = terrain.extent();
        let [nx, ny] = raster_dims("resolution", resolution, [ext.x, ext.y])?;
        let index = SolidIndex::new(terrain);
        let blank = GridMap {
            origin: Vec2::ZERO,
            resolution,
            nx,
            ny,
            data: Vec::new(),
        };
        let rows: Vec<(Vec<f32>, Vec<f32>)> = (0..ny)
            .into_par_iter()
            .map(|iy| {
                let mut floor = Vec::with_capacity(nx);
                let mut ceil = Vec::with_capacity(nx);
                for ix in 0..nx {
                    let p = blank.cell_center(ix, iy).min(ext);
                    let f = index.floor(p).unwrap_or(terrain.bottom);
                    floor.push(f);
                    ceil.push(index.ceiling(p, f));
                }
                (floor, ceil)
            })
            .collect();
        let mut floor = blank.clone();
        let mut ceiling = blank;
        for (f, c) in rows {
            floor.data.extend(f);
            ceiling.data.extend(c);
        }
        Ok(ElevationMap { floor, ceiling })
    }

    /// Free height between floor and ceiling per cell (`+∞` where nothing hangs above).
    pub fn clearance(&self) -> GridMap {
        GridMap {
            data: self
                .floor
                .data
                .iter()
                .zip(&self.ceiling.data)
                .map(|(f, c)| c - f)
                .collect(),
            ..self.floor.clone()
        }
    }
}

/// An occupancy voxel grid of a terrain (see the module docs for the layout).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VoxelGrid {
    /// World position of the grid's minimum corner.
    pub origin: Vec3,
    /// Voxel edge length, metres.
    pub size: f32,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// 1 = occupied, 0 = free; `data[(ix * ny + iy) * nz + iz]`.
    #[serde(skip)]
    pub data: Vec<u8>,
}

impl VoxelGrid {
    /// Voxelises all solids of `terrain` with voxels of edge `size`, from the ground's bottom
    /// to the top of the highest solid.
    pub fn new(terrain: &Terrain, size: f32) -> Result<VoxelGrid> {
        let ext = terrain.extent();
        let b = terrain.bounds();
        let z0 = terrain.bottom.min(b.min.z);
        let height = (b.max.z - z0).max(size);
        let dims = raster_dims("voxel_size", size, [ext.x, ext.y, height])?;
        let origin = Vec3::new(0.0, 0.0, z0);
        let index = SolidIndex::new(terrain);
        let [_, ny, nz] = dims;
        let mut data = vec![0u8; dims[0] * ny * nz];
        data.par_chunks_mut(ny * nz)
            .enumerate()
            .for_each(|(ix, plane)| {
                for iy in 0..ny {
                    let p = (Vec2::new(ix as f32 + 0.5, iy as f32 + 0.5) * size).min(ext);
                    let col = &mut plane[iy * nz..(iy + 1) * nz];
                    index.column(p, |_, lo, hi| {
                        // voxel centres z0 + (iz + 0.5)·size within [lo, hi]
                        let first = ((lo - z0) / size - 0.5).ceil().max(0.0) as usize;
                        let last = ((hi - z0) / size - 0.5).floor();
                        if last < 0.0 {
                            return;
                        }
                        let last = (last as usize).min(nz - 1);
                        if first <= last {
                            col[first..=last].fill(1);
                        }
                    });
                }
            });
        Ok(VoxelGrid {
            origin,
            size,
            dims,
            data,
        })
    }

    /// Whether voxel `(ix, iy, iz)` is occupied.
    pub fn get(&self, ix: usize, iy: usize, iz: usize) -> bool {
        let [_, ny, nz] = self.dims;
        self.data[(ix * ny + iy) * nz + iz] != 0
    }

    /// World position of the centre of voxel `(ix, iy, iz)`.
    pub fn voxel_center(&self, ix: usize, iy: usize, iz: usize) -> Vec3 {
        self.origin + (Vec3::new(ix as f32, iy as f32, iz as f32) + 0.5) * self.size
    }

    /// Number of occupied voxels.
    pub fn occupied(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solid::Shape;
    use glam::Quat;

    #[test]
    fn vertical_extent_of_each_shape() {
        let b = Shape::AxisBox {
            min: Vec3::new(0.0, 0.0, -0.5),
            max: Vec3::new(1.0, 1.0, 0.2),
        };
        assert_eq!(vertical_extent(&b, Vec2::new(0.5, 1.0)), Some((-0.5, 0.2)));
        assert_eq!(vertical_extent(&b, Vec2::new(1.01, 0.5)), None);
        let ramp = Shape::Prism {
            footprint: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(2.0, 0.0),
                Vec2::new(2.0, 2.0),
                Vec2::new(0.0, 2.0),
            ],
            top: vec![0.0, 1.0, 1.0, 0.0],
            bottom: -0.5,
        };
        let (lo, hi) = vertical_extent(&ramp, Vec2::new(0.5, 1.7)).unwrap();
        assert_eq!(lo, -0.5);
        assert!((hi - 0.25).abs() < 1e-6, "{hi}");
        assert!(vertical_extent(&ramp, Vec2::new(-0.1, 1.0)).is_none());
        let hf = Shape::Heightfield(
            crate::Heightfield::new(
                Vec2::ZERO,
                Vec2::splat(2.0),
                2,
                2,
                vec![0.0, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0],
                -0.5,
                false,
            )
            .unwrap(),
        );
        let (_, hi) = vertical_extent(&hf, Vec2::new(1.0, 1.0)).unwrap();
        assert!((hi - 0.4).abs() < 1e-6);
        let (_, hi) = vertical_extent(&hf, Vec2::new(0.5, 0.5)).unwrap();
        assert!((hi - 0.2).abs() < 1e-6, "{hi}");
        // a box tilted 45° about x: half-width 0.5, so at y = 0 the line crosses it over
        // ±0.5·√2 around the centre
        let c = Shape::Cuboid {
            center: Vec3::new(0.0, 0.0, 1.0),
            half_extents: Vec3::new(1.0, 0.5, 0.5),
            rotation: Quat::from_rotation_x(std::f32::consts::FRAC_PI_4),
        };
        let (lo, hi) = vertical_extent(&c, Vec2::ZERO).unwrap();
        let r = 0.5 * std::f32::consts::SQRT_2;
        assert!(
            (lo - (1.0 - r)).abs() < 1e-5 && (hi - (1.0 + r)).abs() < 1e-5,
            "{lo} {hi}"
        );
        assert!(vertical_extent(&c, Vec2::new(1.1, 0.0)).is_none());
        assert!(vertical_extent(&c, Vec2::new(0.0, 0.72)).is_none());
    }
}
