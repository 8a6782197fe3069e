//! Evaluations split across machines: `terraingen eval --shard i/n` runs the episodes `k` of
//! the table with `k mod n = i` (table order, [`crate::eval::table`]) and writes them, with
//! everything needed to rebuild the table (config, policies, courses, trials, seed, the
//! courses' feasibility), into `shard-i-of-n.json`; [`merge`] joins the `n` shard files of a
//! folder into the [`Table`] a single run computes, so its reports are byte-identical.
//!
//! Every shard runs the same trials a single run would (trials depend only on the seed, the
//! course and the trial number), so a job array of `n` machines can score many policies.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::episode::EpisodeResult;
use super::policy::PolicySource;
use super::table::{run_episodes, CourseSet, EvalConfig, Table};
use crate::batch::Shard;
use crate::courses::{CourseBuilder, CourseSpec};
use crate::{Error, Result};

/// Schema name of a shard file.
pub const SCHEMA: &str = "terraingen.eval-shard/1";

/// One shard's file: its episodes and the whole table's set-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalShard {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Crate version that wrote it (shards of different versions are not merged).
    pub version: String,
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
    /// The evaluation config.
    pub config: EvalConfig,
    /// The policy names, in column order.
    pub policies: Vec<String>,
    /// The courses, in row order.
    pub courses: Vec<CourseSpec>,
    /// Each course's feasibility.
    pub feasible: Vec<Option<bool>>,
    /// Trials per cell.
    pub trials: usize,
    /// The evaluation seed.
    pub seed: u64,
    /// This shard's episodes, `(k, result)` in ascending table order.
    pub episodes: Vec<(usize, EpisodeResult)>,
}

/// The file name of shard `shard`: `shard-{i}-of-{n}.json`.
pub fn file_name(shard: Shard) -> String {
    format!("shard-{}-of-{}.json", shard.index, shard.count)
}

/// `(i, n)` of a shard file name, `None` for any other name.
pub fn parse_file_name(name: &str) -> Option<(usize, usize)> {
    let (i, n) = name
        .strip_prefix("shard-")?
        .strip_suffix(".json")?
        .split_once("-of-")?;
    Some((i.parse().ok()?, n.parse().ok()?))
}

/// Runs shard `shard` of the evaluation [`crate::eval::table::evaluate_specs`] would run
/// with these arguments (in parallel on the current rayon pool, `progress` once per
/// episode).
#[allow(clippy::too_many_arguments)]
pub fn run(
    builder: &CourseBuilder,
    specs: &[CourseSpec],
    policies: &[Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<EvalShard> {
    let r = run_episodes(
        CourseSet::Specs(builder, specs),
        policies,
        cfg,
        trials,
        seed,
        shard,
        progress,
    )?;
    Ok(EvalShard {
        schema: SCHEMA.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        index: shard.index,
        count: shard.count,
        config: cfg.clone(),
        policies: policies.iter().map(|p| p.name().to_string()).collect(),
        courses: specs.to_vec(),
        feasible: r.feasible,
        trials,
        seed,
        episodes: r.episodes,
    })
}

impl EvalShard {
    /// Writes the shard into `dir` (created if missing) as [`file_name`], atomically;
    /// returns the path and size.
    pub fn write(&self, dir: &Path) -> Result<(PathBuf, u64)> {
        std::fs::create_dir_all(dir).map_err(|cause| Error::Write {
            path: dir.to_path_buf(),
            cause,
        })?;
        let path = dir.join(file_name(Shard {
            index: self.index,
            count: self.count,
        }));
        let text = serde_json::to_string(self)
            .map_err(|e| shard_err(&path, format!("cannot serialise: {e}")))?;
        crate::atomic::write_atomic(&path, |w| w.write_all(text.as_bytes()))?;
        Ok((path, text.len() as u64))
    }

    /// Whether `other` belongs to the same evaluation (everything but index and episodes).
    fn same_run(&self, other: &EvalShard) -> bool {
        self.schema == other.schema
            && self.version == other.version
            && self.count == other.count
            && self.config == other.config
            && self.policies == other.policies
            && self.courses == other.courses
            && self.feasible == other.feasible
            && self.trials == other.trials
            && self.seed == other.seed
    }
}

fn shard_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Batch {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The shard files (`shard-i-of-n.json`) in `dir`, sorted by name; empty if none (or no
/// such folder).
pub fn shard_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| parse_file_name(&e.file_name().to_string_lossy()).is_some())
        .map(|e| e.path())
        .collect();
    files.sort();
    files
}

/// Joins the shard files of `dir` into the table a single run computes, with its config.
/// Refuses, naming the problem, a folder without shards, shards of different evaluations or
/// shard counts, a missing or repeated shard, and episodes missing, repeated or outside a
/// shard's share.
pub fn merge(dir: &Path) -> Result<(Table, EvalConfig)> {
    let files = shard_files(dir);
    if files.is_empty() {
        return Err(shard_err(
            dir,
            "no eval shard files (shard-I-of-N.json) to merge",
        ));
    }
    let mut shards: Vec<(PathBuf, EvalShard)> = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(&path).map_err(|cause| Error::Read {
            path: path.clone(),
            cause,
        })?;
        let s: EvalShard = serde_json::from_str(&text)
            .map_err(|e| shard_err(&path, format!("not a terraingen eval shard: {e}")))?;
        if s.schema != SCHEMA {
            return Err(shard_err(
                &path,
                format!("schema {} is not {SCHEMA}", s.schema),
            ));
        }
        let named = path
            .file_name()
            .and_then(|n| parse_file_name(&n.to_string_lossy()));
        if named != Some((s.index, s.count)) || s.index >= s.count {
            return Err(shard_err(
                &path,
                format!(
                    "holds shard {}/{}, which its name does not say",
                    s.index, s.count
                ),
            ));
        }
        shards.push((path, s));
    }
    shards.sort_by_key(|(_, s)| s.index);
    let (first_path, first) = &shards[0];
    for (path, s) in &shards[1..] {
        if !first.same_run(s) {
            return Err(shard_err(
                path,
                format!(
                    "belongs to another evaluation than {} (config, policies, courses, trials, \
                     seed, shard count and version must all agree); keep one set",
                    first_path.display()
                ),
            ));
        }
    }
    let n = first.count;
    let have: Vec<usize> = shards.iter().map(|(_, s)| s.index).collect();
    if have != (0..n).collect::<Vec<_>>() {
        return Err(shard_err(
            dir,
            format!("shards {have:?} of {n} are there; every shard 0..{n} exactly once"),
        ));
    }
    let total = first.courses.len() * first.policies.len() * first.trials;
    let mut slots: Vec<Option<EpisodeResult>> = vec![None; total];
    for (path, s) in &shards {
        let shard = Shard {
            index: s.index,
            count: s.count,
        };
        let mut count = 0;
        for (k, e) in &s.episodes {
            if *k >= total || !shard.contains(*k) || slots[*k].is_some() {
                return Err(shard_err(
                    path,
                    format!("episode {k} is not this shard's or is there twice"),
                ));
            }
            slots[*k] = Some(e.clone());
            count += 1;
        }
        let want = (s.index..total).step_by(n).count();
        if count != want {
            return Err(shard_err(
                path,
                format!("holds {count} of the shard's {want} episodes"),
            ));
        }
    }
    let episodes = slots.into_iter().flatten().collect();
    let table = Table::assemble(
        first.policies.clone(),
        first.courses.clone(),
        &first.feasible,
        first.trials,
        first.seed,
        episodes,
    )?;
    Ok((table, first.config.clone()))
}
