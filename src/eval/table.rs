//! The success-rate table: every policy on every course for a number of trials, episodes in
//! parallel, results in a fixed order, each cell with its Wilson interval, its outcome counts
//! and the commands its policy used.
//!
//! Trial `t` of a course shifts start and goal sideways by a uniform offset in
//! ±`start_jitter` drawn from `stream(seed, [EVAL, hash(course name), t])`; its seed
//! `derive(seed, [EVAL, hash(course name), t, 1])` seeds the sensor noise and the trial's
//! start yaw and robot jitter ([`EpisodeConfig::variation`]). With courses given as specs
//! ([`CourseSet::Specs`]) a rough background also gets a new ground per trial: the course is
//! built with the seed `derive(spec.seed, [GROUND, t])` (flat courses share one world). Every
//! policy sees the same trials, so cells compare like for like, and the table does not
//! depend on the thread count, on which other courses run, or on how the episodes are split
//! into shards ([`crate::eval::shard`]).
//!
//! Episode `k` of a table is course `c`, policy `p`, trial `t` with
//! `k = (c · policies + p) · trials + t` (table order).

use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::episode::{run_episode, CommandMeans, EpisodeConfig, EpisodeResult, Outcome, Trial};
use super::observe::ObservationConfig;
use super::policy::PolicySource;
use super::robot::RobotConfig;
use super::stats::{mean, wilson, Z95};
use super::world::World;
use crate::batch::Shard;
use crate::courses::{Background, Course, CourseBuilder, CourseKind, CourseParams, CourseSpec};
use crate::error::parse_ron;
use crate::rng::{derive, hash_str, stream};
use crate::{Error, Result};
use rand::Rng;

/// Seed tag of evaluation trials.
const EVAL: u64 = 0x4556_414c;
/// Seed tag of the per-trial rough grounds.
const GROUND: u64 = 0x4752_4e44;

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

/// Trial `trial` of `course`: its start, goal and seed (module docs).
pub fn trial(course: &Course, cfg: &EpisodeConfig, seed: u64, trial: usize) -> Trial {
    trial_on(
        &course.spec.name(),
        course.start.truncate(),
        course.goal.truncate(),
        cfg,
        seed,
        trial,
    )
}

/// [`trial`] of the course named `name` with the nominal `start` and `goal`.
fn trial_on(
    name: &str,
    start: glam::Vec2,
    goal: glam::Vec2,
    cfg: &EpisodeConfig,
    seed: u64,
    trial: usize,
) -> Trial {
    let words = [EVAL, hash_str(name), trial as u64];
    let mut rng = stream(seed, &words);
    let offset = cfg.start_jitter * rng.random_range(-1.0f32..=1.0);
    let side = (goal - start).normalize_or_zero().perp();
    Trial {
        start: start + side * offset,
        goal: goal + side * offset,
        seed: derive(seed, &[EVAL, words[1], trial as u64, 1]),
    }
}

/// The course trial `trial` of `spec` walks: `spec` itself on flat ground, on a rough
/// background `spec` with the ground seed `derive(spec.seed, [GROUND, trial])`.
pub fn trial_spec(spec: &CourseSpec, trial: usize) -> CourseSpec {
    match spec.background {
        Background::Flat => *spec,
        Background::Rough => CourseSpec {
            seed: derive(spec.seed, &[GROUND, trial as u64]),
            ..*spec
        },
    }
}

/// Whether `robot` can pass `course` at all, from the model's numbers; `None` when unknown.
/// Filled into [`Cell::feasible`]; reports count the feasible cells a policy failed.
///
/// Trials per cell that `terraingen eval` runs unless told otherwise: enough that a cell's
/// 95 % interval is useful (at most ±22 points at a 50 % rate, ±16 at 80 %).
pub const DEFAULT_TRIALS: usize = 20;

/// The verdict of [`super::feasibility::feasible`] (its rules per course kind, or its path
/// search for procedural courses), from the course's own start to its goal.
pub fn feasible(course: &Course, robot: &RobotConfig) -> Option<bool> {
    super::feasibility::feasible(course, robot).feasible
}

/// Episodes of a cell by how they ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OutcomeCounts {
    /// Reached the goal.
    pub success: usize,
    /// Fell.
    pub fell: usize,
    /// Time ran out at a step too high ([`Outcome::BlockedByStep`]).
    pub blocked_by_step: usize,
    /// Time ran out with the trunk against the world ([`Outcome::BlockedByCeiling`]).
    pub blocked_by_ceiling: usize,
    /// Time ran out otherwise.
    pub timeout: usize,
}

impl OutcomeCounts {
    /// The counts of `episodes`.
    pub fn of<'a>(episodes: impl IntoIterator<Item = &'a EpisodeResult>) -> OutcomeCounts {
        let mut n = OutcomeCounts::default();
        for e in episodes {
            *n.get_mut(e.outcome) += 1;
        }
        n
    }

    /// The count of `outcome`.
    pub fn get(&self, outcome: Outcome) -> usize {
        match outcome {
            Outcome::Success => self.success,
            Outcome::Fell => self.fell,
            Outcome::BlockedByStep => self.blocked_by_step,
            Outcome::BlockedByCeiling => self.blocked_by_ceiling,
            Outcome::Timeout => self.timeout,
        }
    }

    fn get_mut(&mut self, outcome: Outcome) -> &mut usize {
        match outcome {
            Outcome::Success => &mut self.success,
            Outcome::Fell => &mut self.fell,
            Outcome::BlockedByStep => &mut self.blocked_by_step,
            Outcome::BlockedByCeiling => &mut self.blocked_by_ceiling,
            Outcome::Timeout => &mut self.timeout,
        }
    }

    /// The failures (everything but successes).
    pub fn failures(&self) -> usize {
        self.fell + self.blocked_by_step + self.blocked_by_ceiling + self.timeout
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
    /// Lower end of the 95 % Wilson interval of the success rate.
    pub ci_low: f64,
    /// Upper end of the 95 % Wilson interval of the success rate.
    pub ci_high: f64,
    /// Mean time to the goal of the successful episodes, s (`None` without any).
    pub mean_success_time: Option<f64>,
    /// Mean largest fraction of the way covered.
    pub mean_progress: f64,
    /// Episodes that fell.
    pub falls: usize,
    /// Episodes by how they ended (every failure explained).
    pub outcomes: OutcomeCounts,
    /// Episodes in which the trunk touched the world at least once.
    pub trunk_contacts: usize,
    /// The commands used: the mean over the episodes of each episode's mean.
    pub commands: CommandMeans,
    /// Whether the course can be passed at all ([`feasible`]); `None` when unknown.
    pub feasible: Option<bool>,
    /// Every episode, by trial.
    pub episodes: Vec<EpisodeResult>,
}

impl Cell {
    /// Half the width of the 95 % interval, in the success rate's units.
    pub fn ci_half_width(&self) -> f64 {
        (self.ci_high - self.ci_low) / 2.0
    }
}

/// A finished evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Policy names, in the order given.
    pub policies: Vec<String>,
    /// The courses, in the order given (a rough course's trials walk grounds derived from
    /// its seed, [`trial_spec`]).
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

    /// The course kinds of the table, in order of first appearance.
    pub fn kinds(&self) -> Vec<CourseKind> {
        let mut kinds = Vec::new();
        for c in &self.courses {
            if !kinds.contains(&c.kind) {
                kinds.push(c.kind);
            }
        }
        kinds
    }

    /// The commands policy `p` used on the courses of `kind`: the mean over all their
    /// episodes of each episode's mean.
    pub fn commands_of(&self, kind: CourseKind, p: usize) -> CommandMeans {
        CommandMeans::mean_of(
            self.courses_of(kind)
                .into_iter()
                .flat_map(|c| self.cell(c, p).episodes.iter().map(|e| &e.commands)),
        )
    }

    /// Builds the table from every episode's result in table order (module docs), the
    /// courses' feasibility alongside `courses`.
    pub fn assemble(
        policies: Vec<String>,
        courses: Vec<CourseSpec>,
        feasible: &[Option<bool>],
        trials: usize,
        seed: u64,
        episodes: Vec<EpisodeResult>,
    ) -> Result<Table> {
        let np = policies.len();
        let want = episode_count(courses.len(), np, trials)?;
        if episodes.len() != want || feasible.len() != courses.len() {
            return Err(Error::config(
                "episodes",
                episodes.len(),
                &format!("{want} episodes and {} feasibility flags", courses.len()),
            ));
        }
        let mut cells = Vec::with_capacity(courses.len() * np);
        let mut it = episodes.into_iter();
        for (c, &f) in feasible.iter().enumerate() {
            for p in 0..np {
                let chunk: Vec<EpisodeResult> = it.by_ref().take(trials).collect();
                cells.push(summarise(c, p, f, chunk));
            }
        }
        Ok(Table {
            policies,
            courses,
            trials,
            seed,
            cells,
        })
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

/// The result of running some of a table's episodes ([`run_episodes`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRun {
    /// Each course's feasibility ([`feasible`]), in course order.
    pub feasible: Vec<Option<bool>>,
    /// The episodes run, `(k, result)` in ascending table order `k`.
    pub episodes: Vec<(usize, EpisodeResult)>,
}

/// Where a table's courses come from.
#[derive(Clone, Copy)]
pub enum CourseSet<'a> {
    /// Courses already built: every trial walks the course as given (a rough course keeps
    /// its one ground).
    Built(&'a [Course]),
    /// Courses built by the builder from their specs (with the params of the evaluation
    /// config's `courses`, which must be the builder's): a rough background gets a new ground
    /// per trial ([`trial_spec`]).
    Specs(&'a CourseBuilder<'a>, &'a [CourseSpec]),
}

impl CourseSet<'_> {
    fn len(&self) -> usize {
        match self {
            CourseSet::Built(c) => c.len(),
            CourseSet::Specs(_, s) => s.len(),
        }
    }

    fn specs(&self) -> Vec<CourseSpec> {
        match self {
            CourseSet::Built(c) => c.iter().map(|c| c.spec).collect(),
            CourseSet::Specs(_, s) => s.to_vec(),
        }
    }
}

/// Runs every policy on every course `trials` times, in parallel on the current rayon pool;
/// `progress` is called once per finished episode. Every trial walks the course as given;
/// [`evaluate_specs`] gives rough courses a new ground per trial. Fails before any work if
/// the number of episodes is 0 or over [`MAX_EPISODES`] ([`episode_count`]).
pub fn evaluate(
    courses: &[Course],
    policies: &[Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Table> {
    evaluate_set(
        CourseSet::Built(courses),
        policies,
        cfg,
        trials,
        seed,
        progress,
    )
}

/// [`evaluate`] of courses built by `builder` from `specs`: once each on flat ground, once
/// per trial on a rough background (module docs). `builder` must have the params of
/// `cfg.courses`.
pub fn evaluate_specs(
    builder: &CourseBuilder,
    specs: &[CourseSpec],
    policies: &[Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Table> {
    evaluate_set(
        CourseSet::Specs(builder, specs),
        policies,
        cfg,
        trials,
        seed,
        progress,
    )
}

/// [`evaluate`] of a [`CourseSet`].
pub fn evaluate_set(
    courses: CourseSet,
    policies: &[Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Table> {
    let run = run_episodes(courses, policies, cfg, trials, seed, Shard::ALL, progress)?;
    Table::assemble(
        policies.iter().map(|p| p.name().to_string()).collect(),
        courses.specs(),
        &run.feasible,
        trials,
        seed,
        run.episodes.into_iter().map(|(_, e)| e).collect(),
    )
}

/// Runs the episodes `k` (table order, module docs) of `shard` (`k mod count = index`) of the
/// table [`evaluate_set`] would run, in parallel on the current rayon pool; `progress` is
/// called once per finished episode. The results do not depend on the shard split.
pub fn run_episodes(
    courses: CourseSet,
    policies: &[Arc<dyn PolicySource>],
    cfg: &EvalConfig,
    trials: usize,
    seed: u64,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<EpisodeRun> {
    cfg.validate()?;
    let total = episode_count(courses.len(), policies.len(), trials)?;
    let np = policies.len();
    // the base courses: flat worlds, feasibility
    let built;
    let (base, builder): (&[Course], Option<&CourseBuilder>) = match courses {
        CourseSet::Built(c) => (c, None),
        CourseSet::Specs(builder, specs) => {
            if builder.params() != &cfg.courses {
                return Err(Error::config(
                    "courses",
                    "(the builder's params)",
                    "the params of the evaluation config's `courses`",
                ));
            }
            built = specs
                .par_iter()
                .map(|s| builder.build(s))
                .collect::<Result<Vec<_>>>()?;
            (&built[..], Some(builder))
        }
    };
    let feasible: Vec<Option<bool>> = base.iter().map(|c| feasible(c, &cfg.robot)).collect();
    // this shard's episodes grouped by (course, trial): one world per group
    let mut groups: std::collections::BTreeMap<(usize, usize), Vec<usize>> = Default::default();
    for k in (0..total).filter(|&k| shard.contains(k)) {
        let (c, p, t) = (k / (np * trials), (k / trials) % np, k % trials);
        groups.entry((c, t)).or_default().push(p);
    }
    // a world per course, unless a rough course gets a ground per trial
    let per_trial = |c: usize| builder.is_some() && base[c].spec.background == Background::Rough;
    let shared_worlds = base
        .par_iter()
        .enumerate()
        .map(|(c, course)| {
            let needed = !per_trial(c) && groups.keys().any(|&(gc, _)| gc == c);
            needed.then(|| World::new(&course.terrain)).transpose()
        })
        .collect::<Result<Vec<_>>>()?;
    let groups: Vec<((usize, usize), Vec<usize>)> = groups.into_iter().collect();
    let done = groups
        .par_iter()
        .map(|((c, t), ps)| {
            let (c, t) = (*c, *t);
            let base = &base[c];
            let (own_course, own_world);
            let (course, world) = match (&shared_worlds[c], builder) {
                (Some(w), _) => (base, w),
                (None, Some(builder)) => {
                    own_course = builder.build(&trial_spec(&base.spec, t))?;
                    own_world = World::new(&own_course.terrain)?;
                    (&own_course, &own_world)
                }
                (None, None) => unreachable!("every built course has its world"),
            };
            let trial = trial_on(
                &base.spec.name(),
                course.start.truncate(),
                course.goal.truncate(),
                &cfg.episode,
                seed,
                t,
            );
            ps.iter()
                .map(|&p| {
                    let mut policy = policies[p].instance()?;
                    let r = run_episode(
                        world,
                        &cfg.robot,
                        &cfg.observations,
                        &cfg.episode,
                        &trial,
                        policy.as_mut(),
                    );
                    progress();
                    let k = (c * np + p) * trials + t;
                    r.map(|r| (k, r)).map_err(|e| match e {
                        Error::Policy {
                            policy,
                            mut at,
                            kind,
                        } => {
                            at.course = Some(base.spec.name());
                            at.trial = Some(t);
                            Error::Policy { policy, at, kind }
                        }
                        e => e,
                    })
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    let mut episodes: Vec<(usize, EpisodeResult)> = done.into_iter().flatten().collect();
    episodes.sort_by_key(|e| e.0);
    Ok(EpisodeRun { feasible, episodes })
}

fn summarise(
    course: usize,
    policy: usize,
    feasible: Option<bool>,
    episodes: Vec<EpisodeResult>,
) -> Cell {
    let n = episodes.len();
    let outcomes = OutcomeCounts::of(&episodes);
    let ok = outcomes.success;
    let (ci_low, ci_high) = wilson(ok, n, Z95);
    Cell {
        course,
        policy,
        successes: ok,
        success_rate: if n == 0 { 0.0 } else { ok as f64 / n as f64 },
        ci_low,
        ci_high,
        mean_success_time: mean(
            episodes
                .iter()
                .filter(|e| e.outcome == Outcome::Success)
                .map(|e| e.time as f64),
        ),
        mean_progress: mean(episodes.iter().map(|e| e.progress as f64)).unwrap_or(0.0),
        falls: outcomes.fell,
        outcomes,
        trunk_contacts: episodes
            .iter()
            .filter(|e| e.trunk_contact_steps > 0)
            .count(),
        commands: CommandMeans::mean_of(episodes.iter().map(|e| &e.commands)),
        feasible,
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
