//! Where the commands write and how they report it: `--out` as one file or a folder, folders
//! made for a run and removed again if it fails, the list of files printed with their sizes,
//! worker thread pools and progress bars.

use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use terraingen::export::bundle::{save, Artifact, Exporter, WrittenFile};

use crate::flags::{usage, ExportArgs};

fn create_dir(dir: &Path) -> Result<()> {
    if !dir.as_os_str().is_empty() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    Ok(())
}

/// Runs `write` after creating `dir` (and any missing parents) if needed; if it fails, the
/// folders it created are removed again (they are empty: writes are all-or-nothing).
pub(crate) fn in_new_dir<T>(dir: &Path, write: impl FnOnce() -> Result<T>) -> Result<T> {
    let created: Vec<&Path> = dir
        .ancestors()
        .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
        .collect();
    create_dir(dir)?;
    let result = write();
    if result.is_err() {
        for d in created {
            let _ = std::fs::remove_dir(d);
        }
    }
    result
}

/// Where `--out` puts one terrain's files: one file whose format follows its extension, or a
/// folder (with `--formats`, a trailing slash, or an existing folder).
pub(crate) struct Output {
    /// The `--out` path.
    path: PathBuf,
    /// Whether it is a folder.
    as_dir: bool,
    /// What is written: the one file's artifact, or those of `--formats` (or the default).
    artifacts: Vec<Artifact>,
}

impl Output {
    /// Checks `--out` (and `--formats`) before any work is done; a wrong one is a usage error.
    pub(crate) fn new(path: &Path, export: &ExportArgs) -> Result<Output> {
        let trailing_slash = path
            .as_os_str()
            .to_string_lossy()
            .ends_with(['/', std::path::MAIN_SEPARATOR]);
        let as_dir = export.formats.is_some() || path.is_dir() || trailing_slash;
        let artifacts = if !as_dir {
            // fail on an unknown extension before doing any work
            vec![Artifact::from_path(path).map_err(|e| usage(format!("--out: {e}")))?]
        } else if !trailing_slash && path.extension().is_some() && !path.is_dir() {
            return Err(usage(format!(
                "--formats writes several files into a folder, but --out {} looks like a file; \
                 give a folder such as out/",
                path.display()
            )));
        } else {
            export.artifacts()?
        };
        Ok(Output {
            path: path.to_path_buf(),
            as_dir,
            artifacts,
        })
    }

    /// An `--out` that is always a folder (`course --all`).
    pub(crate) fn folder(path: &Path, export: &ExportArgs) -> Result<Output> {
        Ok(Output {
            path: path.to_path_buf(),
            as_dir: true,
            artifacts: export.artifacts()?,
        })
    }

    /// The artifacts asked for (without their companions).
    pub(crate) fn artifacts(&self) -> &[Artifact] {
        &self.artifacts
    }

    /// The folder the files go into.
    pub(crate) fn dir(&self) -> &Path {
        if self.as_dir {
            &self.path
        } else {
            self.path.parent().unwrap_or(Path::new(""))
        }
    }

    /// Every path a write with stem `name` would create, companions included.
    fn paths(&self, name: &str) -> Vec<PathBuf> {
        let (dir, stem, mut paths) = if self.as_dir {
            (self.path.as_path(), name.to_string(), Vec::new())
        } else {
            let stem = self.path.file_stem().unwrap_or_default();
            (
                self.dir(),
                stem.to_string_lossy().into_owned(),
                vec![self.path.clone()],
            )
        };
        let mut named: Vec<Artifact> = if self.as_dir {
            self.artifacts.clone()
        } else {
            Vec::new()
        };
        named.extend(self.artifacts.iter().flat_map(|a| a.companions()));
        paths.extend(named.iter().map(|a| dir.join(a.file_name(&stem))));
        paths
    }

    /// Fails (usage error) if `picture`, written beside the outputs with stem `name`, would
    /// replace one of them.
    pub(crate) fn check_clash(&self, picture: &Path, name: &str) -> Result<()> {
        fn parts(p: &Path) -> Vec<Component<'_>> {
            p.components().filter(|c| *c != Component::CurDir).collect()
        }
        if let Some(clash) = self.paths(name).iter().find(|o| parts(o) == parts(picture)) {
            return Err(usage(format!(
                "--preview {} would overwrite an output file ({}); give the picture another name",
                picture.display(),
                clash.display()
            )));
        }
        Ok(())
    }

    /// Writes the artifacts named after `name` into the folder, or the one file, creating the
    /// folder if needed (and removing it again if writing fails).
    pub(crate) fn write(&self, exporter: &Exporter, name: &str) -> Result<Vec<WrittenFile>> {
        in_new_dir(self.dir(), || {
            Ok(if self.as_dir {
                exporter.write(&self.artifacts, &self.path, name)?
            } else {
                save(exporter, &self.path)?
            })
        })
    }

    /// Prints every file written, with its size.
    pub(crate) fn print(&self, files: &[WrittenFile]) {
        print_files(self.dir(), files);
    }
}

/// Prints `files`, written into `dir`, one a line with its size.
pub(crate) fn print_files(dir: &Path, files: &[WrittenFile]) {
    for f in files {
        print_file(&dir.join(&f.path), f.bytes);
    }
}

/// Prints one file written, with its size, as [`print_files`] does.
pub(crate) fn print_file(path: &Path, bytes: u64) {
    println!("  {} ({bytes} bytes)", path.display());
}

/// A rayon pool of `jobs` threads (default: one per core); `--jobs` is bounded at parse time.
pub(crate) fn thread_pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        pool = pool.num_threads(j);
    }
    pool.build().context("cannot start the worker threads")
}

/// A progress bar over `total` items called `unit`, with rate, elapsed time and ETA.
pub(crate) fn progress_bar(total: usize, unit: &str) -> Result<ProgressBar> {
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  elapsed {{elapsed}}  ETA {{eta}}"
        ))
        .context("progress bar template")?,
    );
    Ok(bar)
}

/// `n` followed by `one` or `many` as the count asks ("1 trial", "2 trials").
pub(crate) fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}
