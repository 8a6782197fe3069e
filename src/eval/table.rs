//! The success-rate table: every policy on every course for a number of trials, episodes in
//! parallel, results in a fixed order.
//!
//! Trial `t` of a course gets the seed `derive(seed, [EVAL, hash(course name), t])`; every
//! policy sees the same trials (start offsets and noise seeds), so their cells compare like
//! for like, and the table does not depend on the thread count or on which other courses run.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::episode::{run_episode, EpisodeConfig, EpisodeResult, Outcome, Trial};
use super::observe::ObservationConfig;
use super::policy::PolicySource;
use super::robot::RobotConfig;
use super::world::World;
use crate::courses::{Course, CourseKind, CourseParams, CourseSpec};
use crate::error::parse_ron;
use crate::rng::{derive, hash_str, stream};
use crate::{Error, Result};
use rand::Rng;

/// Seed tag of evaluation trials.
const EVAL: u64 = 0x4556_414c;

/// Everything that sets how an evaluation runs (`terraingen eval --config FILE.ron`; each part
/// has documented defaults).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// The robot model.
    pub robot: RobotConfig,
    /// The observations.
    pub observations: ObservationConfig,
    /// Episode rate, time limit, goal radius, start offsets.
    pub episode: EpisodeConfig,
    /// The benchmark courses and their sweeps.
    pub courses: CourseParams,
}

impl EvalConfig {
    /// Parses RON text; errors name `file`, line and column, or the field out of range.
    pub fn from_ron(text: &str, file: &str) -> Result<EvalConfig> {
        let cfg: EvalConfig = parse_ron(text, file)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and parses a RON file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<EvalConfig> {
        crate::error::load_file(path.as_ref(), EvalConfig::from_ron)
    }

    /// The config as pretty RON.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("// cannot serialise: {e}"))
    }

    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.robot.validate()?;
        self.observations.validate()?;
        self.episode.validate()?;
        self.courses.validate()
    }
}

/// The start and goal of trial `trial` on `course`.
pub fn trial(course: &Course, cfg: &EpisodeConfig, seed: u64, trial: usize) -> Trial {
    let words = [EVAL, hash_str(&course.spec.name()), trial as u64];
    let mut rng = stream(seed, &words);
    let (start, goal) = (course.start.truncate(), course.goal.truncate());
    let side = (goal - start).normalize_or_zero().perp();
    let offset = if cfg.start_jitter > 0.0 {
        rng.random_range(-cfg.start_jitter..=cfg.start_jitter)
    } else {
        0.0
    };
    Trial {
        start: start + side * offset,
        goal: goal + side * offset,
        seed: derive(seed, &[EVAL, words[1], trial as u64, 1]),
    }
}

/// One cell of the table: a policy on a course.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Index into [`Table::courses`].
    pub course: usize,
    /// Index into [`Table::policies`].
    pub policy: usize,
    /// Episodes that reached the goal.
    pub successes: usize,
    /// Fraction of episodes that reached the goal.
    pub success_rate: f64,
    /// Mean time to the goal of the successful episodes, s (`None` without any).
    pub mean_success_time: Option<f64>,
    /// Mean largest fraction of the way covered.
    pub mean_progress: f64,
    /// Episodes that fell.
    pub falls: usize,
    /// Episodes in which the trunk touched the world at least once.
    pub trunk_contacts: usize,
    /// Every episode, by trial.
    pub episodes: Vec<EpisodeResult>,
}

/// A finished evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Policy names, in the order given.
    pub policies: Vec<String>,
    /// The courses, in the order given.
    pub courses: Vec<CourseSpec>,
    /// Trials per cell.
    pub trials: usize,
    /// The evaluation seed.
    pub seed: u64,
    /// Cells, course-major (all policies of course 0, then course 1, ...).
    pub cells: Vec<Cell>,
}

impl Table {
    /// The cell of course `c` and policy `p`.
    pub fn cell(&self, c: usize, p: usize) -> &Cell {
        &self.cells[c * self.policies.len() + p]
    }

    /// The course indices of one kind, in order.
    pub fn courses_of(&self, kind: CourseKind) -> Vec<usize> {
        (0..self.courses.len())
            .filter(|&c| self.courses[c].kind == kind)
            .collect()
    }
}

/// The most episodes one evaluation may run (trials × courses × policies): each episode's
/// result is kept in the table, and at about 100 µs of robot time per step a million
/// episodes is already days of computing.
pub const MAX_EPISODES: usize = 1_000_000;

/// The number of episodes of `trials` trials of `policies` policies on `courses` courses,
/// checked before anything is allocated: at least one trial, at most [`MAX_EPISODES`]
/// episodes ([`Error::TooLarge`] names the trials, the product and the limit).
pub fn episode_count(courses: usize, policies: usize, trials: usize) -> Result<usize> {
    if trials == 0 {
        return Err(Error::config("trials", 0, "at least 1"));
    }
    let product = courses
        .checked_mul(policies)
        .and_then(|n| n.checked_mul(trials));
    match product {
        Some(n) if n <= MAX_EPISODES => Ok(n),
        _ => Err(Error::TooLarge {
            what: "trials".into(),
            value: trials.to_string(),
            needed: format!(
                "{} episodes ({trials} trials × {courses} courses × {policies} policies)",
                product.map_or_else(|| format!("more than {}", usize::MAX), |n| n.to_string())
            ),
            limit: format!("{MAX_EPISODES} episodes"),
        }),
    }
}

/// Runs every policy on every course `trials` times, in parallel on the current rayon pool;
/// `progress` is called once per finished episode. Fails before any work if the number of
/// episodes is 0 or over [`MAX_EPISODES`] ([`episode_count`]).
pub fn evaluate(
    courses: &[Course],
    policies: &[std::sync::Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Table> {
    cfg.validate()?;
    episode_count(courses.len(), policies.len(), trials)?;
    let worlds = courses
        .iter()
        .map(|c| World::new(&c.terrain))
        .collect::<Result<Vec<_>>>()?;
    let np = policies.len();
    let jobs: Vec<(usize, usize, usize)> = (0..courses.len())
        .flat_map(|c| (0..np).flat_map(move |p| (0..trials).map(move |t| (c, p, t))))
        .collect();
    let episodes = jobs
        .par_iter()
        .map(|&(c, p, t)| {
            let trial = trial(&courses[c], &cfg.episode, seed, t);
            let mut policy = policies[p].instance()?;
            let r = run_episode(
                &worlds[c],
                &cfg.robot,
                &cfg.observations,
                &cfg.episode,
                &trial,
                policy.as_mut(),
            );
            progress();
            r.map_err(|e| match e {
                Error::Policy {
                    policy,
                    mut at,
                    kind,
                } => {
                    at.course = Some(courses[c].spec.name());
                    at.trial = Some(t);
                    Error::Policy { policy, at, kind }
                }
                e => e,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let cells = episodes
        .chunks(trials)
        .enumerate()
        .map(|(k, chunk)| summarise(k / np, k % np, chunk.to_vec()))
        .collect();
    Ok(Table {
        policies: policies.iter().map(|p| p.name().to_string()).collect(),
        courses: courses.iter().map(|c| c.spec).collect(),
        trials,
        seed,
        cells,
    })
}

fn summarise(course: usize, policy: usize, episodes: Vec<EpisodeResult>) -> Cell {
    let n = episodes.len();
    let ok: Vec<&EpisodeResult> = episodes
        .iter()
        .filter(|e| e.outcome == Outcome::Success)
        .collect();
    let mean =
        |xs: &mut dyn Iterator<Item = f64>, n: usize| (n > 0).then(|| xs.sum::<f64>() / n as f64);
    Cell {
        course,
        policy,
        successes: ok.len(),
        success_rate: if n == 0 {
            0.0
        } else {
            ok.len() as f64 / n as f64
        },
        mean_success_time: mean(&mut ok.iter().map(|e| e.time as f64), ok.len()),
        mean_progress: mean(&mut episodes.iter().map(|e| e.progress as f64), n).unwrap_or(0.0),
        falls: episodes
            .iter()
            .filter(|e| e.outcome == Outcome::Fell)
            .count(),
        trunk_contacts: episodes
            .iter()
            .filter(|e| e.trunk_contact_steps > 0)
            .count(),
        episodes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_counts_are_checked_against_the_limit_without_overflow() {
        assert_eq!(episode_count(3, 2, 10).unwrap(), 60);
        assert_eq!(episode_count(0, 2, 10).unwrap(), 0);
        assert_eq!(episode_count(1, 1, MAX_EPISODES).unwrap(), MAX_EPISODES);
        for (c, p, t) in [
            (1, 1, MAX_EPISODES + 1),
            (usize::MAX, 2, 3),
            (3, 3, usize::MAX),
        ] {
            let e = episode_count(c, p, t).unwrap_err().to_string();
            assert!(
                e.contains(&format!("trials = {t}")) && e.contains(&MAX_EPISODES.to_string()),
                "{e}"
            );
        }
        assert!(episode_count(3, 3, usize::MAX)
            .unwrap_err()
            .to_string()
            .contains("more than"));
        assert!(episode_count(1, 1, 0).is_err());
    }

    #[test]
    fn observation_sizes_over_their_budgets_are_too_large() {
        let mut cfg = EvalConfig::default();
        cfg.observations.rays.count = usize::MAX;
        let e = cfg.validate().unwrap_err();
        assert!(matches!(e, Error::TooLarge { .. }), "{e}");
        assert!(e.to_string().contains("observations.rays.count"), "{e}");
        let mut cfg = EvalConfig::default();
        cfg.observations.height_scan.points = vec![usize::MAX, 2];
        cfg.observations.height_scan.radii = vec![0.1, 0.2];
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("height_scan.points") && e.contains("more than"),
            "{e}"
        );
        let mut cfg = EvalConfig::default();
        cfg.observations.voxels.dims = [1 << 30, 1 << 30, 1 << 30];
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("voxels.dims") && e.contains("16777216 cells"),
            "{e}"
        );
    }
}
