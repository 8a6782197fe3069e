//! The metadata JSON written beside a terrain's files: what produced it (seed, full config,
//! crate version), what it contains (tile names per cell, overhangs, spawn and goal points,
//! bounds) and how to read the rasters (origin, resolution, axis order, PNG height encoding),
//! plus the list of files written with their sizes.

use glam::{Vec2, Vec3};
use serde::Serialize;

use super::bundle::{Artifact, ExportOptions, Exporter, WrittenFile};
use super::raster::png_encoding;
use crate::config::Config;
use crate::error::Result;
use crate::terrain::{Overhang, TerrainStats};

/// Format identifier of the metadata document.
pub const SCHEMA: &str = "terraingen.terrain/1";

/// The metadata document.
#[derive(Debug, Clone, Serialize)]
pub struct Metadata<'a> {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// `terraingen`.
    pub generator: &'static str,
    /// Crate version that wrote it.
    pub version: &'static str,
    /// The terrain's seed.
    pub seed: u64,
    /// Units and axes of every coordinate in this document and the files.
    pub frame: Frame,
    /// Axis-aligned bounds of all solids.
    pub bounds: [Vec3; 2],
    /// The full config the terrain was generated with.
    pub config: &'a Config,
    /// Resolutions and options the files were written with.
    pub export_options: ExportOptions,
    /// The tile grid.
    pub grid: GridInfo<'a>,
    /// The spawn area, minimum and maximum x, y corner.
    pub spawn_area: [Vec2; 2],
    /// Spawn points on flat ground with room to stand (x, y, ground z).
    pub spawns: Vec<Vec3>,
    /// Goal points, same test, in the east column of tiles.
    pub goals: Vec<Vec3>,
    /// The overhangs as placed.
    pub overhangs: &'a [Overhang],
    /// Generation counters.
    pub stats: TerrainStats,
    /// How to read the heightmap files, if written.
    pub heightmap: Option<MapInfo>,
    /// How to read the clearance map, if written.
    pub clearance: Option<MapInfo>,
    /// How to read the voxel grid, if written.
    pub voxels: Option<VoxelInfo>,
    /// Files written with this document (file names relative to its folder).
    pub files: Vec<WrittenFile>,
}

/// Units and axes.
#[derive(Debug, Clone, Serialize)]
pub struct Frame {
    /// `metres`.
    pub units: &'static str,
    /// `+z` (x east, y north).
    pub up: &'static str,
    /// Where (0, 0, 0) is.
    pub origin: &'static str,
    /// How rotations are written.
    pub rotations: &'static str,
}

/// The tile grid in the metadata.
#[derive(Debug, Clone, Serialize)]
pub struct GridInfo<'a> {
    /// Tiles along x.
    pub width: usize,
    /// Tiles along y.
    pub height: usize,
    /// Tile edge, metres.
    pub tile_size: f32,
    /// Tile names, `names[y][x]` (row 0 is the minimum y).
    pub names: Vec<&'a [String]>,
}

/// Layout of a 2D map file.
#[derive(Debug, Clone, Serialize)]
pub struct MapInfo {
    /// The `.npy` file.
    pub npy: Option<String>,
    /// The 16-bit `.png` file (heightmap only).
    pub png: Option<String>,
    /// `float32`.
    pub dtype: &'static str,
    /// `[ny, nx]`.
    pub shape: [usize; 2],
    /// Index order and where each value is sampled.
    pub layout: &'static str,
    /// World x, y of the minimum corner of cell (0, 0).
    pub origin: Vec2,
    /// Cell size, metres.
    pub resolution: f32,
    /// Smallest and largest finite value, metres.
    pub range: Option<(f32, f32)>,
    /// What a missing value means.
    pub note: &'static str,
    /// PNG decoding: height = `png_offset + value · png_scale` metres.
    pub png_offset: Option<f64>,
    /// See `png_offset`.
    pub png_scale: Option<f64>,
    /// PNG row order.
    pub png_layout: Option<&'static str>,
}

/// Layout of the voxel file.
#[derive(Debug, Clone, Serialize)]
pub struct VoxelInfo {
    /// The `.npy` file.
    pub npy: String,
    /// `uint8`.
    pub dtype: &'static str,
    /// `[nx, ny, nz]`.
    pub shape: [usize; 3],
    /// Index order and the occupancy rule.
    pub layout: &'static str,
    /// World position of the grid's minimum corner.
    pub origin: Vec3,
    /// Voxel edge, metres.
    pub voxel_size: f32,
    /// Occupied voxels.
    pub occupied: usize,
}

const MAP_LAYOUT: &str = "a[iy][ix] is sampled at x = origin[0] + (ix + 0.5) * resolution, \
                          y = origin[1] + (iy + 0.5) * resolution; row 0 is the minimum y. When \
                          the resolution does not divide the terrain's extent, the last column \
                          or row reaches past the edge and is sampled at the edge";

fn file_of(files: &[WrittenFile], a: Artifact) -> Option<String> {
    files
        .iter()
        .find(|f| f.artifact == a)
        .map(|f| f.path.clone())
}

impl<'a> Metadata<'a> {
    /// Builds the document for `exporter`'s terrain and the `files` written with it.
    pub fn new(exporter: &'a Exporter, files: &[WrittenFile]) -> Result<Self> {
        let t = exporter.terrain();
        let sites = exporter.sites()?;
        let has = |a| files.iter().any(|f| f.artifact == a);
        // the rasters are described only when written (and only then computed)
        let rasters = [
            Artifact::HeightmapNpy,
            Artifact::HeightmapPng,
            Artifact::ClearanceNpy,
        ];
        let maps = match rasters.iter().any(|&a| has(a)) {
            true => Some(exporter.maps()?),
            false => None,
        };
        let heightmap = maps.filter(|_| has(Artifact::HeightmapNpy) || has(Artifact::HeightmapPng)).map(|maps| {
            let (offset, scale) = png_encoding(&maps.floor);
            MapInfo {
                npy: file_of(files, Artifact::HeightmapNpy),
                png: file_of(files, Artifact::HeightmapPng),
                dtype: "float32",
                shape: [maps.floor.ny, maps.floor.nx],
                layout: MAP_LAYOUT,
                origin: maps.floor.origin,
                resolution: maps.floor.resolution,
                range: maps.floor.finite_range(),
                note: "top of the ground, ignoring overhangs",
                png_offset: Some(offset),
                png_scale: Some(scale),
                png_layout: Some("16-bit grayscale seen from above, north up: image row 0 is the maximum y, column 0 the minimum x"),
            }
        });
        let clearance = match has(Artifact::ClearanceNpy) {
            true => Some(exporter.clearance()?),
            false => None,
        };
        let clearance = clearance.map(|c| {
            MapInfo {
                npy: file_of(files, Artifact::ClearanceNpy),
                png: None,
                dtype: "float32",
                shape: [c.ny, c.nx],
                layout: MAP_LAYOUT,
                origin: c.origin,
                resolution: c.resolution,
                range: c.finite_range(),
                note: "free height from the ground to the lowest overhang above it; inf where nothing hangs above (ceiling = heightmap + clearance)",
                png_offset: None,
                png_scale: None,
                png_layout: None,
            }
        });
        let voxels = if has(Artifact::VoxelsNpy) {
            let v = exporter.voxels()?;
            Some(VoxelInfo {
                npy: file_of(files, Artifact::VoxelsNpy).unwrap_or_default(),
                dtype: "uint8",
                shape: v.dims,
                layout: "a[ix][iy][iz] is 1 when the voxel centre origin + (i + 0.5) * voxel_size lies inside a solid (ground or overhang)",
                origin: v.origin,
                voxel_size: v.size,
                occupied: v.occupied(),
            })
        } else {
            None
        };
        let b = t.bounds();
        Ok(Metadata {
            schema: SCHEMA,
            generator: "terraingen",
            version: env!("CARGO_PKG_VERSION"),
            seed: t.seed,
            frame: Frame {
                units: "metres",
                up: if exporter.options().y_up {
                    "+z (x east, y north), except the OBJ, written y up as (x, z, -y); the GLB \
                     keeps z-up vertices under a root node that turns them to glTF's +y up"
                } else {
                    "+z (x east, y north) in every file; the GLB keeps z-up vertices under a root \
                     node that turns them to glTF's +y up"
                },
                origin: "the terrain's minimum x, y corner at height 0",
                rotations: "quaternions [x, y, z, w]; rpy = [roll, pitch, yaw] radians, rotation = yaw * pitch * roll",
            },
            bounds: [b.min, b.max],
            config: exporter.config(),
            export_options: *exporter.options(),
            grid: GridInfo {
                width: t.grid.width,
                height: t.grid.height,
                tile_size: t.grid.tile_size,
                names: t.grid.names.chunks(t.grid.width.max(1)).collect(),
            },
            spawn_area: t.spawn,
            spawns: sites.spawns.clone(),
            goals: sites.goals.clone(),
            overhangs: &t.overhangs,
            stats: t.stats,
            heightmap,
            clearance,
            voxels,
            files: files.to_vec(),
        })
    }
}
