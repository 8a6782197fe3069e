//! # terraingen
//!
//! Procedural terrains for training and benchmarking legged robots in confined spaces: steps,
//! stairs, ramps and rough ground solved by Wave Function Collapse over a library of 1570 tile
//! types, with overhanging boxes, beams, tilted plates and narrow openings on top, after
//! "Learning to walk in confined spaces using 3D representation" (Miki et al.).
//!
//! Data flows one way:
//! [`tiles`] (RON families → [`TileLibrary`]) → [`connectivity`] (edge profiles → rules) →
//! [`wfc`] (solved grid) → [`terrain`] (ground [`solid`]s) → [`overhangs`] → derived products
//! ([`mesh`], [`maps`]: heightmap, clearance and voxels; [`sites`]: spawn and goal points) →
//! [`export`] (OBJ, STL, PLY, GLB, USDA, MJCF, URDF, `.npy`, PNG, metadata JSON) and
//! [`preview`] pictures; [`levels`] grades a config by difficulty, [`batch`] runs many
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
//! Coordinates are metres, Z up; tile `(x, y)` covers `[x·s, (x+1)·s] × [y·s, (y+1)·s]`.
//! Library users who do not need the command-line tool depend on the crate with
//! `default-features = false`.

#![warn(missing_docs)]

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
pub use generate::{generate, Generator};
pub use mesh::{TerrainMesh, TriMesh};
pub use solid::{Shape, Solid, Tag};
pub use terrain::{Overhang, OverhangKind, Terrain, TileGrid};
pub use tiles::TileLibrary;
