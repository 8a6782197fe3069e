//! Writing a terrain in one or several formats at once.
//!
//! [`Format`] names what users ask for on the command line (`obj`, `stl`, ..., `meta`);
//! [`Artifact`] is one file (the `heightmap` format is two files: `.npy` and 16-bit `.png`).
//! [`Exporter`] derives the mesh, maps, voxel grid and spawn/goal points from a terrain once,
//! on first use, and writes any set of artifacts all-or-nothing through [`Staging`].
//!
//! File names for a folder export with stem `S`: `S.obj`, `S.stl`, `S.ply`, `S.glb`, `S.usda`,
//! `S.xml` (MJCF), `S.urdf` (with `S.obj` beside it), `S_heightmap.npy`, `S_heightmap.png`,
//! `S_clearance.npy`, `S_voxels.npy`, `S_preview.png`, `S.json` (metadata, written last,
//! listing the others).

use std::path::Path;
use std::sync::OnceLock;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use super::artifact::{Artifact, ExportOptions, WrittenFile};
use super::meta::{Contents, CourseInfo, Metadata};
use super::{glb, mjcf, obj, ply, raster, stl, urdf, usda, Staging};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::maps::{ElevationMap, GridMap, VoxelGrid};
use crate::mesh::TerrainMesh;
use crate::preview;
use crate::sites::{find_sites, Sites};
use crate::terrain::Terrain;

/// An output format as users name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// Wavefront OBJ, objects `ground` and `overhangs`.
    Obj,
    /// Binary STL.
    Stl,
    /// Binary PLY.
    Ply,
    /// glTF 2.0 binary, meshes `ground` and `overhangs`.
    Glb,
    /// Text USD with collision APIs.
    Usda,
    /// MuJoCo MJCF with native boxes, convex meshes and height fields.
    Mjcf,
    /// URDF with one fixed link referencing the OBJ.
    Urdf,
    /// Ground heightmap, `float32` `.npy` and 16-bit `.png`.
    Heightmap,
    /// Free height under overhangs, `float32` `.npy`.
    Clearance,
    /// Occupancy voxel grid, `uint8` `.npy`.
    Voxels,
    /// Top-down picture (RGB PNG) of relief, overhangs by clearance, spawn and goals.
    Preview,
    /// Metadata JSON.
    Meta,
    /// The union of the solids as one closed manifold mesh, OBJ (cargo feature `union`; not in
    /// `all`).
    Union,
    /// Signed distance to the union on the voxel grid, `float32` `.npy` (cargo feature
    /// `union`; not in `all`).
    Sdf,
}

impl Format {
    /// The formats `all` leaves out: slow to compute, and only in builds with the cargo
    /// feature `union`.
    pub const EXTRA: [Format; 2] = [Format::Union, Format::Sdf];

    /// Every format, in writing order.
    pub const ALL: [Format; 12] = [
        Format::Obj,
        Format::Stl,
        Format::Ply,
        Format::Glb,
        Format::Usda,
        Format::Mjcf,
        Format::Urdf,
        Format::Heightmap,
        Format::Clearance,
        Format::Voxels,
        Format::Preview,
        Format::Meta,
    ];

    /// The name used in `--formats`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Stl => "stl",
            Format::Ply => "ply",
            Format::Glb => "glb",
            Format::Usda => "usda",
            Format::Mjcf => "mjcf",
            Format::Urdf => "urdf",
            Format::Heightmap => "heightmap",
            Format::Clearance => "clearance",
            Format::Voxels => "voxels",
            Format::Preview => "preview",
            Format::Meta => "meta",
            Format::Union => "union",
            Format::Sdf => "sdf",
        }
    }

    fn accepted() -> String {
        let mut names: Vec<&str> = Format::ALL
            .iter()
            .chain(&Format::EXTRA)
            .map(|f| f.name())
            .collect();
        names.push("all");
        names.join(", ")
    }

    /// Parses a comma-separated list such as `obj,stl,meta` (or `all`); the result is sorted,
    /// without repeats.
    pub fn parse_list(list: &str) -> Result<Vec<Format>> {
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if name.eq_ignore_ascii_case("all") {
                out.extend(Format::ALL);
                continue;
            }
            let f = Format::ALL
                .into_iter()
                .chain(Format::EXTRA)
                .find(|f| f.name().eq_ignore_ascii_case(name))
                .ok_or_else(|| Error::UnknownFormat {
                    given: format!("`{name}`"),
                    accepted: Format::accepted(),
                })?;
            if Format::EXTRA.contains(&f) && !cfg!(feature = "union") {
                return Err(Error::UnknownFormat {
                    given: format!(
                        "`{name}` (this terraingen was built without the cargo feature `union`; \
                         build it with `cargo install --locked --path . --features union`)"
                    ),
                    accepted: Format::accepted(),
                });
            }
            out.push(f);
        }
        if out.is_empty() {
            return Err(Error::UnknownFormat {
                given: format!("list `{list}` (empty)"),
                accepted: Format::accepted(),
            });
        }
        out.sort();
        out.dedup();
        Ok(out)
    }

    /// The files this format consists of.
    pub fn artifacts(self) -> &'static [Artifact] {
        match self {
            Format::Obj => &[Artifact::Obj],
            Format::Stl => &[Artifact::Stl],
            Format::Ply => &[Artifact::Ply],
            Format::Glb => &[Artifact::Glb],
            Format::Usda => &[Artifact::Usda],
            Format::Mjcf => &[Artifact::Mjcf],
            Format::Urdf => &[Artifact::Urdf],
            Format::Heightmap => &[Artifact::HeightmapNpy, Artifact::HeightmapPng],
            Format::Clearance => &[Artifact::ClearanceNpy],
            Format::Voxels => &[Artifact::VoxelsNpy],
            Format::Preview => &[Artifact::Preview],
            Format::Meta => &[Artifact::Meta],
            Format::Union => &[Artifact::UnionObj],
            Format::Sdf => &[Artifact::SdfNpy],
        }
    }
}

/// A terrain with everything derived from it, computed once on first use.
#[derive(Debug)]
pub struct Exporter<'a> {
    terrain: &'a Terrain,
    config: &'a Config,
    options: ExportOptions,
    mesh: OnceLock<TerrainMesh>,
    maps: OnceLock<ElevationMap>,
    clearance: OnceLock<GridMap>,
    voxels: OnceLock<VoxelGrid>,
    #[cfg(feature = "union")]
    union: OnceLock<crate::mesh::TriMesh>,
    sites: OnceLock<Sites>,
    course: Option<CourseInfo>,
}

impl<'a> Exporter<'a> {
    /// Prepares exports of `terrain`, generated with `config`.
    pub fn new(terrain: &'a Terrain, config: &'a Config, options: ExportOptions) -> Result<Self> {
        options.validate(&[], config)?;
        Ok(Exporter {
            terrain,
            config,
            options,
            mesh: OnceLock::new(),
            maps: OnceLock::new(),
            clearance: OnceLock::new(),
            voxels: OnceLock::new(),
            #[cfg(feature = "union")]
            union: OnceLock::new(),
            sites: OnceLock::new(),
            course: None,
        })
    }

    /// Marks the terrain as the benchmark course `course`: its start and goal become the
    /// spawn and goal points (in the metadata and the preview, instead of those
    /// [`find_sites`] would pick), and the metadata carries `course` itself.
    pub fn with_course(mut self, course: CourseInfo) -> Self {
        self.sites = OnceLock::from(Sites {
            spawns: vec![course.start],
            goals: vec![course.goal],
        });
        self.course = Some(course);
        self
    }

    /// The course these exports are, if [`Exporter::with_course`] said so.
    pub fn course(&self) -> Option<&CourseInfo> {
        self.course.as_ref()
    }

    /// The metadata of `files`, computing only the derived products it describes.
    pub fn metadata(&self, files: &[WrittenFile]) -> Result<Metadata<'_>> {
        let needs = Contents::needs(files);
        let contents = Contents {
            terrain: self.terrain,
            config: self.config,
            options: &self.options,
            sites: self.sites()?,
            maps: if needs.maps { Some(self.maps()?) } else { None },
            clearance: if needs.clearance {
                Some(self.clearance()?)
            } else {
                None
            },
            voxels: if needs.voxels {
                Some(self.voxels()?)
            } else {
                None
            },
            course: self.course.as_ref(),
        };
        Ok(Metadata::new(&contents, files))
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        self.terrain
    }

    /// The export options.
    pub fn options(&self) -> &ExportOptions {
        &self.options
    }

    /// The terrain's meshes.
    pub fn mesh(&self) -> &TerrainMesh {
        self.mesh.get_or_init(|| self.terrain.to_mesh())
    }

    /// The heightmap and ceiling at the configured resolution.
    pub fn maps(&self) -> Result<&ElevationMap> {
        if let Some(m) = self.maps.get() {
            return Ok(m);
        }
        let m = ElevationMap::new(self.terrain, self.options.resolution)?;
        Ok(self.maps.get_or_init(|| m))
    }

    /// The clearance map (ceiling − floor) of [`Exporter::maps`].
    pub fn clearance(&self) -> Result<&GridMap> {
        if let Some(c) = self.clearance.get() {
            return Ok(c);
        }
        let c = self.maps()?.clearance();
        Ok(self.clearance.get_or_init(|| c))
    }

    /// The union of the solids as one closed manifold mesh (cargo feature `union`).
    #[cfg(feature = "union")]
    pub fn union(&self) -> Result<&crate::mesh::TriMesh> {
        if let Some(u) = self.union.get() {
            return Ok(u);
        }
        let u = super::union::union_mesh(self.terrain)?;
        Ok(self.union.get_or_init(|| u))
    }

    /// The occupancy voxel grid at the configured voxel size.
    pub fn voxels(&self) -> Result<&VoxelGrid> {
        if let Some(v) = self.voxels.get() {
            return Ok(v);
        }
        let v = VoxelGrid::new(self.terrain, self.options.voxel_size)?;
        Ok(self.voxels.get_or_init(|| v))
    }

    /// Spawn and goal points.
    pub fn sites(&self) -> Result<&Sites> {
        if let Some(s) = self.sites.get() {
            return Ok(s);
        }
        let s = find_sites(self.terrain, &self.config.sites)?;
        Ok(self.sites.get_or_init(|| s))
    }

    /// Writes `artifacts` into `dir` with file stem `stem`, all or nothing, and returns what
    /// was written in artifact order. A URDF brings its OBJ along; the metadata, if asked for,
    /// is written last and lists the other files.
    pub fn write(
        &self,
        artifacts: &[Artifact],
        dir: &Path,
        stem: &str,
    ) -> Result<Vec<WrittenFile>> {
        let mut staging = Staging::default();
        let files = self.stage(artifacts, dir, stem, &mut staging)?;
        staging.commit()?;
        Ok(files)
    }

    /// [`Exporter::write`] without moving the files into place: they join `staging`, whose
    /// [`Staging::commit`] does that (so several terrains can be written all or nothing).
    pub fn stage(
        &self,
        artifacts: &[Artifact],
        dir: &Path,
        stem: &str,
        staging: &mut Staging,
    ) -> Result<Vec<WrittenFile>> {
        let mut want: Vec<Artifact> = artifacts.to_vec();
        self.options.validate(&want, self.config)?;
        want.extend(artifacts.iter().flat_map(|a| a.companions()));
        want.sort();
        want.dedup();
        let with_meta = want.contains(&Artifact::Meta);
        want.retain(|a| *a != Artifact::Meta);
        let staged: Vec<Result<(Artifact, String, Staging, u64)>> = want
            .par_iter()
            .map(|&a| {
                let name = a.file_name(stem);
                let mut staging = Staging::default();
                let bytes = staging.stage(dir.join(&name), |w| self.write_one(a, stem, w))?;
                Ok((a, name, staging, bytes))
            })
            .collect();
        let mut files = Vec::new();
        for s in staged {
            let (artifact, path, one, bytes) = s?;
            staging.append(one);
            files.push(WrittenFile {
                artifact,
                path,
                bytes,
            });
        }
        if with_meta {
            let name = Artifact::Meta.file_name(stem);
            let doc = self.metadata(&files)?;
            let bytes = staging.stage(dir.join(&name), |w| {
                serde_json::to_writer_pretty(&mut *w, &doc)?;
                w.write_all(b"\n")
            })?;
            files.push(WrittenFile {
                artifact: Artifact::Meta,
                path: name,
                bytes,
            });
        }
        Ok(files)
    }

    /// Writes one artifact to `w` (`stem` names the URDF's OBJ and the MJCF model).
    pub fn write_one(
        &self,
        a: Artifact,
        stem: &str,
        w: &mut dyn std::io::Write,
    ) -> std::io::Result<()> {
        let err = |e: Error| std::io::Error::other(e.to_string());
        match a {
            Artifact::Obj => {
                let header = vec![
                    format!("terraingen {}", env!("CARGO_PKG_VERSION")),
                    format!(
                        "seed {} grid {}x{} tile_size {}",
                        self.terrain.seed,
                        self.terrain.grid.width,
                        self.terrain.grid.height,
                        self.terrain.grid.tile_size
                    ),
                ];
                let options = obj::ObjOptions {
                    y_up: self.options.y_up,
                };
                obj::write_obj(w, self.mesh(), options, &header)
            }
            Artifact::Stl => stl::write_stl(w, self.mesh()),
            Artifact::Ply => ply::write_ply(w, self.mesh()),
            Artifact::Glb => glb::write_glb(w, self.mesh()),
            Artifact::Usda => usda::write_usda(w, self.mesh()),
            Artifact::Mjcf => mjcf::write_mjcf(w, self.terrain, stem, self.options.mjcf_names),
            Artifact::Urdf => urdf::write_urdf(w, stem, &Artifact::Obj.file_name(stem)),
            Artifact::HeightmapNpy => raster::write_map_npy(w, &self.maps().map_err(err)?.floor),
            Artifact::HeightmapPng => raster::write_map_png(w, &self.maps().map_err(err)?.floor),
            Artifact::ClearanceNpy => raster::write_map_npy(w, self.clearance().map_err(err)?),
            Artifact::VoxelsNpy => raster::write_voxels_npy(w, self.voxels().map_err(err)?),
            Artifact::Preview => {
                let image = preview::render(
                    self.terrain,
                    self.maps().map_err(err)?,
                    self.sites().map_err(err)?,
                    &preview::PreviewOptions::default(),
                );
                preview::write_png(w, &image)
            }
            #[cfg(feature = "union")]
            Artifact::UnionObj => {
                let u = self.union().map_err(err)?;
                let options = obj::ObjOptions {
                    y_up: self.options.y_up,
                };
                let header = [format!(
                    "terraingen {}: the union of the solids, one closed manifold mesh",
                    env!("CARGO_PKG_VERSION")
                )];
                obj::write_objects(w, &[("union", u)], options, &header)
            }
            #[cfg(feature = "union")]
            Artifact::SdfNpy => {
                let grid = self.voxels().map_err(err)?;
                let sdf =
                    super::union::signed_distance(self.union().map_err(err)?, grid).map_err(err)?;
                super::npy::write_npy(w, &grid.dims, &sdf)
            }
            #[cfg(not(feature = "union"))]
            Artifact::UnionObj | Artifact::SdfNpy => Err(std::io::Error::other(
                "built without the cargo feature `union`",
            )),
            Artifact::Meta => {
                let doc = self.metadata(&[]).map_err(err)?;
                serde_json::to_writer_pretty(&mut *w, &doc)?;
                w.write_all(b"\n")
            }
        }
    }

    /// The config the terrain was generated with.
    pub fn config(&self) -> &Config {
        self.config
    }
}

/// Writes one file whose format follows its extension ([`Artifact::from_path`]); a URDF brings
/// its OBJ along (same stem, same folder). Returns the files written.
pub fn save(exporter: &Exporter, path: &Path) -> Result<Vec<WrittenFile>> {
    let artifact = Artifact::from_path(path)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let file_name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    exporter.options.validate(&[artifact], exporter.config)?;
    let mut targets: Vec<(Artifact, std::path::PathBuf)> = artifact
        .companions()
        .iter()
        .map(|&c| (c, dir.join(c.file_name(&stem))))
        .collect();
    targets.push((artifact, path.to_path_buf()));
    let mut staging = Staging::default();
    let mut files = Vec::new();
    for (a, target) in targets {
        let bytes = staging.stage(&target, |w| exporter.write_one(a, &stem, w))?;
        files.push(WrittenFile {
            artifact: a,
            path: file_name(&target),
            bytes,
        });
    }
    staging.commit()?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_and_sdf_are_named_but_not_in_all() {
        let all = Format::parse_list("all").unwrap();
        assert_eq!(all, Format::ALL.to_vec());
        for name in ["union", "sdf"] {
            let r = Format::parse_list(name);
            if cfg!(feature = "union") {
                assert_eq!(r.unwrap().len(), 1);
            } else {
                let e = r.unwrap_err().to_string();
                assert!(
                    e.contains("cargo feature `union`") && e.contains("sdf"),
                    "{e}"
                );
            }
        }
    }
}
