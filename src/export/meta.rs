//! The metadata JSON written beside a terrain's files: what produced it (seed, full config,
//! crate version), what it contains (tile names per cell, overhangs, spawn and goal points,
//! bounds) and how to read the rasters (origin, resolution, axis order, PNG height encoding),
//! plus the list of files written with their sizes. The metadata of a benchmark course also
//! carries the course's own start, goal and feature ([`CourseInfo`]), so a simulator can run
//! the course from its files alone.
//!
//! [`Metadata::new`] builds the document from plain values ([`Contents`]): whoever holds the
//! terrain and its derived maps (the exporter in [`super::bundle`]) gathers them.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::artifact::{Artifact, ExportOptions, WrittenFile};
use super::raster::png_encoding;
use crate::config::Config;
use crate::maps::{ElevationMap, GridMap, VoxelGrid};
use crate::sites::Sites;
use crate::terrain::{Overhang, Terrain, TerrainStats};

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
    /// Spawn points on flat ground with room to stand (x, y, ground z); for a course, its
    /// start.
    pub spawns: Vec<Vec3>,
    /// Goal points, same test, in the east column of tiles; for a course, its goal.
    pub goals: Vec<Vec3>,
    /// The benchmark course these files are, if they are one (left out otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub course: Option<&'a CourseInfo>,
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
    /// How to read the signed distance field, if written (left out otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sdf: Option<SdfInfo>,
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

/// Layout of the signed distance file.
#[derive(Debug, Clone, Serialize)]
pub struct SdfInfo {
    /// The `.npy` file.
    pub npy: String,
    /// `float32`.
    pub dtype: &'static str,
    /// `[nx, ny, nz]`.
    pub shape: [usize; 3],
    /// Index order and what the values are.
    pub layout: &'static str,
    /// World position of the grid's minimum corner.
    pub origin: Vec3,
    /// Cell edge, metres.
    pub voxel_size: f32,
}

const MAP_LAYOUT: &str = "a[iy][ix] is sampled at x = origin[0] + (ix + 0.5) * resolution, \
                          y = origin[1] + (iy + 0.5) * resolution; row 0 is the minimum y. When \
                          the resolution does not divide the terrain's extent, the last column \
                          or row reaches past the edge and is sampled at the edge";

/// A benchmark course's own parameters, the same values as its entry in the manifest of
/// `terraingen course --all` (without the file list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CourseInfo {
    /// Which course: `overhanging`, `obstacle`, `combined`, `tilted_pitch`, `tilted_roll`,
    /// `narrow_opening` or `procedural`.
    pub kind: String,
    /// Its value: the clearance (overhanging, combined, and at a tilted plate's low edge), the
    /// obstacle height, or the opening's width, metres; a procedural course's index.
    pub value: f64,
    /// Its second value, for the kinds that have one: the plate's angle (tilted_pitch,
    /// tilted_roll, radians) or the opening's height (narrow_opening, metres). Absent for the
    /// others, so the paper's courses keep their bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<f64>,
    /// Its ground: `flat` or `rough`.
    pub background: String,
    /// Seed of a rough background.
    pub seed: u64,
    /// Its name, the stem of its files.
    pub name: String,
    /// Where the robot starts (x, y, ground height); it faces +x.
    pub start: Vec3,
    /// Where it must go.
    pub goal: Vec3,
    /// What stands between them.
    pub feature: CourseFeature,
}

/// What a course placed between its start and goal, in world coordinates (metres, Z up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CourseFeature {
    /// The obstacle box on the ground (minimum and maximum corner), if any.
    pub obstacle: Option<[Vec3; 2]>,
    /// The overhanging box (minimum and maximum corner), if any.
    pub overhang: Option<[Vec3; 2]>,
    /// Free height from the reference height up to the overhang's bottom, if there is one.
    pub clearance: Option<f32>,
    /// Height of the surface a robot stands on at the feature's centre: 0 (Overhanging), the
    /// obstacle's top (Obstacle, Combined).
    pub reference_height: f32,
}

/// The values the metadata describes. Rasters and voxels need only be given when their files
/// were written ([`Contents::needs`]); they are described only then.
#[derive(Debug, Clone, Copy)]
pub struct Contents<'a> {
    /// The terrain.
    pub terrain: &'a Terrain,
    /// The config it was generated with.
    pub config: &'a Config,
    /// The options the files were written with.
    pub options: &'a ExportOptions,
    /// Its spawn and goal points.
    pub sites: &'a Sites,
    /// Its heightmap and ceiling, if a heightmap or clearance file was written.
    pub maps: Option<&'a ElevationMap>,
    /// Its clearance map, if written.
    pub clearance: Option<&'a GridMap>,
    /// Its voxel grid, if written.
    pub voxels: Option<&'a VoxelGrid>,
    /// The course it is, if any.
    pub course: Option<&'a CourseInfo>,
}

/// Which derived products the metadata of `files` describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Needs {
    /// The elevation maps (a heightmap or clearance file was written).
    pub maps: bool,
    /// The clearance map.
    pub clearance: bool,
    /// The voxel grid.
    pub voxels: bool,
}

impl Contents<'_> {
    /// The derived products the metadata of `files` describes, so that only those are
    /// computed.
    pub fn needs(files: &[WrittenFile]) -> Needs {
        let has = |a| files.iter().any(|f| f.artifact == a);
        Needs {
            maps: has(Artifact::HeightmapNpy)
                || has(Artifact::HeightmapPng)
                || has(Artifact::ClearanceNpy),
            clearance: has(Artifact::ClearanceNpy),
            voxels: has(Artifact::VoxelsNpy) || has(Artifact::SdfNpy),
        }
    }
}

fn file_of(files: &[WrittenFile], a: Artifact) -> Option<String> {
    files
        .iter()
        .find(|f| f.artifact == a)
        .map(|f| f.path.clone())
}

impl<'a> Metadata<'a> {
    /// Builds the document for `contents` and the `files` written with it.
    pub fn new(contents: &Contents<'a>, files: &[WrittenFile]) -> Self {
        let t = contents.terrain;
        let sites = contents.sites;
        let has = |a| files.iter().any(|f| f.artifact == a);
        // the rasters are described only when written
        let heightmap = contents.maps.filter(|_| has(Artifact::HeightmapNpy) || has(Artifact::HeightmapPng)).map(|maps| {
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
        let clearance = contents.clearance.filter(|_| has(Artifact::ClearanceNpy)).map(|c| {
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
        let voxels = contents.voxels.filter(|_| has(Artifact::VoxelsNpy)).map(|v| {
            VoxelInfo {
                npy: file_of(files, Artifact::VoxelsNpy).unwrap_or_default(),
                dtype: "uint8",
                shape: v.dims,
                layout: "a[ix][iy][iz] is 1 when the voxel centre origin + (i + 0.5) * voxel_size lies inside a solid (ground or overhang)",
                origin: v.origin,
                voxel_size: v.size,
                occupied: v.occupied(),
            }
        });
        // the sdf lies on the voxel grid
        let sdf = contents.voxels.filter(|_| has(Artifact::SdfNpy)).map(|v| SdfInfo {
            npy: file_of(files, Artifact::SdfNpy).unwrap_or_default(),
            dtype: "float32",
            shape: v.dims,
            layout: "a[ix][iy][iz] is the signed distance, metres, from the cell centre origin + (i + 0.5) * voxel_size to the surface of the union of the solids: negative inside a solid, positive outside",
            origin: v.origin,
            voxel_size: v.size,
        });
        let b = t.bounds();
        Metadata {
            schema: SCHEMA,
            generator: "terraingen",
            version: env!("CARGO_PKG_VERSION"),
            seed: t.seed,
            frame: Frame {
                units: "metres",
                up: if contents.options.y_up {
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
            config: contents.config,
            export_options: *contents.options,
            grid: GridInfo {
                width: t.grid.width,
                height: t.grid.height,
                tile_size: t.grid.tile_size,
                names: t.grid.names.chunks(t.grid.width.max(1)).collect(),
            },
            spawn_area: t.spawn,
            spawns: sites.spawns.clone(),
            goals: sites.goals.clone(),
            course: contents.course,
            overhangs: t.overhangs(),
            stats: t.stats,
            heightmap,
            clearance,
            voxels,
            sdf,
            files: files.to_vec(),
        }
    }
}
