//! # terraingen
//!
//! Procedural terrains for training and benchmarking legged robots in confined spaces: steps,
//! stairs, ramps and rough ground solved by Wave Function Collapse over a library of 1570 tile
//! types, with overhanging boxes, beams, tilted plates and narrow openings on top, after
//! "Learning to walk in confined spaces using 3D representation" (Miki et al.).
//!
//! Data flows one way:
//! [`tiles`] (RON families → [`TileLibrary`]) → [`connectivity`] (edge profiles → rules) →
//! [`wfc`] (solved grid) → [`terrain`] (ground [`solid`]s) → [`overhangs`] (placed with the
//! [`index`] of the solids) → derived products
//! ([`mesh`], [`maps`]: heightmap, clearance and voxels; [`sites`]: spawn and goal points) →
//! [`preview`] pictures → [`export`] (OBJ, STL, PLY, GLB, USDA, MJCF, URDF, `.npy`, PNG,
//! metadata JSON; every file written through [`atomic`]); [`levels`] grades a config by difficulty, [`batch`] runs many
//! terrains and [`courses`] builds the paper's benchmark courses, on which `eval` (cargo feature
//! `eval`, on by default: rapier3d and tract-onnx) runs built-in and ONNX policies in a rapier
//! world and tabulates success rates. A [`Terrain`] is a list of
//! closed, non-overlapping solids; meshes, maps and every file format are derived from them.
//!
//! ```
//! use terraingen::{generate, Config, TileLibrary};
//! use terraingen::export::obj::{write_obj, ObjOptions};
//!
//! let library = TileLibrary::default();
//! assert_eq!(library.len(), 1570);
//! let config = Config { grid: (6, 6), ..Config::default() };
//! let terrain = generate(&library, &config, 3)?;
//! let mesh = terrain.to_mesh();
//! let mut obj = Vec::new();
//! write_obj(&mut obj, &mesh, ObjOptions::default(), &[])?;
//! assert!(String::from_utf8(obj).unwrap().contains("o overhangs"));
//!
//! // several formats at once, all-or-nothing, with a metadata JSON listing them
//! use terraingen::export::bundle::{Exporter, ExportOptions, Format};
//! let dir = tempfile::tempdir()?;
//! let exporter = Exporter::new(&terrain, &config, ExportOptions::default())?;
//! let artifacts: Vec<_> = [Format::Mjcf, Format::Heightmap, Format::Meta]
//!     .iter().flat_map(|f| f.artifacts()).copied().collect();
//! let files = exporter.write(&artifacts, dir.path(), "terrain")?;
//! assert_eq!(files.last().unwrap().path, "terrain.json");
//! let floor = &exporter.maps()?.floor; // the heightmap, exact from the solids
//! assert_eq!((floor.nx, floor.ny), (240, 240));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A simulator reads a terrain directly: its solids (exact boxes, prisms, heightfields and
//! rotated boxes, each tagged ground or overhang) for colliders, its meshes for rendering, and
//! the elevation and clearance maps for observations:
//!
//! ```
//! use terraingen::{find_sites, generate, Config, ElevationMap, Shape, SolidIndex, Tag, TileLibrary};
//!
//! let library = TileLibrary::default();
//! let config = Config { grid: (4, 4), ..Config::default() };
//! let terrain = generate(&library, &config, 11)?;
//! // colliders: every solid with its tag
//! for solid in terrain.solids() {
//!     match (&solid.tag, &solid.shape) {
//!         (Tag::Overhang, Shape::Cuboid { center, .. }) => assert!(center.z > terrain.bottom),
//!         (Tag::Ground, _) => {}
//!         _ => unreachable!("overhangs are rotated boxes"),
//!     }
//! }
//! // render meshes, one per tag
//! let mesh = terrain.to_mesh();
//! assert!(mesh.ground.triangles.len() > 0);
//! // a two-layer elevation map at 0.1 m and the free height under the overhangs
//! let maps = ElevationMap::new(&terrain, 0.1)?;
//! let clearance = maps.clearance();
//! assert_eq!((clearance.nx, clearance.ny), (80, 80));
//! // exact queries at any point, and places to spawn the robot and send it to
//! let index = SolidIndex::new(&terrain);
//! let spawn_area = terrain.spawn[0] + 0.5 * config.tile_size as f32;
//! assert!(index.floor(spawn_area).is_some());
//! let sites = find_sites(&terrain, &config.sites)?;
//! assert!(!sites.spawns.is_empty());
//! # Ok::<(), terraingen::Error>(())
//! ```
//!
//! Every size a user controls (grid, tile size, resolutions, tile family expansions, input
//! files) is checked against a documented budget before anything is allocated; an input over it
//! gives [`Error::TooLarge`] naming the value, the size it needs and the limit.
//!
//! Coordinates are metres, Z up; tile `(x, y)` covers `[x·s, (x+1)·s] × [y·s, (y+1)·s]`.
//! Library users who do not need the command-line tool depend on the crate with
//! `default-features = false`.

#![warn(missing_docs)]

pub mod atomic;
pub mod batch;
pub mod config;
pub mod connectivity;
pub mod courses;
pub mod error;
#[cfg(feature = "eval")]
pub mod eval;
pub mod export;
pub mod expr;
pub mod generate;
pub mod geometry;
pub mod index;
pub mod levels;
pub mod maps;
pub mod mesh;
pub mod overhangs;
pub mod preview;
pub mod rng;
pub mod sites;
pub mod solid;
pub mod terrain;
pub mod tiles;
pub mod wfc;

pub use config::Config;
pub use error::{Error, Result};
pub use generate::{generate, Generator, World, WorldChunk};
pub use index::{vertical_extent, SolidIndex};
pub use maps::{ElevationMap, GridMap, VoxelGrid};
pub use mesh::{TerrainMesh, TriMesh};
pub use sites::{find_sites, SiteConfig, Sites};
pub use solid::{Aabb, Heightfield, Shape, Solid, Tag};
pub use terrain::{Overhang, OverhangKind, Terrain, TileGrid};
pub use tiles::TileLibrary;
