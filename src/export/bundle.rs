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

use super::{glb, meta, mjcf, obj, ply, raster, stl, urdf, usda, Staging};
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
}

impl Format {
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
        }
    }

    fn accepted() -> String {
        let mut names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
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
                .find(|f| f.name().eq_ignore_ascii_case(name))
                .ok_or_else(|| Error::UnknownFormat {
                    given: format!("`{name}`"),
                    accepted: Format::accepted(),
                })?;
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
        }
    }
}

/// One output file kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Artifact {
    /// `.obj`
    Obj,
    /// `.stl`
    Stl,
    /// `.ply`
    Ply,
    /// `.glb`
    Glb,
    /// `.usda`
    Usda,
    /// `.xml` (MJCF)
    Mjcf,
    /// `.urdf`
    Urdf,
    /// `_heightmap.npy`
    HeightmapNpy,
    /// `_heightmap.png` (16-bit)
    HeightmapPng,
    /// `_clearance.npy`
    ClearanceNpy,
    /// `_voxels.npy`
    VoxelsNpy,
    /// `_preview.png`
    Preview,
    /// `.json`
    Meta,
}

/// File extensions accepted by [`Artifact::from_path`], for error messages.
const EXTENSIONS: &str = ".obj, .stl, .ply, .glb, .usda, .xml or .mjcf (MJCF), .urdf, .npy \
    (heightmap; names ending in `clearance.npy` or `voxels.npy` give those maps), .png (16-bit \
    heightmap; a name ending in `preview.png` gives the picture), .json (metadata)";

impl Artifact {
    /// The artifact a file name asks for, by its extension.
    pub fn from_path(path: &Path) -> Result<Artifact> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
        let stem = name.strip_suffix(".npy").unwrap_or(&name);
        Ok(match ext.as_deref() {
            Some("obj") => Artifact::Obj,
            Some("stl") => Artifact::Stl,
            Some("ply") => Artifact::Ply,
            Some("glb") => Artifact::Glb,
            Some("usda") => Artifact::Usda,
            Some("xml") | Some("mjcf") => Artifact::Mjcf,
            Some("urdf") => Artifact::Urdf,
            Some("json") => Artifact::Meta,
            Some("png") if stem.ends_with("preview.png") => Artifact::Preview,
            Some("png") => Artifact::HeightmapPng,
            Some("npy") if stem.ends_with("clearance") => Artifact::ClearanceNpy,
            Some("npy") if stem.ends_with("voxels") => Artifact::VoxelsNpy,
            Some("npy") => Artifact::HeightmapNpy,
            other => {
                return Err(Error::UnknownFormat {
                    given: format!(
                        "for {} ({})",
                        path.display(),
                        other
                            .map(|e| format!("extension .{e}"))
                            .unwrap_or_else(|| "no extension".into())
                    ),
                    accepted: EXTENSIONS.into(),
                })
            }
        })
    }

    /// The files written along with this one, named after the same stem: a URDF references
    /// its OBJ, so the OBJ comes along.
    pub fn companions(self) -> &'static [Artifact] {
        match self {
            Artifact::Urdf => &[Artifact::Obj],
            _ => &[],
        }
    }

    /// The file name for stem `stem` in a folder export.
    pub fn file_name(self, stem: &str) -> String {
        match self {
            Artifact::Obj => format!("{stem}.obj"),
            Artifact::Stl => format!("{stem}.stl"),
            Artifact::Ply => format!("{stem}.ply"),
            Artifact::Glb => format!("{stem}.glb"),
            Artifact::Usda => format!("{stem}.usda"),
            Artifact::Mjcf => format!("{stem}.xml"),
            Artifact::Urdf => format!("{stem}.urdf"),
            Artifact::HeightmapNpy => format!("{stem}_heightmap.npy"),
            Artifact::HeightmapPng => format!("{stem}_heightmap.png"),
            Artifact::ClearanceNpy => format!("{stem}_clearance.npy"),
            Artifact::VoxelsNpy => format!("{stem}_voxels.npy"),
            Artifact::Preview => format!("{stem}_preview.png"),
            Artifact::Meta => format!("{stem}.json"),
        }
    }
}

/// Resolutions and options of the exports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExportOptions {
    /// Cell size of the heightmap and clearance map, metres.
    pub resolution: f32,
    /// Voxel edge length, metres.
    pub voxel_size: f32,
    /// Write the OBJ Y up (x, z, −y) instead of Z up.
    pub y_up: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            resolution: 0.05,
            voxel_size: 0.1,
            y_up: false,
        }
    }
}

impl ExportOptions {
    /// Checks the options for writing `artifacts` of terrains made with `config`: positive
    /// resolutions of at least 1 mm, rasters and voxel grids within [`crate::maps::MAX_RASTER_CELLS`]
    /// for the config's extent, and a Z-up OBJ when a URDF is asked for. Batch runs call this
    /// before they touch the output folder.
    pub fn validate(&self, artifacts: &[Artifact], config: &Config) -> Result<()> {
        for (field, v) in [
            ("resolution", self.resolution),
            ("voxel_size", self.voxel_size),
        ] {
            if !(v.is_finite() && v >= 0.001) {
                return Err(Error::config(
                    field,
                    v,
                    "a finite length of at least 0.001 m",
                ));
            }
        }
        let (w, h) = (
            config.grid.0 as f64 * config.tile_size,
            config.grid.1 as f64 * config.tile_size,
        );
        let cells = |res: f32| (w / res as f64).ceil() * (h / res as f64).ceil();
        let rasters = artifacts.iter().any(|a| {
            matches!(
                a,
                Artifact::HeightmapNpy
                    | Artifact::HeightmapPng
                    | Artifact::ClearanceNpy
                    | Artifact::Preview
                    | Artifact::Meta
            )
        });
        let limit = crate::maps::MAX_RASTER_CELLS as f64;
        if rasters && cells(self.resolution) > limit {
            return Err(Error::config(
                "resolution",
                self.resolution,
                &format!("a cell size giving at most {limit} cells over {w} m x {h} m"),
            ));
        }
        // at least 10 voxels of height for any terrain
        if artifacts.contains(&Artifact::VoxelsNpy) && cells(self.voxel_size) * 10.0 > limit {
            return Err(Error::config(
                "voxel_size",
                self.voxel_size,
                &format!("a voxel size giving at most {limit} voxels over {w} m x {h} m"),
            ));
        }
        if self.y_up && artifacts.contains(&Artifact::Urdf) {
            return Err(Error::config(
                "y_up",
                true,
                "false when writing URDF (URDF is Z up, and its OBJ must be too)",
            ));
        }
        Ok(())
    }
}

/// One file written, as listed in the metadata and the batch manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WrittenFile {
    /// What it is.
    pub artifact: Artifact,
    /// File name (relative to the folder it was written to).
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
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
    sites: OnceLock<Sites>,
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
            sites: OnceLock::new(),
        })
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
            let doc = meta::Metadata::new(self, &files)?;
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
            Artifact::Mjcf => mjcf::write_mjcf(w, self.terrain, stem),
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
            Artifact::Meta => {
                let doc = meta::Metadata::new(self, &[]).map_err(err)?;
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
