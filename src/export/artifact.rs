//! The files an export consists of: [`Artifact`] (one output file kind and its name),
//! [`ExportOptions`] (the resolutions and axes the files are written with) and
//! [`WrittenFile`] (the record of one file written, as the metadata and the manifests list
//! it). Plain data shared by the exporter ([`super::bundle`]) and the metadata
//! ([`super::meta`]), so neither needs the other's types.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::error::{Error, Result};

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
    /// `_union.obj` (cargo feature `union`)
    UnionObj,
    /// `_sdf.npy` (cargo feature `union`)
    SdfNpy,
}

/// File extensions accepted by [`Artifact::from_path`], for error messages.
const EXTENSIONS: &str = ".obj (a name ending in `union.obj` gives the union), .stl, .ply, .glb, \
    .usda, .xml or .mjcf (MJCF), .urdf, .npy (heightmap; names ending in `clearance.npy`, \
    `voxels.npy` or `sdf.npy` give those), .png (16-bit \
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
            Some("obj") if name.ends_with("union.obj") => Artifact::UnionObj,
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
            Some("npy") if stem.ends_with("sdf") => Artifact::SdfNpy,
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
            Artifact::UnionObj => format!("{stem}_union.obj"),
            Artifact::SdfNpy => format!("{stem}_sdf.npy"),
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
    /// Write the MJCF with one named geom per solid (`ground_K`, `overhang_K`) instead of the
    /// default: unnamed geoms, with the ground's axis-aligned boxes merged into larger ones
    /// ([`super::merge`]), which MuJoCo loads faster. Left out of the metadata JSON when
    /// false, so files written with the defaults keep their bytes.
    #[serde(skip_serializing_if = "is_false")]
    pub mjcf_names: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            resolution: 0.05,
            voxel_size: 0.1,
            y_up: false,
            mjcf_names: false,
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
        if (artifacts.contains(&Artifact::VoxelsNpy) || artifacts.contains(&Artifact::SdfNpy))
            && cells(self.voxel_size) * 10.0 > limit
        {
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
