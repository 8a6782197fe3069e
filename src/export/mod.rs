//! File exports derived from a terrain's meshes, solids and maps, and the atomic writes they
//! all use: output goes to a temporary file beside the target, which is renamed over the target
//! only once it is complete (and, for several files, once all are complete), so a failed run
//! never leaves a partial file. [`bundle`] picks formats by name or extension and writes
//! several at once; the other modules are one format each.

pub mod artifact;
pub mod bundle;
pub mod glb;
pub mod meta;
pub mod mjcf;
pub mod npy;
pub mod obj;
pub mod ply;
pub mod raster;
pub mod stl;
pub mod urdf;
pub mod usda;

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{Error, Result};

/// Fails with `InvalidInput` naming the mesh if any vertex coordinate is NaN or infinite.
pub(crate) fn check_finite(mesh: &crate::mesh::TerrainMesh) -> std::io::Result<()> {
    for (name, m) in mesh.objects() {
        if m.vertices.iter().any(|v| !v.is_finite()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("the {name} mesh has a vertex coordinate that is not finite"),
            ));
        }
    }
    Ok(())
}

/// Several files written all-or-nothing: each is staged in a temporary file beside its target
/// and all are renamed into place by [`Staging::commit`]. Dropping an uncommitted staging
/// removes its temporary files, so a failure leaves no output at all.
#[derive(Debug, Default)]
pub struct Staging {
    pending: Vec<(std::path::PathBuf, std::path::PathBuf)>,
}

fn temp_path(path: &Path) -> std::path::PathBuf {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // unique per process, call and moment, so that processes on several machines writing
    // into one shared folder (batch shards) never share a temporary file
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let count = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    dir.join(format!(
        ".{}.tmp-{}-{count}-{nanos}",
        name.unwrap_or_else(|| "out".into()),
        std::process::id()
    ))
}

fn write_temp(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<std::path::PathBuf> {
    let fail = |cause| Error::Write {
        path: path.to_path_buf(),
        cause,
    };
    if path.is_dir() {
        return Err(fail(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "the output path is a folder; give a file name",
        )));
    }
    let tmp = temp_path(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        // no fsync: the rename makes the file appear whole or not at all if the process dies;
        // a machine crash can still lose recent files, which batch resumption detects by size
        w.flush()
    })();
    match result {
        Ok(()) => Ok(tmp),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(fail(e))
        }
    }
}

impl Staging {
    /// Writes `path`'s content to its temporary file; returns the size in bytes.
    pub fn stage(
        &mut self,
        path: impl AsRef<Path>,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<u64> {
        let path = path.as_ref();
        let tmp = write_temp(path, write)?;
        self.pending.push((tmp.clone(), path.to_path_buf()));
        std::fs::metadata(&tmp)
            .map(|m| m.len())
            .map_err(|cause| Error::Write {
                path: path.to_path_buf(),
                cause,
            })
    }

    /// Takes over `other`'s staged files (they are committed, or removed, with these).
    pub fn append(&mut self, mut other: Staging) {
        self.pending.append(&mut other.pending);
    }

    /// Moves every staged file into place.
    pub fn commit(mut self) -> Result<()> {
        for (tmp, path) in std::mem::take(&mut self.pending) {
            std::fs::rename(&tmp, &path).map_err(|cause| Error::Write { path, cause })?;
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        for (tmp, _) in &self.pending {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Writes a file atomically: `write` fills a buffered temporary file in the same folder,
/// which then replaces `path`. On any error the temporary file is removed and `path` is left
/// as it was.
pub fn write_atomic(
    path: impl AsRef<Path>,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut staging = Staging::default();
    staging.stage(path, write)?;
    staging.commit()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_writes_leave_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.txt");
        std::fs::write(&target, "old").unwrap();
        let e = write_atomic(&target, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("a.txt"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&target, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        let e = write_atomic(dir.path().join("missing/x.obj"), |w| w.write_all(b"x")).unwrap_err();
        assert!(e.to_string().contains("missing/x.obj"), "{e}");
    }
}
