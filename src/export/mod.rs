//! File exports derived from a terrain's meshes, solids and maps. [`bundle`] picks formats by
//! name or extension and writes several at once; the other modules are one format each. Every
//! file is written atomically through [`crate::atomic`] (re-exported here: [`Staging`],
//! [`write_atomic`], [`remove_pending_temporaries`]), so a failed or interrupted run never
//! leaves a partial file.
//!
//! This module also owns the shared refusal of every writer to write non-finite coordinates
//! (every writer names the object and the value at fault).

pub mod artifact;
pub mod bundle;
pub mod glb;
pub mod merge;
pub mod meta;
pub mod mjcf;
pub mod npy;
pub mod obj;
pub mod ply;
pub mod raster;
pub mod stl;
#[cfg(test)]
pub(crate) mod test_xml;
#[cfg(feature = "union")]
pub mod union;
pub mod urdf;
pub mod usda;

pub use crate::atomic::{remove_pending_temporaries, write_atomic, Staging};

/// Fails with `InvalidInput` naming `object`, the first value that is NaN or infinite and
/// its place (`describe(position in values)`, e.g. "vertex 3 z"). The one finiteness check of
/// every writer.
pub(crate) fn ensure_finite(
    object: &str,
    values: impl IntoIterator<Item = f32>,
    describe: impl Fn(usize) -> String,
) -> std::io::Result<()> {
    match values.into_iter().enumerate().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((k, value)) => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{object}: {} is {value}, not a finite number (a config value far out of range, \
                 such as ground_bottom = -1e300, gives such geometry)",
                describe(k)
            ),
        )),
    }
}

/// Fails with `InvalidInput` naming the mesh and the vertex if any vertex coordinate is NaN
/// or infinite.
pub(crate) fn check_finite(mesh: &crate::mesh::TerrainMesh) -> std::io::Result<()> {
    for (name, m) in mesh.objects() {
        ensure_finite(
            &format!("the {name} mesh"),
            m.vertices.iter().flat_map(|v| v.to_array()),
            |k| format!("vertex {} {}", k / 3, ["x", "y", "z"][k % 3]),
        )?;
    }
    Ok(())
}

/// Fixtures shared by the format modules' tests.
#[cfg(test)]
pub(crate) mod test_support {
    use crate::mesh::TerrainMesh;
    use crate::{generate, Config, Terrain, TileLibrary};

    /// A default-config terrain of `w × w` tiles.
    pub fn terrain(w: usize, seed: u64) -> Terrain {
        let config = Config {
            grid: (w, w),
            ..Config::default()
        };
        generate(&TileLibrary::default(), &config, seed).unwrap()
    }

    /// The mesh of a 3 × 3 terrain with ground and overhangs.
    pub fn small_mesh() -> TerrainMesh {
        terrain(3, 1).to_mesh()
    }

    /// What `write` puts out for `mesh`.
    pub fn written(
        write: fn(&mut dyn std::io::Write, &TerrainMesh) -> std::io::Result<()>,
        mesh: &TerrainMesh,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        write(&mut out, mesh).unwrap();
        out
    }
}
