//! Where an environment's terrains come from, and which trial each episode walks.
//!
//! - [`Source::Courses`]: the benchmark courses (the specs `eval --courses` runs). Episode
//!   `j` of env `i` (both from 0) is global episode `g = j · num_envs + i`, which walks
//!   course `g mod courses`, trial `g div courses` of that course, exactly as `eval` runs
//!   it: the trial from [`table::trial`] with eval's seed, on flat ground the course as
//!   built, on a rough background the course of [`table::trial_spec`] (a new ground per
//!   trial). With `num_envs` equal to the number of courses env `i` walks course `i`'s trials
//!   0, 1, 2, ... in order, so an eval cell replays through the environment.
//! - [`Source::Training`]: random WFC terrains with overhangs from the generator, a new one
//!   per episode: episode `j` of env `i` uses the child seed
//!   `derive(seed, [TRAIN, i, j])`; its difficulty level ([`crate::levels::graded`]) is the
//!   configured one or drawn uniformly from `stream(child, [LEVEL])`; the terrain is
//!   generated from `derive(child, [a])` for the first attempt `a = 0, 1, ...` (at most
//!   [`ATTEMPTS`]) whose terrain generates, has a spawn and a goal site and where the robot
//!   stands at the spawn, at least half the terrain's length (along x) from the goal; the
//!   robot walks from the first spawn site to the first goal site
//!   ([`crate::sites`]), as the Procedural course kind does, with the trial seed
//!   `derive(child, [a, TRIAL])`.
//!
//!   With [`TrainingConfig::episodes_per_terrain`] `K` above 1 (default 1: the above), a
//!   terrain serves `K` episodes in a row: episode `j` of env `i` is episode `r = j mod K` of
//!   block `b = j div K`, whose child seed is `derive(seed, [TRAIN, i, b])` (so block `b`'s
//!   terrain, level and first episode are exactly episode `b`'s with `K = 1`). Episode `r > 0`
//!   of a block walks the same terrain from a spawn site to a goal site drawn uniformly (each
//!   of the [`crate::sites::SiteConfig::count`] sites of either list) from
//!   `stream(child, [PAIR, r])` with the trial seed `derive(child, [a, TRIAL, r])`: the first
//!   of at most [`ATTEMPTS`] draws that is far enough apart and where the robot stands, else
//!   the first spawn and goal again. The terrain is kept between a block's episodes (a slot
//!   keeps its [`Block`]), so a reset costs a terrain generation and site search once per `K`
//!   episodes; the episodes are the same whether or not it was kept. With `K = 1` the search
//!   is [`crate::sites::first_sites`], which finds the same first spawn and goal as
//!   [`crate::sites::find_sites`] without testing every candidate.
//!
//! The terrains are owned together with the rapier [`World`] that borrows them (a
//! [`self_cell`]), shared read-only between the envs that walk the same flat course.

use std::sync::Arc;

use glam::Vec2;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::courses::{Background, Course, CourseBuilder, CourseKind, CourseParams, CourseSpec};
use crate::eval::episode::{EpisodeConfig, Trial};
use crate::eval::table;
use crate::eval::world::World;
use crate::generate::Generator;
use crate::overhangs::OverhangConfig;
use crate::rng::{derive, stream};
use crate::tiles::TileLibrary;
use crate::{Error, Result, Terrain};

self_cell::self_cell!(
    /// A terrain together with the rapier world of its colliders.
    pub struct Arena {
        owner: Terrain,
        #[covariant]
        dependent: World,
    }
);

impl std::fmt::Debug for Arena {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.borrow_dependent().fmt(f)
    }
}

impl Arena {
    /// The world of `terrain`.
    pub fn of(terrain: Terrain) -> Result<Arena> {
        Arena::try_new(terrain, |t| World::new(t))
    }

    /// The world.
    pub fn world(&self) -> &World<'_> {
        self.borrow_dependent()
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        self.borrow_owner()
    }
}

/// Seed tag of training terrains.
const TRAIN: u64 = 0x5452_4149;
/// Seed tag of a training episode's level draw.
const LEVEL: u64 = 0x4c45_564c;
/// Seed tag of a training episode's trial seed.
const TRIAL: u64 = 0x5452_4c53;
/// Seed tag of the spawn and goal draw of a reused terrain's later episodes.
const PAIR: u64 = 0x5041_4952;
/// Most episodes one training terrain may serve ([`TrainingConfig::episodes_per_terrain`]).
pub const MAX_EPISODES_PER_TERRAIN: usize = 1 << 20;
/// Terrains tried per training episode before the reset fails.
pub const ATTEMPTS: u64 = 16;
/// Largest training grid side, tiles.
pub const MAX_TRAINING_GRID: usize = 64;
/// Most difficulty levels.
pub const MAX_LEVELS: usize = 1000;

/// Random training terrains (module docs). RON/serde with `deny_unknown_fields`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Master seed of the terrains.
    pub seed: u64,
    /// Tiles along x and y (from 2 to [`MAX_TRAINING_GRID`] each).
    pub grid: (usize, usize),
    /// Edge length of a tile, metres.
    pub tile_size: f64,
    /// Number of difficulty levels ([`crate::levels`]; 1: the full ranges only).
    pub levels: usize,
    /// The level every episode uses; `None`: drawn per terrain, uniform in `0..levels`.
    pub level: Option<usize>,
    /// Episodes in a row on one terrain (from 1 to [`MAX_EPISODES_PER_TERRAIN`]; default 1: a
    /// new terrain every episode); the later ones walk between other spawn and goal sites
    /// (module docs).
    pub episodes_per_terrain: usize,
    /// How overhangs are drawn at full difficulty; `None` (the default): the generator's
    /// default [`OverhangConfig`], as the Procedural course kind. Training terrains may ask for
    /// denser or lower overhangs than the benchmark's, so that crouching and tilting under them
    /// is common in training.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overhangs: Option<Box<OverhangConfig>>,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        TrainingConfig {
            seed: 0,
            grid: (6, 4),
            tile_size: 1.0,
            levels: 1,
            level: None,
            episodes_per_terrain: 1,
            overhangs: None,
        }
    }
}

impl TrainingConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        let (w, h) = self.grid;
        if !(2..=MAX_TRAINING_GRID).contains(&w) || !(2..=MAX_TRAINING_GRID).contains(&h) {
            return Err(Error::config(
                "terrains.grid",
                format!("({w}, {h})"),
                &format!("from 2 to {MAX_TRAINING_GRID} tiles each way"),
            ));
        }
        if !(1..=MAX_LEVELS).contains(&self.levels) {
            return Err(Error::config(
                "terrains.levels",
                self.levels,
                &format!("from 1 to {MAX_LEVELS}"),
            ));
        }
        if !(1..=MAX_EPISODES_PER_TERRAIN).contains(&self.episodes_per_terrain) {
            return Err(Error::config(
                "terrains.episodes_per_terrain",
                self.episodes_per_terrain,
                &format!("from 1 to {MAX_EPISODES_PER_TERRAIN}"),
            ));
        }
        if let Some(o) = &self.overhangs {
            let extent = crate::config::grid_extent(self.grid, self.tile_size);
            o.validate()
                .and_then(|()| o.check_size(extent).map(|_| ()))
                .map_err(|e| e.under("terrains"))?;
        }
        if let Some(l) = self.level {
            if l >= self.levels {
                return Err(Error::config(
                    "terrains.level",
                    l,
                    &format!("a level below levels = {}", self.levels),
                ));
            }
        }
        Ok(())
    }

    /// The generation config at full difficulty: that of the Procedural course kind (the
    /// flat spawn tile at the west middle) on this grid, with [`TrainingConfig::overhangs`]
    /// (default overhangs when `None`).
    pub fn config(&self) -> Config {
        Config {
            grid: self.grid,
            tile_size: self.tile_size,
            spawn: Some(crate::courses::FLAT_TILE.to_string()),
            overhangs: Some(self.overhangs.as_deref().cloned().unwrap_or_default()),
            ..Config::default()
        }
    }
}

/// Where an environment's terrains come from (module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Benchmark courses: the specs and eval's seed.
    Courses {
        /// The courses, in eval's order.
        specs: Vec<CourseSpec>,
        /// Eval's `--seed`.
        seed: u64,
    },
    /// Random training terrains.
    Training(TrainingConfig),
}

impl Source {
    /// The master seed: eval's seed, or the training terrains' seed.
    pub fn seed(&self) -> u64 {
        match self {
            Source::Courses { seed, .. } => *seed,
            Source::Training(t) => t.seed,
        }
    }
}

impl Source {
    /// The courses `eval --courses` runs for `name`: `all`, `paper`, or a comma-separated list
    /// of kinds, on `background` with `seed` ([`crate::courses::specs`]).
    pub fn courses(
        params: &CourseParams,
        name: &str,
        background: Background,
        seed: u64,
    ) -> Result<Vec<CourseSpec>> {
        let kinds: Vec<CourseKind> = match name {
            "all" => CourseKind::ALL.to_vec(),
            "paper" => CourseKind::PAPER.to_vec(),
            list => list
                .split(',')
                .map(|k| k.trim().parse::<CourseKind>())
                .collect::<Result<_>>()?,
        };
        Ok(crate::courses::specs(params, &kinds, background, seed))
    }
}

/// One episode's terrain and trial.
#[derive(Debug, Clone)]
pub struct Drawn {
    /// The terrain with its world.
    pub arena: Arc<Arena>,
    /// The trial.
    pub trial: Trial,
    /// The course index (course sources) or `None` (training).
    pub course: Option<usize>,
    /// The trial index of the course, or the training attempt that gave the terrain.
    pub index: usize,
    /// The difficulty level (training) or 0.
    pub level: usize,
    /// The training terrain with its sites, for the later episodes of its block.
    pub block: Option<Block>,
}

/// A training terrain and its sites, kept for the later episodes of its block (module docs).
/// With one episode per terrain the block has no later episodes, and its sites are only the
/// first spawn and the first goal ([`crate::sites::first_sites`]).
#[derive(Debug, Clone)]
pub struct Block {
    seed: u64,
    env: usize,
    block: u64,
    attempt: u64,
    level: usize,
    arena: Arc<Arena>,
    spawns: Arc<[Vec2]>,
    goals: Arc<[Vec2]>,
}

/// A [`Source`] ready to draw episodes: built base courses or prepared generators.
pub(crate) enum Prepared<'a> {
    Courses {
        builder: Box<CourseBuilder<'a>>,
        /// Built specs, with their world where every trial shares it (flat ground).
        bases: Vec<(Course, Option<Arc<Arena>>)>,
    },
    Training {
        cfg: TrainingConfig,
        /// One generator and config per level.
        levels: Vec<(Generator<'a>, Config)>,
    },
}

impl<'a> Prepared<'a> {
    /// Builds the courses (in parallel) or prepares the generators.
    pub(crate) fn new(
        library: &'a TileLibrary,
        params: &CourseParams,
        source: &Source,
    ) -> Result<Prepared<'a>> {
        match source {
            Source::Courses { specs, .. } => {
                if specs.is_empty() {
                    return Err(Error::config("courses", "(none)", "at least one course"));
                }
                table::episode_count(specs.len(), 1, 1)?;
                let builder = Box::new(CourseBuilder::new(library, params)?);
                let bases = specs
                    .par_iter()
                    .map(|s| {
                        let course = builder.build(s)?;
                        let shared = match s.background {
                            Background::Flat => Some(Arc::new(Arena::of(course.terrain.clone())?)),
                            Background::Rough => None,
                        };
                        Ok((course, shared))
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok(Prepared::Courses { builder, bases })
            }
            Source::Training(cfg) => {
                cfg.validate()?;
                let top = cfg.config();
                let first = Generator::new(library, &top)?;
                let levels = (0..cfg.levels)
                    .map(|l| {
                        let c = crate::levels::graded(&top, library, l, cfg.levels);
                        Ok((first.for_config(&c)?, c))
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok(Prepared::Training {
                    cfg: cfg.clone(),
                    levels,
                })
            }
        }
    }

    /// Episode `episode` of env `env` of `num_envs` with the master seed `seed` (module
    /// docs), started by `start` (training attempts where it fails, because the robot cannot
    /// stand at the start, are skipped). `prev`: the block the env walked last, reused when
    /// it is this episode's.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn draw<E>(
        &self,
        env: usize,
        episode: u64,
        num_envs: usize,
        seed: u64,
        cfg: &EpisodeConfig,
        prev: Option<&Block>,
        start: &dyn Fn(&World, &Trial) -> Result<E>,
    ) -> Result<(Drawn, E)> {
        match self {
            Prepared::Courses { builder, bases } => {
                let g = u128::from(episode) * num_envs as u128 + env as u128;
                let c = (g % bases.len() as u128) as usize;
                let t = usize::try_from(g / bases.len() as u128).map_err(|_| {
                    Error::config(
                        "episode",
                        episode,
                        "an episode count that fits a trial index",
                    )
                })?;
                let (base, shared) = &bases[c];
                // start and goal (x, y) of a rough trial's course are the base course's
                let trial = table::trial(base, cfg, seed, t);
                let arena = match shared {
                    Some(a) => a.clone(),
                    None => {
                        let course = builder.build(&table::trial_spec(&base.spec, t))?;
                        Arc::new(Arena::of(course.terrain)?)
                    }
                };
                let e = start(arena.world(), &trial)?;
                let drawn = Drawn {
                    arena,
                    trial,
                    course: Some(c),
                    index: t,
                    level: 0,
                    block: None,
                };
                Ok((drawn, e))
            }
            Prepared::Training { cfg: tc, levels } => {
                let k = tc.episodes_per_terrain.max(1) as u64;
                let (block, r) = (episode / k, episode % k);
                let child = derive(seed, &[TRAIN, env as u64, block]);
                let far = (tc.grid.0 as f64 * tc.tile_size / 2.0) as f32;
                let kept = prev.filter(|b| b.seed == seed && b.env == env && b.block == block);
                let (b, first) = match kept {
                    Some(b) => (b.clone(), None),
                    None => {
                        let (b, trial, e) =
                            self.search(tc, levels, env, episode, block, seed, far, start)?;
                        (b, Some((trial, e)))
                    }
                };
                let done = |trial: Trial, e: E, b: Block| {
                    let drawn = Drawn {
                        arena: b.arena.clone(),
                        trial,
                        course: None,
                        index: b.attempt as usize,
                        level: b.level,
                        block: Some(b),
                    };
                    Ok((drawn, e))
                };
                if r == 0 {
                    if let Some((trial, e)) = first {
                        return done(trial, e, b);
                    }
                }
                // a later episode of the block: another spawn and goal on the same terrain
                let seed_r = derive(child, &[b.attempt, TRIAL, r]);
                let world = b.arena.world();
                let mut rng = stream(child, &[PAIR, r]);
                for _ in 0..ATTEMPTS {
                    let s = b.spawns[rng.random_range(0..b.spawns.len())];
                    let g = b.goals[rng.random_range(0..b.goals.len())];
                    if s.distance(g) < far {
                        continue;
                    }
                    let trial = Trial {
                        start: s,
                        goal: g,
                        seed: seed_r,
                    };
                    if let Ok(e) = start(world, &trial) {
                        return done(trial, e, b);
                    }
                }
                let trial = Trial {
                    start: b.spawns[0],
                    goal: b.goals[0],
                    seed: seed_r,
                };
                let e = start(world, &trial)?;
                done(trial, e, b)
            }
        }
    }

    /// The terrain of training block `block` of env `env` (module docs): the first attempt
    /// whose terrain has sites far enough apart where `start` succeeds, with that first
    /// episode's trial and start.
    #[allow(clippy::too_many_arguments)]
    fn search<E>(
        &self,
        tc: &TrainingConfig,
        levels: &[(Generator<'a>, Config)],
        env: usize,
        episode: u64,
        block: u64,
        seed: u64,
        far: f32,
        start: &dyn Fn(&World, &Trial) -> Result<E>,
    ) -> Result<(Block, Trial, E)> {
        let child = derive(seed, &[TRAIN, env as u64, block]);
        let level = tc
            .level
            .unwrap_or_else(|| stream(child, &[LEVEL]).random_range(0..levels.len()));
        let (generator, config) = &levels[level];
        let mut last = None;
        for a in 0..ATTEMPTS {
            let attempt = || -> Result<Option<(Block, Trial, E)>> {
                let terrain = generator.generate(derive(child, &[a]))?;
                let sites = if tc.episodes_per_terrain > 1 {
                    crate::sites::find_sites(&terrain, &config.sites)?
                } else {
                    // one episode per terrain: only the first spawn and goal are walked
                    let (s, g) = crate::sites::first_sites(&terrain, &config.sites)?;
                    crate::sites::Sites {
                        spawns: s.into_iter().collect(),
                        goals: g.into_iter().collect(),
                    }
                };
                let (Some(s), Some(g)) = (sites.spawns.first(), sites.goals.first()) else {
                    return Ok(None);
                };
                let trial = Trial {
                    start: Vec2::new(s.x, s.y),
                    goal: Vec2::new(g.x, g.y),
                    seed: derive(child, &[a, TRIAL]),
                };
                if trial.start.distance(trial.goal) < far {
                    return Ok(None);
                }
                let arena = Arena::of(terrain)?;
                let Ok(e) = start(arena.world(), &trial) else {
                    return Ok(None);
                };
                let flat = |v: &[glam::Vec3]| v.iter().map(|p| p.truncate()).collect();
                let b = Block {
                    seed,
                    env,
                    block,
                    attempt: a,
                    level,
                    arena: Arc::new(arena),
                    spawns: flat(&sites.spawns),
                    goals: flat(&sites.goals),
                };
                Ok(Some((b, trial, e)))
            };
            match attempt() {
                Ok(Some(found)) => return Ok(found),
                Ok(None) => {}
                Err(e) => last = Some(e),
            }
        }
        Err(last.unwrap_or_else(|| {
            Error::config(
                "terrains.seed",
                seed,
                &format!(
                    "a seed whose terrains have spawn and goal sites (env {env}, episode {episode}: none in {ATTEMPTS} attempts)"
                ),
            )
        }))
    }

    /// Number of courses (0 for training terrains).
    pub(crate) fn course_count(&self) -> usize {
        match self {
            Prepared::Courses { bases, .. } => bases.len(),
            Prepared::Training { .. } => 0,
        }
    }

    /// The built base course `c` (course sources).
    pub(crate) fn course(&self, c: usize) -> Option<&Course> {
        match self {
            Prepared::Courses { bases, .. } => bases.get(c).map(|b| &b.0),
            Prepared::Training { .. } => None,
        }
    }
}
