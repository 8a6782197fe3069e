//! Atomic file writes, shared by every writer of the crate (exports, previews, reports, batch
//! manifests): output goes to a temporary file beside the target, which is renamed over the
//! target only once it is complete (and, for several files, once all are complete), so a failed
//! run never leaves a partial file. Output paths that are not regular files (a device, FIFO or
//! socket) are never opened or replaced. Each live temporary is registered process-wide, so
//! that [`remove_pending_temporaries`] can delete them when the process is interrupted, and the
//! first write into a folder removes the temporaries that dead processes left there.
//!
//! This module sits below every module that writes files; [`crate::export`] re-exports its
//! public items.

use std::collections::BTreeSet;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::error::{Error, Result};

/// Locks `m`, taking over the data if another thread panicked while holding it (the sets
/// guarded here stay valid whatever a writer was doing).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The temporary files of this process that exist now (created, neither committed nor
/// removed), and whether [`remove_pending_temporaries`] has run.
struct Registry {
    live: BTreeSet<PathBuf>,
    stopped: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    live: BTreeSet::new(),
    stopped: false,
});

/// Deletes every temporary file this process has staged and not yet committed, and makes any
/// later staging in this process fail, so that no new temporary appears before it exits.
/// Returns how many files it removed.
///
/// Meant for a SIGINT/SIGTERM handler that runs on an ordinary thread (as the `ctrlc` and
/// `signal-hook` crates arrange) just before the process exits: it is safe to call while other
/// threads are writing. A temporary file is created and registered under one lock, and the
/// lock is never held while user code runs, so the call waits at most for one file creation or
/// rename and cannot deadlock. Writers whose temporary was removed fail with an error; their
/// targets keep their old content.
pub fn remove_pending_temporaries() -> usize {
    let mut registry = lock(&REGISTRY);
    registry.stopped = true;
    let live = std::mem::take(&mut registry.live);
    live.iter()
        .filter(|p| std::fs::remove_file(p).is_ok())
        .count()
}

/// Creates the temporary file `tmp` and registers it, under the registry's lock.
fn create_registered(tmp: &Path) -> std::io::Result<std::fs::File> {
    let mut registry = lock(&REGISTRY);
    if registry.stopped {
        return Err(std::io::Error::other(
            "the process is stopping (its temporary files were removed); nothing more is written",
        ));
    }
    let file = std::fs::File::create(tmp)?;
    registry.live.insert(tmp.to_path_buf());
    Ok(file)
}

/// Forgets `tmp` (committed or removed).
fn unregister(tmp: &Path) {
    lock(&REGISTRY).live.remove(tmp);
}

/// Several files written all-or-nothing: each is staged in a temporary file beside its target
/// and all are renamed into place by [`Staging::commit`]. Dropping an uncommitted staging
/// removes its temporary files, so a failure leaves no output at all.
#[derive(Debug, Default)]
pub struct Staging {
    pending: Vec<(PathBuf, PathBuf)>,
}

/// The marker between a target's file name and the writer's identity in a temporary's name.
const TMP_MARK: &str = ".tmp-";

/// The folder `path` is written in.
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A short tag of the space this process's id is valid in (the machine's boot and the PID
/// namespace), so that a temporary left by a process on another machine or in another
/// container sharing the folder is never taken for one of a dead local process. `None` where
/// it cannot be known (other OSes than Linux): such temporaries are never removed by age.
fn pid_space() -> Option<u32> {
    static SPACE: std::sync::OnceLock<Option<u32>> = std::sync::OnceLock::new();
    *SPACE.get_or_init(|| {
        if !cfg!(target_os = "linux") {
            return None;
        }
        let boot = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").ok()?;
        let ns = std::fs::read_link("/proc/self/ns/pid").ok()?;
        let text = format!("{}|{}", boot.trim(), ns.display());
        Some(crate::rng::hash_str(&text) as u32)
    })
}

fn temp_path(path: &Path) -> PathBuf {
    // unique per process, call and moment, so that processes on several machines writing
    // into one shared folder (batch shards) never share a temporary file
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let count = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let space = pid_space().map_or(String::new(), |s| format!("-{s:08x}"));
    folder_of(path).join(format!(
        ".{}{TMP_MARK}{}-{count}-{nanos}{space}",
        name.unwrap_or_else(|| "out".into()),
        std::process::id()
    ))
}

/// A temporary file's name taken apart: the target's file name and, when the name has this
/// version's full form, the writer's process id and the tag of the space that id is valid in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TempName<'a> {
    /// The file name of the target the temporary would have become.
    pub target: &'a str,
    /// The writing process (`None` for a name of another form, e.g. an older version's).
    pub pid: Option<u32>,
    /// [`pid_space`] of the writer (`None` if unknown).
    pub space: Option<u32>,
}

impl<'a> TempName<'a> {
    /// Parses `.{target}.tmp-{rest}`, `None` for any other name; the writer is known when
    /// `rest` is `{pid}-{count}-{nanos}[-{space}]`.
    pub(crate) fn parse(name: &'a str) -> Option<TempName<'a>> {
        let rest = name.strip_prefix('.')?;
        let at = rest.rfind(TMP_MARK)?;
        let (target, tail) = (&rest[..at], &rest[at + TMP_MARK.len()..]);
        if target.is_empty() {
            return None;
        }
        let (pid, space) = Self::writer(tail).unzip();
        Some(TempName {
            target,
            pid,
            space: space.flatten(),
        })
    }

    /// The pid and space tag of `{pid}-{count}-{nanos}[-{space}]`.
    fn writer(tail: &str) -> Option<(u32, Option<u32>)> {
        let parts: Vec<&str> = tail.split('-').collect();
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if !(3..=4).contains(&parts.len()) || !parts[..3].iter().all(|p| digits(p)) {
            return None;
        }
        let space = match parts.get(3) {
            Some(s) if s.len() == 8 => Some(u32::from_str_radix(s, 16).ok()?),
            Some(_) => return None,
            None => None,
        };
        Some((parts[0].parse().ok()?, space))
    }

    /// Whether the writer is known to be gone: it ran in this process's PID space (same boot,
    /// same PID namespace) and no process with its id exists now. Always `false` off Linux.
    pub(crate) fn writer_is_dead(&self) -> bool {
        let Some(pid) = self.pid else {
            return false;
        };
        cfg!(target_os = "linux")
            && self.space.is_some()
            && self.space == pid_space()
            && pid != std::process::id()
            && !Path::new(&format!("/proc/{pid}")).exists()
    }
}

/// Removes the temporary files in `dir` (not registered by this process) for which `doomed`
/// says so; other files and unreadable folders are left alone. The one place that deletes
/// leftovers: batch resume and the first write into a folder both call it.
pub(crate) fn remove_temporaries(dir: &Path, doomed: impl Fn(&TempName) -> bool) {
    let Ok(listing) = std::fs::read_dir(dir) else {
        return;
    };
    for item in listing.flatten() {
        let name = item.file_name();
        let Some(parsed) = name.to_str().and_then(TempName::parse) else {
            continue;
        };
        let path = item.path();
        if doomed(&parsed) && !lock(&REGISTRY).live.contains(&path) {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// On the first write into `dir` in this process, removes the temporaries that dead local
/// processes left there (once per folder, so that a batch of many files does not list its
/// folder for each).
fn sweep_once(dir: &Path) {
    static SWEPT: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
    let key = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    if lock(&SWEPT).insert(key) {
        remove_temporaries(dir, |t| t.writer_is_dead());
    }
}

/// Refuses an existing `path` that is not a regular file: a folder, or a device node, FIFO or
/// socket (which a rename would replace and a write might block on).
fn check_target(path: &Path) -> std::io::Result<()> {
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    if meta.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "the output path is a folder; give a file name",
        ));
    }
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "the output path exists and is a {}, not a regular file; give a regular file \
                 or a new name",
                special_kind(&meta)
            ),
        ));
    }
    Ok(())
}

/// What kind of non-regular file `meta` describes, in words.
fn special_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_char_device() {
            return "character device";
        }
        if t.is_block_device() {
            return "block device";
        }
        if t.is_fifo() {
            return "FIFO (named pipe)";
        }
        if t.is_socket() {
            return "socket";
        }
    }
    let _ = meta;
    "special file"
}

fn write_temp(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<PathBuf> {
    let fail = |cause| Error::Write {
        path: path.to_path_buf(),
        cause,
    };
    check_target(path).map_err(fail)?;
    sweep_once(folder_of(path));
    let tmp = temp_path(path);
    let file = create_registered(&tmp).map_err(fail)?;
    let result = (|| {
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
            unregister(&tmp);
            Err(fail(e))
        }
    }
}

impl Staging {
    /// Writes `path`'s content to its temporary file; returns the size in bytes.
    ///
    /// Fails, creating nothing, if `path` exists and is not a regular file (a folder, device,
    /// FIFO or socket).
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

    /// Moves every staged file into place. A target that became a non-regular file since it
    /// was staged is refused, not replaced.
    pub fn commit(mut self) -> Result<()> {
        // one at a time, so that on an error the rest stay pending and Drop removes them
        while !self.pending.is_empty() {
            let (tmp, path) = self.pending.remove(0);
            let moved = check_target(&path).and_then(|()| std::fs::rename(&tmp, &path));
            if moved.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            unregister(&tmp);
            moved.map_err(|cause| Error::Write { path, cause })?;
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        for (tmp, _) in &self.pending {
            let _ = std::fs::remove_file(tmp);
            unregister(tmp);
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

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(unix)]
    use std::os::unix::fs::FileTypeExt;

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

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn staged_files_are_registered_until_committed_or_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let live = || lock(&REGISTRY).live.clone();
        let mut staging = Staging::default();
        staging
            .stage(dir.path().join("a.obj"), |w| w.write_all(b"a"))
            .unwrap();
        let tmp = staging.pending[0].0.clone();
        assert!(tmp.exists() && live().contains(&tmp));
        let parsed = TempName::parse(tmp.file_name().unwrap().to_str().unwrap()).unwrap();
        assert_eq!(
            (parsed.target, parsed.pid),
            ("a.obj", Some(std::process::id()))
        );
        assert!(!parsed.writer_is_dead(), "this process is alive");
        staging.commit().unwrap();
        assert!(!tmp.exists() && !live().contains(&tmp));
        assert_eq!(names(dir.path()), ["a.obj"]);
        let mut staging = Staging::default();
        staging
            .stage(dir.path().join("b.obj"), |w| w.write_all(b"b"))
            .unwrap();
        let tmp = staging.pending[0].0.clone();
        drop(staging);
        assert!(!tmp.exists() && !live().contains(&tmp));
        assert_eq!(names(dir.path()), ["a.obj"]);
    }

    #[test]
    fn temporary_names_parse_back_and_other_names_do_not() {
        let p = temp_path(Path::new("out/x.tmp-1-2-3.obj"));
        let name = p.file_name().unwrap().to_str().unwrap();
        let t = TempName::parse(name).unwrap();
        assert_eq!(t.target, "x.tmp-1-2-3.obj");
        assert_eq!(t.pid, Some(std::process::id()));
        assert_eq!(t.space, pid_space());
        for other in ["x.obj", ".x.obj", ".tmp-1-2-3", "x.obj.tmp-1-2-3"] {
            assert_eq!(TempName::parse(other), None, "{other}");
        }
        // other forms of the tail: the target is known, the writer is not
        for other in [
            ".x.obj.tmp-",
            ".x.obj.tmp-12-3",
            ".x.obj.tmp-12-3-4-zz",
            ".x.obj.tmp-a-3-4",
            ".x.obj.tmp-1-2-3-0000000g",
            ".x.obj.tmp-99999999999-2-3",
        ] {
            let t = TempName::parse(other).unwrap();
            assert_eq!((t.target, t.pid, t.space), ("x.obj", None, None), "{other}");
            assert!(!t.writer_is_dead());
        }
        assert_eq!(
            TempName::parse(".x.obj.tmp-12-3-4"),
            Some(TempName {
                target: "x.obj",
                pid: Some(12),
                space: None
            })
        );
    }

    /// The id of a process that has exited.
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn the_first_write_into_a_folder_removes_temporaries_of_dead_local_processes_only() {
        let dir = tempfile::tempdir().unwrap();
        let space = pid_space().map(|s| format!("-{s:08x}")).unwrap();
        let dead = format!(".x.obj.tmp-{}-0-1{space}", dead_pid());
        // pid 1 always exists; a foreign space (another machine or container) and an untagged
        // name (another OS) cannot be judged, so they stay
        let kept = [
            format!(".x.obj.tmp-1-0-1{space}"),
            format!(
                ".x.obj.tmp-{}-0-1-{:08x}",
                dead_pid(),
                pid_space().unwrap() ^ 1
            ),
            format!(".x.obj.tmp-{}-0-1", dead_pid()),
            "x.obj.tmp-5-0-1".to_string(),
        ];
        for n in kept.iter().chain([&dead]) {
            std::fs::write(dir.path().join(n), "left over").unwrap();
        }
        write_atomic(dir.path().join("y.obj"), |w| w.write_all(b"y")).unwrap();
        let mut expected: Vec<String> = kept.to_vec();
        expected.push("y.obj".into());
        expected.sort();
        assert_eq!(names(dir.path()), expected);
    }

    #[cfg(unix)]
    #[test]
    fn special_files_are_refused_as_targets_and_left_alone() {
        let e = write_atomic("/dev/null", |w| w.write_all(b"x")).unwrap_err();
        let text = e.report();
        assert!(
            text.contains("/dev/null") && text.contains("regular file or a new name"),
            "{text}"
        );
        assert!(text.contains("character device"), "{text}");
        assert!(std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        let dir = tempfile::tempdir().unwrap();
        let e = write_atomic(dir.path(), |w| w.write_all(b"x")).unwrap_err();
        assert!(e.report().contains("folder"), "{}", e.report());
        assert!(names(dir.path()).is_empty());
    }
}
