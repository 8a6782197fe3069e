//! Batch generation: many terrains with seeds derived from one, in parallel, shardable across
//! machines, with a resumable manifest.
//!
//! Terrain `k` of a batch with seed `S` gets seed [`terrain_seed`]`(S, k)`, level
//! `k mod levels` (see [`crate::levels`]) and files `terrain_{k:06}.*`; nothing about it depends
//! on the thread count or on which shard makes it. Shard `i/n` makes the terrains with
//! `k mod n = i`. A folder holds:
//! - `batch.json`: the run's parameters (count, seed, levels, formats, options, config); a run
//!   into a folder whose `batch.json` differs is refused;
//! - `manifest.jsonl` (or `manifest-{i}-of-{n}.jsonl` for a shard): one JSON line per terrain,
//!   sorted by index, written atomically at the end; [`merge_manifests`] joins the shard
//!   manifests into the single `manifest.jsonl` an unsharded run writes;
//! - while running, a journal `.manifest….jsonl.partial` that gets a line as each terrain is
//!   finished. An interrupted run resumes from the manifest and journal: entries whose files
//!   are all present with the recorded sizes are skipped.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::atomic::{remove_temporaries, write_atomic};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::export::bundle::{Artifact, ExportOptions, Exporter, WrittenFile};
use crate::generate::Generator;
use crate::levels::{difficulty, graded};
use crate::rng;
use crate::tiles::TileLibrary;

/// The most terrains a batch may have: each one is a manifest entry held in memory while the
/// batch runs and when shard manifests are merged.
pub const MAX_COUNT: usize = 100_000_000;

/// The most difficulty levels a batch may have: each level prepares its own generator.
pub const MAX_LEVELS: usize = 1000;

/// [`Error::TooLarge`] for the batch parameter `what` = `value`, which needs `value` `unit`.
fn too_large(what: &str, value: usize, unit: &str, limit: usize) -> Error {
    Error::TooLarge {
        what: what.into(),
        value: value.to_string(),
        needed: format!("{value} {unit}"),
        limit: format!("{limit} {unit}"),
    }
}

/// The seed of terrain `index` of a batch with seed `seed`.
pub fn terrain_seed(seed: u64, index: usize) -> u64 {
    rng::derive(seed, &[rng::tag::BATCH, index as u64])
}

/// The file stem of terrain `index`.
pub fn stem(index: usize) -> String {
    format!("terrain_{index:06}")
}

/// One part of a batch split across machines: terrains with `k mod count = index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n` (e.g. `0/4` for the first of four).
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = || {
            Error::config(
                "shard",
                s,
                "i/n with 0 <= i < n, e.g. 0/4 .. 3/4 for four machines (a job array index)",
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether terrain `k` belongs to this shard.
    pub fn contains(&self, k: usize) -> bool {
        k % self.count == self.index
    }

    /// The manifest file name of this shard.
    pub fn manifest_name(&self) -> String {
        if self.count == 1 {
            "manifest.jsonl".into()
        } else {
            format!("manifest-{}-of-{}.jsonl", self.index, self.count)
        }
    }
}

/// What a batch makes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchSpec {
    /// Number of terrains.
    pub count: usize,
    /// Batch seed.
    pub seed: u64,
    /// Difficulty levels (1: every terrain at the config's full ranges).
    pub levels: usize,
    /// Files per terrain.
    pub artifacts: Vec<Artifact>,
    /// Export options.
    pub options: ExportOptions,
    /// Generation config (before grading by level).
    pub config: Config,
}

/// The parameters file of a batch folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct RunInfo {
    schema: String,
    version: String,
    #[serde(flatten)]
    spec: BatchSpec,
}

/// Counters of one terrain, in the manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EntryStats {
    /// Distinct tile types used.
    pub distinct_tiles: usize,
    /// Overhangs placed.
    pub overhangs: usize,
    /// WFC attempts.
    pub wfc_attempts: u32,
    /// WFC backtracks.
    pub wfc_backtracks: u64,
    /// Spawn points found (0 means the config's `sites` test fails everywhere in the spawn
    /// area).
    pub spawns: usize,
    /// Goal points found.
    pub goals: usize,
}

/// One manifest line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Index in the batch.
    pub index: usize,
    /// The terrain's seed.
    pub seed: u64,
    /// Difficulty level.
    pub level: usize,
    /// Difficulty in [0, 1].
    pub difficulty: f64,
    /// Files written, relative to the batch folder.
    pub files: Vec<WrittenFile>,
    /// Counters.
    pub stats: EntryStats,
}

/// A prepared batch run into one folder.
pub struct Batch<'a> {
    spec: BatchSpec,
    shard: Shard,
    dir: PathBuf,
    generators: Vec<(Config, Generator<'a>)>,
}

fn batch_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Batch {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |cause| Error::Write {
        path: path.to_path_buf(),
        cause,
    }
}

impl<'a> Batch<'a> {
    /// Validates `spec`, prepares one generator per level, creates `dir` and records (or checks)
    /// its `batch.json`.
    pub fn new(
        library: &'a TileLibrary,
        spec: BatchSpec,
        shard: Shard,
        dir: &Path,
    ) -> Result<Self> {
        if spec.count == 0 {
            return Err(Error::config("count", 0, "1 to 100000000 terrains"));
        }
        if spec.count > MAX_COUNT {
            return Err(too_large(
                "count",
                spec.count,
                "manifest entries",
                MAX_COUNT,
            ));
        }
        if spec.levels == 0 {
            return Err(Error::config("levels", 0, "1 to 1000"));
        }
        if spec.levels > MAX_LEVELS {
            return Err(too_large("levels", spec.levels, "generators", MAX_LEVELS));
        }
        if spec.artifacts.is_empty() {
            return Err(Error::config("formats", "(none)", "at least one format"));
        }
        spec.options.validate(&spec.artifacts, &spec.config)?;
        // the top level has the config as given; the others share its rules
        let top = Generator::new(library, &spec.config)?;
        let mut generators = Vec::with_capacity(spec.levels);
        for level in 0..spec.levels {
            let config = graded(&spec.config, library, level, spec.levels);
            let generator = top.for_config(&config)?;
            generators.push((config, generator));
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let info = RunInfo {
            schema: "terraingen.batch/1".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            spec: spec.clone(),
        };
        let text =
            serde_json::to_string_pretty(&info).map_err(|e| batch_err(dir, e.to_string()))? + "\n";
        let path = dir.join("batch.json");
        match std::fs::read_to_string(&path) {
            Ok(old) if old == text => {}
            Ok(_) => {
                return Err(batch_err(
                    dir,
                    "it already holds a batch made with other parameters (see its batch.json); \
                     write to another folder, or delete that one to start over",
                ))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                write_atomic(&path, |w| w.write_all(text.as_bytes()))?
            }
            Err(cause) => return Err(Error::Read { path, cause }),
        }
        Ok(Batch {
            spec,
            shard,
            dir: dir.to_path_buf(),
            generators,
        })
    }

    /// Indices this shard makes, ascending.
    pub fn indices(&self) -> Vec<usize> {
        (self.shard.index..self.spec.count)
            .step_by(self.shard.count)
            .collect()
    }

    /// Path of this shard's manifest.
    pub fn manifest_path(&self) -> PathBuf {
        self.dir.join(self.shard.manifest_name())
    }

    fn journal_path(&self) -> PathBuf {
        self.dir
            .join(format!(".{}.partial", self.shard.manifest_name()))
    }

    /// Entries already complete in the folder (from the manifest and the journal of an
    /// interrupted run) whose files are all present with their recorded sizes.
    pub fn completed(&self) -> Result<BTreeMap<usize, Entry>> {
        let mut done = BTreeMap::new();
        for path in [self.manifest_path(), self.journal_path()] {
            let text = match std::fs::read_to_string(&path) {
                Ok(t) => t,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(cause) => return Err(Error::Read { path, cause }),
            };
            // a torn last line (the run was killed mid-write) does not parse and is redone
            for line in text.lines() {
                let Ok(e) = serde_json::from_str::<Entry>(line) else {
                    continue;
                };
                if self.is_complete(&e) {
                    done.insert(e.index, e);
                }
            }
        }
        Ok(done)
    }

    fn is_complete(&self, e: &Entry) -> bool {
        e.index < self.spec.count
            && self.shard.contains(e.index)
            && e.seed == terrain_seed(self.spec.seed, e.index)
            && e.files.iter().all(|f| {
                std::fs::metadata(self.dir.join(&f.path)).is_ok_and(|m| m.len() == f.bytes)
            })
    }

    /// Makes one terrain and its files.
    pub fn make(&self, index: usize) -> Result<Entry> {
        let level = index % self.spec.levels;
        let (config, generator) = &self.generators[level];
        let seed = terrain_seed(self.spec.seed, index);
        let terrain = generator.generate(seed)?;
        let exporter = Exporter::new(&terrain, config, self.spec.options)?;
        let files = exporter.write(&self.spec.artifacts, &self.dir, &stem(index))?;
        let sites = exporter.sites()?;
        Ok(Entry {
            index,
            seed,
            level,
            difficulty: difficulty(level, self.spec.levels),
            files,
            stats: EntryStats {
                distinct_tiles: terrain.grid.distinct(),
                overhangs: terrain.overhangs().len(),
                wfc_attempts: terrain.stats.wfc.attempts,
                wfc_backtracks: terrain.stats.wfc.backtracks,
                spawns: sites.spawns.len(),
                goals: sites.goals.len(),
            },
        })
    }

    /// Makes every terrain of the shard not already complete, in parallel on the current rayon
    /// pool, calling `progress` after each; then writes the sorted manifest atomically and
    /// removes the journal. Returns all the shard's entries. On an error, the terrains finished
    /// so far stay in the journal, so running again resumes.
    pub fn run(&self, progress: impl Fn(&Entry) + Sync) -> Result<Vec<Entry>> {
        let mut done = self.completed()?;
        let todo: Vec<usize> = self
            .indices()
            .into_iter()
            .filter(|k| !done.contains_key(k))
            .collect();
        self.remove_stale_temporaries(&todo);
        let journal_path = self.journal_path();
        let journal = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&journal_path)
            .map_err(io_err(&journal_path))?;
        let journal = Mutex::new(journal);
        let made: Vec<Entry> = todo
            .par_iter()
            .map(|&k| {
                let entry = self.make(k)?;
                let mut line = serde_json::to_string(&entry)
                    .map_err(|e| batch_err(&journal_path, e.to_string()))?;
                line.push('\n');
                {
                    let mut j = journal.lock().unwrap_or_else(|p| p.into_inner());
                    j.write_all(line.as_bytes())
                        .and_then(|_| j.flush())
                        .map_err(io_err(&journal_path))?;
                }
                progress(&entry);
                Ok(entry)
            })
            .collect::<Result<_>>()?;
        for e in made {
            done.insert(e.index, e);
        }
        write_manifest(&self.manifest_path(), done.values())?;
        let _ = std::fs::remove_file(&journal_path);
        Ok(done.into_values().collect())
    }

    /// Removes temporary files that a killed run left for terrains in `todo` and for this
    /// shard's manifest (only this shard writes those, so a shard running beside it is not
    /// disturbed), and those of dead local processes.
    fn remove_stale_temporaries(&self, todo: &[usize]) {
        let todo: std::collections::BTreeSet<usize> = todo.iter().copied().collect();
        let manifest = self.shard.manifest_name();
        remove_temporaries(&self.dir, |t| {
            let index = t
                .target
                .strip_prefix("terrain_")
                .map(|rest| {
                    rest.chars()
                        .take_while(char::is_ascii_digit)
                        .collect::<String>()
                })
                .and_then(|digits| digits.parse::<usize>().ok());
            t.target == manifest || index.is_some_and(|k| todo.contains(&k)) || t.writer_is_dead()
        });
    }

    /// The batch's parameters.
    pub fn spec(&self) -> &BatchSpec {
        &self.spec
    }
}

fn write_manifest<'e>(path: &Path, entries: impl Iterator<Item = &'e Entry>) -> Result<()> {
    let mut text = String::new();
    for e in entries {
        text.push_str(&serde_json::to_string(e).map_err(|e| batch_err(path, e.to_string()))?);
        text.push('\n');
    }
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Joins the shard manifests `manifest-{i}-of-{n}.jsonl` of a finished sharded batch in `dir`
/// into `manifest.jsonl` (byte-identical to an unsharded run's), then removes them. Fails,
/// changing nothing, unless the shards are all there and cover every terrain exactly once.
pub fn merge_manifests(dir: &Path) -> Result<PathBuf> {
    let info_path = dir.join("batch.json");
    let text = std::fs::read_to_string(&info_path).map_err(|cause| Error::Read {
        path: info_path.clone(),
        cause,
    })?;
    let info: RunInfo = serde_json::from_str(&text)
        .map_err(|e| batch_err(&info_path, format!("not a terraingen batch.json: {e}")))?;
    let mut shards: BTreeMap<usize, Vec<(usize, PathBuf)>> = BTreeMap::new();
    let listing = std::fs::read_dir(dir).map_err(|cause| Error::Read {
        path: dir.to_path_buf(),
        cause,
    })?;
    for item in listing.flatten() {
        let name = item.file_name().to_string_lossy().into_owned();
        let parsed = name
            .strip_prefix("manifest-")
            .and_then(|r| r.strip_suffix(".jsonl"))
            .and_then(|r| r.split_once("-of-"))
            .and_then(|(i, n)| Some((i.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
        if let Some((i, n)) = parsed {
            shards.entry(n).or_default().push((i, item.path()));
        }
    }
    let (n, mut files) = match shards.len() {
        1 => shards.into_iter().next().unwrap_or_default(),
        0 => {
            // merging again after a merge is a no-op
            let merged = dir.join("manifest.jsonl");
            let lines = std::fs::read_to_string(&merged).map(|t| t.lines().count());
            if lines.is_ok_and(|n| n == info.spec.count) {
                return Ok(merged);
            }
            return Err(batch_err(
                dir,
                "no shard manifests (manifest-I-of-N.jsonl) to merge",
            ));
        }
        _ => {
            return Err(batch_err(
                dir,
                format!(
                    "shard manifests of different shard counts ({:?}); keep one set",
                    shards.keys().collect::<Vec<_>>()
                ),
            ))
        }
    };
    files.sort();
    let have: Vec<usize> = files.iter().map(|f| f.0).collect();
    if have != (0..n).collect::<Vec<_>>() {
        return Err(batch_err(
            dir,
            format!("shards {have:?} of {n} are there; every shard 0..{n} must finish first"),
        ));
    }
    let mut all = BTreeMap::new();
    for (_, path) in &files {
        let text = std::fs::read_to_string(path).map_err(|cause| Error::Read {
            path: path.clone(),
            cause,
        })?;
        for (line_no, line) in text.lines().enumerate() {
            let e: Entry = serde_json::from_str(line).map_err(|err| {
                batch_err(
                    path,
                    format!("line {}: not a manifest entry: {err}", line_no + 1),
                )
            })?;
            all.insert(e.index, e);
        }
    }
    let count = info.spec.count;
    if all.len() != count || all.keys().next_back().is_some_and(|&k| k + 1 != count) {
        return Err(batch_err(
            dir,
            format!(
                "the shard manifests hold {} of the batch's {count} terrains; re-run the \
                 unfinished shards (they resume)",
                all.len()
            ),
        ));
    }
    let out = dir.join("manifest.jsonl");
    write_manifest(&out, all.values())?;
    for (_, path) in files {
        let _ = std::fs::remove_file(path);
    }
    Ok(out)
}
