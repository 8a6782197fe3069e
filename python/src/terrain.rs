//! `terraingen.Terrain` and `terraingen.generate`: a generated terrain (the crate's
//! [`terraingen::Terrain`] with the config it was made with, and for a benchmark course its
//! start, goal and feature) and everything derived from it as numpy arrays (meshes, rasters,
//! voxels, spawn and goal points), its metadata and its files, written through the crate's
//! atomic [`Exporter`] exactly as the command-line tool writes them.
//!
//! Long computations run with the GIL released (`Python::detach`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::{PyImportError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use terraingen::export::bundle::{save, Artifact, ExportOptions, Exporter, WrittenFile};
use terraingen::export::meta::CourseInfo;
use terraingen::levels::graded;
use terraingen::{Config, ElevationMap, Generator, Sites, TerrainMesh, TriMesh, VoxelGrid};

use crate::errors::{to_py, IntoPyResult};
use crate::inputs::{self, check_level, ConfigSource, Overrides};

/// A generated terrain: closed, non-overlapping solids tagged ground or overhang, in metres,
/// Z up, with the terrain's minimum corner at the origin. Made by `terraingen.generate`,
/// `terraingen.course`; derived products (meshes, rasters, voxels, sites, metadata, files)
/// are computed on request.
#[pyclass(module = "terraingen", name = "Terrain", frozen)]
pub struct PyTerrain {
    terrain: terraingen::Terrain,
    config: Config,
    course: Option<CourseInfo>,
    mesh: OnceLock<TerrainMesh>,
    sites: OnceLock<Sites>,
    recipe: Option<Recipe>,
}

/// How to make a terrain again (generation is deterministic), for pickling: `generate`'s seed,
/// final (graded) config and tile folder, or a course's spec, params and tile folder.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub enum Recipe {
    /// `Generator::new(library(tiles), config).generate(seed)`.
    Generate {
        /// The seed.
        seed: u64,
        /// The config as generated with (graded, for a level).
        config: Config,
        /// The tile folder, or None for the built-in library.
        tiles: Option<PathBuf>,
    },
    /// `CourseBuilder::new(library(tiles), params).build(spec)`.
    Course {
        /// What was asked for.
        spec: terraingen::courses::CourseSpec,
        /// The course geometry.
        params: terraingen::courses::CourseParams,
        /// The tile folder, or None for the built-in library.
        tiles: Option<PathBuf>,
    },
}

impl Recipe {
    /// Makes the terrain (without the GIL).
    pub fn make(&self) -> terraingen::Result<PyTerrain> {
        match self {
            Recipe::Generate {
                seed,
                config,
                tiles,
            } => {
                let library = inputs::library(tiles.as_ref())?;
                let terrain = Generator::new(&library, config)?.generate(*seed)?;
                Ok(PyTerrain::new(terrain, config.clone(), None).with_recipe(self.clone()))
            }
            Recipe::Course {
                spec,
                params,
                tiles,
            } => {
                let library = inputs::library(tiles.as_ref())?;
                let course =
                    terraingen::courses::CourseBuilder::new(&library, params)?.build(spec)?;
                let info = course.info();
                Ok(PyTerrain::new(course.terrain, course.config, Some(info))
                    .with_recipe(self.clone()))
            }
        }
    }
}

/// Rebuilds a pickled terrain from its recipe (JSON); `Terrain.__reduce__` names it.
#[pyfunction]
fn _from_recipe(py: Python<'_>, recipe: &str) -> PyResult<PyTerrain> {
    let recipe: Recipe = serde_json::from_str(recipe)
        .map_err(|e| PyValueError::new_err(format!("not a terraingen terrain recipe: {e}")))?;
    py.detach(|| recipe.make()).py()
}

/// Which mesh `part` names.
#[derive(Clone, Copy)]
enum Part {
    All,
    Ground,
    Overhangs,
}

impl Part {
    fn parse(part: &str) -> PyResult<Part> {
        match part {
            "all" => Ok(Part::All),
            "ground" => Ok(Part::Ground),
            "overhangs" | "overhang" => Ok(Part::Overhangs),
            _ => Err(PyValueError::new_err(format!(
                "part must be \"all\", \"ground\" or \"overhangs\", not {part:?}"
            ))),
        }
    }
}

/// `(vertices float32 [n, 3], faces int32 [m, 3])`.
type MeshArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<i32>>);

/// A flat list of `f32`s as an `(n, k)` numpy array.
pub(crate) fn rows<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    k: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let n = data.len() / k;
    Array2::from_shape_vec((n, k), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Points as an `(n, 3)` `float32` array.
pub(crate) fn points<'py>(
    py: Python<'py>,
    p: &[glam::Vec3],
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    rows(py, p.iter().flat_map(|v| v.to_array()).collect(), 3)
}

/// Triangles as an `(m, 3)` `int32` array.
pub(crate) fn faces<'py>(py: Python<'py>, t: &[[u32; 3]]) -> PyResult<Bound<'py, PyArray2<i32>>> {
    rows(py, t.iter().flat_map(|f| f.map(|i| i as i32)).collect(), 3)
}

/// A raster `data[iy * nx + ix]` as an `(ny, nx)` array.
fn grid<'py>(py: Python<'py>, map: terraingen::GridMap) -> PyResult<Bound<'py, PyArray2<f32>>> {
    Array2::from_shape_vec((map.ny, map.nx), map.data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

impl PyTerrain {
    /// Wraps a terrain made with `config` (and, for a course, its info).
    pub fn new(terrain: terraingen::Terrain, config: Config, course: Option<CourseInfo>) -> Self {
        PyTerrain {
            terrain,
            config,
            course,
            mesh: OnceLock::new(),
            sites: OnceLock::new(),
            recipe: None,
        }
    }

    /// The same terrain, remembering how it was made (so that it can be pickled).
    pub fn with_recipe(mut self, recipe: Recipe) -> Self {
        self.recipe = Some(recipe);
        self
    }

    /// The crate's terrain.
    pub fn inner(&self) -> &terraingen::Terrain {
        &self.terrain
    }

    /// The config it was generated with (graded, for a level).
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// An exporter of the terrain with `options` (a course's carries its start and goal).
    pub fn exporter(&self, options: ExportOptions) -> terraingen::Result<Exporter<'_>> {
        let e = Exporter::new(&self.terrain, &self.config, options)?;
        Ok(match &self.course {
            Some(c) => e.with_course(c.clone()),
            None => e,
        })
    }

    /// The meshes, made once.
    pub fn meshes(&self) -> &TerrainMesh {
        self.mesh.get_or_init(|| self.terrain.to_mesh())
    }

    /// Spawn and goal points, found once (a course's start and goal).
    pub fn site_points(&self) -> terraingen::Result<&Sites> {
        if let Some(s) = self.sites.get() {
            return Ok(s);
        }
        let s = match &self.course {
            Some(c) => Sites {
                spawns: vec![c.start],
                goals: vec![c.goal],
            },
            None => terraingen::find_sites(&self.terrain, &self.config.sites)?,
        };
        Ok(self.sites.get_or_init(|| s))
    }

    /// The mesh of `part`.
    fn part_mesh(&self, part: Part) -> TriMesh {
        let m = self.meshes();
        match part {
            Part::Ground => m.ground.clone(),
            Part::Overhangs => m.overhangs.clone(),
            Part::All => {
                let mut all = m.ground.clone();
                all.append(&m.overhangs);
                all
            }
        }
    }

    /// The default file stem: a course's name, else `terrain`.
    fn default_name(&self) -> String {
        self.course
            .as_ref()
            .map_or_else(|| "terrain".to_string(), |c| c.name.clone())
    }
}

/// `path` with a trailing separator?
fn trailing_slash(path: &Path) -> bool {
    path.as_os_str()
        .to_string_lossy()
        .ends_with(['/', std::path::MAIN_SEPARATOR])
}

/// Creates `dir` (and missing parents) and runs `write`; if it fails, removes the folders it
/// created again (writes are all-or-nothing, so they are empty), as the CLI does.
pub(crate) fn in_new_dir<T>(
    dir: &Path,
    write: impl FnOnce() -> terraingen::Result<T>,
) -> terraingen::Result<T> {
    let created: Vec<&Path> = dir
        .ancestors()
        .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
        .collect();
    if !dir.as_os_str().is_empty() {
        std::fs::create_dir_all(dir).map_err(|cause| terraingen::Error::Write {
            path: dir.to_path_buf(),
            cause,
        })?;
    }
    let result = write();
    if result.is_err() {
        for d in created {
            let _ = std::fs::remove_dir(d);
        }
    }
    result
}

/// Writes the files of one terrain as the CLI's `--out PATH [--formats LIST] [--name STEM]`
/// does; returns the paths written.
pub(crate) fn write_files(
    exporter: &Exporter,
    path: &Path,
    artifacts: Option<Vec<Artifact>>,
    name: &str,
) -> terraingen::Result<Vec<PathBuf>> {
    let as_dir = artifacts.is_some() || path.is_dir() || trailing_slash(path);
    let (dir, files): (PathBuf, Vec<WrittenFile>) = if as_dir {
        let artifacts = match artifacts {
            Some(a) => a,
            None => terraingen::export::bundle::Format::parse_list(inputs::DEFAULT_FORMATS)?
                .iter()
                .flat_map(|f| f.artifacts())
                .copied()
                .collect(),
        };
        let files = in_new_dir(path, || exporter.write(&artifacts, path, name))?;
        (path.to_path_buf(), files)
    } else {
        Artifact::from_path(path)?;
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        let files = in_new_dir(&dir, || save(exporter, path))?;
        (dir, files)
    };
    Ok(files.iter().map(|f| dir.join(&f.path)).collect())
}

#[pymethods]
impl PyTerrain {
    /// The seed the terrain was generated from.
    #[getter]
    fn seed(&self) -> u64 {
        self.terrain.seed
    }

    /// Tiles along x and y, `(width, height)`.
    #[getter]
    fn grid(&self) -> (usize, usize) {
        (self.terrain.grid.width, self.terrain.grid.height)
    }

    /// Edge length of a tile, metres.
    #[getter]
    fn tile_size(&self) -> f64 {
        self.config.tile_size
    }

    /// Axis-aligned bounds of all solids, `float32` array `[[xmin, ymin, zmin], [xmax, ymax,
    /// zmax]]`, metres.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let b = self.terrain.bounds();
        points(py, &[b.min, b.max])
    }

    /// The config the terrain was generated with, as a dict (the RON config's fields; the
    /// metadata's `config`). `generate(config=t.config, seed=t.seed)` makes the same terrain.
    #[getter(config)]
    fn config_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.config)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// A benchmark course's record (the metadata's `course`: kind, value, background, seed,
    /// name, start, goal, feature), or None for other terrains.
    #[getter]
    fn course<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.course {
            None => Ok(py.None().into_bound(py)),
            Some(c) => {
                let text =
                    serde_json::to_string(c).map_err(|e| PyValueError::new_err(e.to_string()))?;
                py.import("json")?.call_method1("loads", (text,))
            }
        }
    }

    /// Names of the tiles per cell, row-major: `names[y * width + x]`.
    #[getter]
    fn tile_names(&self) -> Vec<String> {
        self.terrain.grid.names.clone()
    }

    /// Number of solids (ground and overhangs).
    #[getter]
    fn solid_count(&self) -> usize {
        self.terrain.solids().len()
    }

    /// Number of overhangs placed.
    #[getter]
    fn overhang_count(&self) -> usize {
        self.terrain.overhangs().len()
    }

    /// The triangle mesh of `part` (`"all"`, `"ground"` or `"overhangs"`): `(vertices,
    /// faces)`, `float32 [n, 3]` and `int32 [m, 3]`; every solid a closed mesh with
    /// counter-clockwise (outward) triangles, the mesh the OBJ, STL, PLY, GLB and USD files
    /// hold. `"all"` is the ground followed by the overhangs.
    #[pyo3(signature = (part = "all"))]
    fn mesh<'py>(&self, py: Python<'py>, part: &str) -> PyResult<MeshArrays<'py>> {
        let part = Part::parse(part)?;
        let m = py.detach(|| self.part_mesh(part));
        Ok((points(py, &m.vertices)?, faces(py, &m.triangles)?))
    }

    /// The mesh of `part` as a `trimesh.Trimesh` (needs `pip install trimesh`; imported only
    /// here). It is built with `process=False`, so vertices and faces are exactly
    /// `mesh(part)`'s.
    #[pyo3(signature = (part = "all"))]
    fn to_trimesh<'py>(&self, py: Python<'py>, part: &str) -> PyResult<Bound<'py, PyAny>> {
        let trimesh = py.import("trimesh").map_err(|e| {
            PyImportError::new_err(format!(
                "Terrain.to_trimesh needs the trimesh package: pip install trimesh \
                 (or pip install terraingen[trimesh]); importing it failed: {e}"
            ))
        })?;
        let (v, f) = self.mesh(py, part)?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("vertices", v)?;
        kwargs.set_item("faces", f)?;
        kwargs.set_item("process", false)?;
        trimesh.getattr("Trimesh")?.call((), Some(&kwargs))
    }

    /// The solids as collider primitives, a dict (metres, Z up, world frame; values are the
    /// crate's `float32`s; `index` is a solid's position in the crate's solid list, the order
    /// the MJCF file uses):
    ///
    /// - `"boxes"`: numpy structured array, one row per axis-aligned or rotated box, dtype
    ///   `[("index", "<i4"), ("tag", "u1"), ("center", "<f4", (3,)), ("half_extents", "<f4",
    ///   (3,)), ("quat", "<f4", (4,))]`; tag 0 ground, 1 overhang (`terraingen.TAGS`); quat
    ///   `(w, x, y, z)`, identity for axis-aligned boxes.
    /// - `"convex"`: list of dicts `{"index", "tag" ("ground"/"overhang"), "vertices" float32
    ///   [k, 3], "faces" int32 [m, 3]}`, one per prism (ramps, wedges): a closed convex mesh
    ///   with outward counter-clockwise triangles, the mesh asset the MJCF file holds for it
    ///   (coincident vertices welded, faces too thin for MuJoCo dropped).
    ///
    /// Box centres and half extents are computed as the MJCF exporter does (in f64 from the
    /// corners, rounded once), so they equal the file's `pos` and `size` exactly.
    /// - `"heightfields"`: list of dicts `{"index", "tag", "min" float32 [2] (x, y), "max"
    ///   float32 [2], "bottom" float, "heights" float32 [ny + 1, nx + 1], "flipped" bool}`,
    ///   one per rough-ground block. `heights[j, i]` is the top's height at vertex
    ///   `(x, y) = (min.x + i·(max.x − min.x)/nx, min.y + j·(max.y − min.y)/ny)`: rows are y
    ///   (row 0 at `min.y`), columns are x (column 0 at `min.x`). Each cell `(i, j)` is two
    ///   triangles: `(i,j) (i+1,j) (i+1,j+1)` and `(i,j) (i+1,j+1) (i,j+1)`, or with
    ///   `flipped`, `(i,j) (i+1,j) (i,j+1)` and `(i+1,j) (i+1,j+1) (i,j+1)`. The solid spans
    ///   from `bottom` up to that surface. MuJoCo's hfield rows run the other way (its first
    ///   row is the +y edge): the MJCF file's `elevation` is `numpy.flipud(heights)`.
    ///
    /// With `merged`, the ground's axis-aligned boxes come merged as the default MJCF file
    /// writes them (stacked across tiles: a box may reach under higher neighbours on the same
    /// bottom, so merged boxes can overlap inside the ground; the union and every surface are
    /// unchanged): each merged box is one row, whose `index` is its first source solid
    /// (several rows may share one); and each ramp (a prism over a rectangle with a planar
    /// top) and ramp corner (two such triangular prisms) comes as one 1 × 1 heightfield row
    /// with the same surface, indexed by its (first) prism, as that file writes them.
    #[pyo3(signature = (merged = false))]
    fn solids<'py>(&self, py: Python<'py>, merged: bool) -> PyResult<Bound<'py, PyDict>> {
        crate::solids::solids(py, &self.terrain, merged)
    }

    /// The ground's top surface ignoring overhangs at `resolution` metres: `float32` array
    /// `a[iy, ix]` sampled at `x = (ix + 0.5)·res`, `y = (iy + 0.5)·res` (row 0 is the
    /// minimum y), the values of the `S_heightmap.npy` file.
    #[pyo3(signature = (resolution = 0.05))]
    fn heightmap<'py>(
        &self,
        py: Python<'py>,
        resolution: f32,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let map = py
            .detach(|| ElevationMap::new(&self.terrain, resolution))
            .py()?;
        grid(py, map.floor)
    }

    /// Free height from the ground to the lowest overhang above it at `resolution` metres,
    /// `inf` where nothing hangs above; layout as `heightmap`, the values of
    /// `S_clearance.npy`. The ceiling is `heightmap + clearance`.
    #[pyo3(signature = (resolution = 0.05))]
    fn clearance<'py>(
        &self,
        py: Python<'py>,
        resolution: f32,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let map = py
            .detach(|| ElevationMap::new(&self.terrain, resolution).map(|m| m.clearance()))
            .py()?;
        grid(py, map)
    }

    /// Occupancy of the whole terrain in voxels of edge `size` metres: `uint8` array
    /// `a[ix, iy, iz]`, 1 where the voxel centre `origin + (i + 0.5)·size` lies inside a solid,
    /// from the ground's bottom (`origin`, in `voxel_origin(size)` and the metadata) to the
    /// highest solid; the values of `S_voxels.npy`.
    #[pyo3(signature = (size = 0.1))]
    fn voxels<'py>(&self, py: Python<'py>, size: f32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let v: VoxelGrid = py.detach(|| VoxelGrid::new(&self.terrain, size)).py()?;
        let [nx, ny, nz] = v.dims;
        Array3::from_shape_vec((nx, ny, nz), v.data)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// World position `(x, y, z)` of the voxel grid's minimum corner for voxels of `size`.
    #[pyo3(signature = (size = 0.1))]
    fn voxel_origin<'py>(&self, py: Python<'py>, size: f32) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let v: VoxelGrid = py.detach(|| VoxelGrid::new(&self.terrain, size)).py()?;
        Ok(PyArray1::from_slice(py, &v.origin.to_array()))
    }

    /// Spawn points `float32 [k, 3]` (x, y, ground height): where a robot of the config's
    /// `sites.radius` stands on flat ground with `sites.standing_clearance` free above, in the
    /// spawn area (west); the metadata's `spawns`. A course's is its start.
    #[getter]
    fn spawns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let s = py
            .detach(|| self.site_points().map(|s| s.spawns.clone()))
            .py()?;
        points(py, &s)
    }

    /// Goal points `float32 [k, 3]` in the east column of tiles (or as far east as there is a
    /// place to stand); the metadata's `goals`. A course's is its goal.
    #[getter]
    fn goals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let s = py
            .detach(|| self.site_points().map(|s| s.goals.clone()))
            .py()?;
        points(py, &s)
    }

    /// The metadata JSON's content as a dict: what `save(dir, formats="meta")` writes into
    /// `S.json` (seed, config, version, bounds, tile names, overhangs, spawns, goals, and for
    /// a course its `course` object).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let bytes = py
            .detach(|| -> terraingen::Result<Vec<u8>> {
                let exporter = self.exporter(ExportOptions::default())?;
                let mut out = Vec::new();
                exporter
                    .write_one(Artifact::Meta, &self.default_name(), &mut out)
                    .map_err(|cause| terraingen::Error::Write {
                        path: PathBuf::from("<metadata>"),
                        cause,
                    })?;
                Ok(out)
            })
            .py()?;
        let text = String::from_utf8(bytes).map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Writes the terrain's files, all or nothing, exactly as the command-line tool's `--out
    /// PATH [--formats LIST] [--name NAME] [--resolution R] [--voxel-size V] [--y-up]`:
    /// with `formats` (a list of names or a comma-separated string: obj, stl, ply, glb, usda,
    /// mjcf, urdf, heightmap, clearance, voxels, preview, meta, or all), or when `path` is an
    /// existing folder or ends in `/`, into that folder as `NAME.obj`, `NAME.json`, ...
    /// (default formats `obj,meta`); else the one file `path`, its format by extension.
    /// `name` defaults to `terrain` (a course's name for a course). Missing folders are
    /// created. Returns the paths written (`str`), the metadata last.
    #[pyo3(signature = (path, formats = None, name = None, resolution = 0.05, voxel_size = 0.1, y_up = false, mjcf_names = false))]
    #[allow(clippy::too_many_arguments)]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        formats: Option<&Bound<'_, PyAny>>,
        name: Option<String>,
        resolution: f32,
        voxel_size: f32,
        y_up: bool,
        mjcf_names: bool,
    ) -> PyResult<Vec<String>> {
        let artifacts = formats.map(inputs::artifacts).transpose()?;
        let name = name.unwrap_or_else(|| self.default_name());
        check_name(&name)?;
        let options = ExportOptions {
            resolution,
            voxel_size,
            y_up,
            mjcf_names,
        };
        let paths = py
            .detach(|| -> terraingen::Result<Vec<PathBuf>> {
                let exporter = self.exporter(options)?;
                write_files(&exporter, &path, artifacts, &name)
            })
            .py()?;
        Ok(paths
            .iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect())
    }

    /// Two terrains are equal when their solids, tile grid, seed and config are.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyTerrain>() {
            Ok(o) => {
                let o = o.get();
                self.terrain == o.terrain && self.config == o.config && self.course == o.course
            }
            Err(_) => false,
        }
    }

    /// Pickling: a terrain is stored as how to make it (seed, config and tile folder, or a
    /// course's spec), and made again when unpickled; generation is deterministic, so the
    /// copy equals the original (a `tiles` folder must still hold the same families).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let recipe = self.recipe.as_ref().ok_or_else(|| {
            pyo3::exceptions::PyTypeError::new_err("this terrain does not know how it was made")
        })?;
        let text =
            serde_json::to_string(recipe).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let rebuild = py.import("terraingen._native")?.getattr("_from_recipe")?;
        Ok((rebuild, (text,)))
    }

    fn __repr__(&self) -> String {
        let b = self.terrain.bounds();
        let what = match &self.course {
            Some(c) => format!("course={:?}, ", c.name),
            None => String::new(),
        };
        format!(
            "Terrain({what}seed={}, grid={}x{}, tile_size={}, solids={}, overhangs={}, \
             bounds=[({}, {}, {}), ({}, {}, {})])",
            self.terrain.seed,
            self.terrain.grid.width,
            self.terrain.grid.height,
            self.config.tile_size,
            self.terrain.solids().len(),
            self.terrain.overhangs().len(),
            b.min.x,
            b.min.y,
            b.min.z,
            b.max.x,
            b.max.y,
            b.max.z
        )
    }
}

/// `name`: a plain file stem, as the CLI's `--name` accepts.
pub(crate) fn check_name(name: &str) -> PyResult<()> {
    if name.trim().is_empty()
        || name.trim() != name
        || name.starts_with('.')
        || name.contains(['/', '\\', std::path::MAIN_SEPARATOR])
    {
        return Err(PyValueError::new_err(format!(
            "name {name:?} must be a plain file name stem (no folders, not empty, not starting \
             with a dot), e.g. \"terrain\""
        )));
    }
    Ok(())
}

/// Generates a terrain, the same one (the same bytes when saved) as the command-line tool
/// `terraingen --seed SEED [--grid WxH] [--tile-size S] [--no-overhangs] [--config FILE]
/// [--tiles DIR]` makes.
///
/// `config` is a RON config file path (`str` or `os.PathLike`), a dict with the same fields
/// (the metadata's `config`; unknown fields are a `ConfigError`), or None for the default;
/// `grid` (tiles along x and y, default 20 x 20), `tile_size` (metres, default 2.0) and
/// `overhangs=False` (ground only) override it as the flags do. `tiles` is a folder of tile
/// family files replacing the built-in library. `level=k, levels=n` grade the config to
/// difficulty `k / (n - 1)` as `terraingen batch --levels n` does for its terrain `k`. The GIL
/// is released while generating.
#[pyfunction]
#[pyo3(signature = (seed = 0, grid = None, tile_size = None, overhangs = None, config = None, tiles = None, level = None, levels = None))]
#[allow(clippy::too_many_arguments)]
pub fn generate(
    py: Python<'_>,
    seed: u64,
    grid: Option<(usize, usize)>,
    tile_size: Option<f64>,
    overhangs: Option<bool>,
    config: Option<&Bound<'_, PyAny>>,
    tiles: Option<PathBuf>,
    level: Option<usize>,
    levels: Option<usize>,
) -> PyResult<PyTerrain> {
    let source = ConfigSource::from_py(config)?;
    let level = check_level(level, levels)?;
    let overrides = Overrides {
        grid,
        tile_size,
        overhangs,
    };
    let config = overrides.apply(source.load()?)?;
    let (terrain, config) = py
        .detach(|| -> terraingen::Result<(terraingen::Terrain, Config)> {
            let library = inputs::library(tiles.as_ref())?;
            let top = match tiles {
                None => inputs::builtin_generator(&config)?,
                Some(_) => Generator::new(&library, &config)?,
            };
            match level {
                None => Ok((top.generate(seed)?, config)),
                Some((k, n)) => {
                    let config = graded(&config, &library, k, n);
                    let terrain = top.for_config(&config)?.generate(seed)?;
                    Ok((terrain, config))
                }
            }
        })
        .map_err(to_py)?;
    let recipe = Recipe::Generate {
        seed,
        config: config.clone(),
        tiles,
    };
    Ok(PyTerrain::new(terrain, config, None).with_recipe(recipe))
}

/// Adds `Terrain` and `generate` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTerrain>()?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(_from_recipe, m)?)?;
    Ok(())
}
