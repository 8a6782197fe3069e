//! [`VecEnv`]: N environments of the evaluation model stepped together, in parallel on the
//! current rayon pool, for reinforcement learning and distillation.
//!
//! Each env runs one [`Episode`] at a time on a terrain from its [`Source`]. A batched
//! [`VecEnv::step`] takes one 6D command per env (clamped by the robot, as in `eval`) and
//! writes, into caller-provided slices ([`Outputs`]; [`Buffers`] owns a set), every env's
//! observations, reward ([`super::reward`]), `terminated` (success or fall), `truncated`
//! (time limit), outcome code ([`outcome_code`]), progress and time, and when asked the
//! privileged teacher command and ray scan.
//!
//! **Autoreset: same step** (gymnasium's `AutoresetMode.SAME_STEP`): in the step an episode
//! ends, its last observation goes into [`Outputs::final_obs`] and the env starts its next
//! episode at once; [`Outputs::obs`] then holds that new episode's first observation, while
//! reward, flags, outcome, progress and time are those of the step that ended the old one.
//! [`VecEnv::last_result`] keeps each env's last finished [`EpisodeResult`].
//!
//! **Determinism.** Every env draws its episodes from its own seeded streams ([`Source`]) and
//! steps only its own state, so outputs are byte-identical for any rayon thread count.
//!
//! **Hostile input** is refused with a typed error before any env changes: an action slice
//! whose length is not `6 · num_envs`, a non-finite action value (the error names the env and
//! the component), a buffer of the wrong length (named), `num_envs` of 0 or over
//! [`MAX_ENVS`] ([`Error::TooLarge`], checked before allocating). Finite values outside the
//! robot's limits are clamped as in `eval`.

use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::reward::{RewardConfig, TERMS};
use super::source::{Arena, Block, Drawn, Prepared, Source};
use crate::eval::episode::{Episode, EpisodeResult, Outcome, Trial};
use crate::eval::observe::{rays, Needs, Observation};
use crate::eval::policy::builtin::Teacher;
use crate::eval::policy::Policy;
use crate::eval::robot::Command;
use crate::eval::table::EvalConfig;
use crate::eval::world::World;
use crate::tiles::TileLibrary;
use crate::{Error, Result};

/// Most envs in one [`VecEnv`].
pub const MAX_ENVS: usize = 4096;
/// Most `f32` values all of one set of outputs may hold (1 GiB).
pub const MAX_BUFFER_VALUES: usize = 1 << 28;
/// Values in one action (the 6D command: vx, vy, yaw rate, roll, pitch, body height).
pub const ACTION_LEN: usize = 6;
/// [`Outputs::outcome`] of an env whose episode goes on.
pub const RUNNING: i8 = -1;

/// The outcome code of [`Outputs::outcome`]: the index in [`Outcome::ALL`] (0 success, 1
/// fell, 2 blocked_by_step, 3 blocked_by_ceiling, 4 timeout).
pub fn outcome_code(o: Outcome) -> i8 {
    Outcome::ALL.iter().position(|&a| a == o).unwrap_or(0) as i8
}

/// An observation an env can return (the names of the README's contract).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsKind {
    /// The (noisy) voxel grid, `x·y·z` values.
    Voxels,
    /// Proprioception, 19 values.
    Proprio,
    /// The ray scan.
    Rays,
    /// The height scan.
    HeightScan,
}

impl ObsKind {
    /// Every kind, in this order.
    pub const ALL: [ObsKind; 4] = [
        ObsKind::Voxels,
        ObsKind::Proprio,
        ObsKind::Rays,
        ObsKind::HeightScan,
    ];

    /// The contract's name (`height_scan`).
    pub fn name(self) -> &'static str {
        match self {
            ObsKind::Voxels => "voxels",
            ObsKind::Proprio => "proprio",
            ObsKind::Rays => "rays",
            ObsKind::HeightScan => "height_scan",
        }
    }

    /// The kind named `name`.
    pub fn from_name(name: &str) -> Result<ObsKind> {
        ObsKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                Error::config(
                    "observations",
                    name,
                    "one of voxels, proprio, rays, height_scan",
                )
            })
    }
}

/// How the environments run. RON/serde with `deny_unknown_fields`; every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Robot, observation, episode and course settings: `eval`'s config.
    pub eval: EvalConfig,
    /// The reward weights.
    pub rewards: RewardConfig,
    /// Which observations the envs return (default proprio and rays).
    pub observe: Vec<ObsKind>,
    /// Also return the built-in teacher's command for every env every step (its plan costs
    /// about 85 ms per episode, made at the episode's first step).
    pub teacher: bool,
    /// Also return the privileged observation: the ray scan.
    pub privileged_rays: bool,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            eval: EvalConfig::default(),
            rewards: RewardConfig::default(),
            observe: vec![ObsKind::Proprio, ObsKind::Rays],
            teacher: false,
            privileged_rays: false,
        }
    }
}

impl EnvConfig {
    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.eval.validate()?;
        self.rewards.validate()
    }

    fn has(&self, k: ObsKind) -> bool {
        self.observe.contains(&k)
    }
}

/// Values per env of each output (0 for what is not returned).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputLens {
    /// Voxel values.
    pub voxels: usize,
    /// Proprioceptive values.
    pub proprio: usize,
    /// Ray-scan values.
    pub rays: usize,
    /// Height-scan values.
    pub height_scan: usize,
    /// Teacher command values (6 when asked for).
    pub teacher: usize,
    /// Privileged ray-scan values.
    pub privileged_rays: usize,
}

/// One set of observation slices, `num_envs × len` values each, env-major (env `i`'s values
/// at `i·len..(i+1)·len`); a kind that is not returned has an empty slice.
#[derive(Debug, Default)]
pub struct ObsSlices<'b> {
    /// Voxel grids.
    pub voxels: &'b mut [f32],
    /// Proprioception.
    pub proprio: &'b mut [f32],
    /// Ray scans.
    pub rays: &'b mut [f32],
    /// Height scans.
    pub height_scan: &'b mut [f32],
}

/// Where [`VecEnv::reset`] and [`VecEnv::step`] write, one entry (or `len` values) per env.
#[derive(Debug, Default)]
pub struct Outputs<'b> {
    /// The observations after the step (after an autoreset: the new episode's first).
    pub obs: ObsSlices<'b>,
    /// The last observations of episodes that ended in this step (other envs' values are
    /// left as they were); empty slices: not written.
    pub final_obs: ObsSlices<'b>,
    /// Reward.
    pub reward: &'b mut [f32],
    /// The reward terms, [`TERMS`] order, 6 per env; empty: not written.
    pub terms: &'b mut [f32],
    /// Ended by success or a fall.
    pub terminated: &'b mut [bool],
    /// Ended at the time limit.
    pub truncated: &'b mut [bool],
    /// [`outcome_code`] of an episode that ended, else [`RUNNING`].
    pub outcome: &'b mut [i8],
    /// Largest fraction of the start → goal distance covered (of the episode that ended).
    pub progress: &'b mut [f32],
    /// Seconds since the episode started (of the episode that ended).
    pub time: &'b mut [f32],
    /// The teacher's command for the current step, 6 per env (when asked).
    pub teacher: &'b mut [f32],
    /// The privileged ray scan of the current step (when asked).
    pub privileged_rays: &'b mut [f32],
}

/// Owned buffers for every output of a [`VecEnv`], allocated once.
#[derive(Debug, Clone, Default)]
pub struct Buffers {
    /// Observations: voxels, proprio, rays, height scan.
    pub obs: [Vec<f32>; 4],
    /// Final observations, as `obs`.
    pub final_obs: [Vec<f32>; 4],
    /// Rewards.
    pub reward: Vec<f32>,
    /// Reward terms.
    pub terms: Vec<f32>,
    /// Terminated flags.
    pub terminated: Vec<bool>,
    /// Truncated flags.
    pub truncated: Vec<bool>,
    /// Outcome codes.
    pub outcome: Vec<i8>,
    /// Progress.
    pub progress: Vec<f32>,
    /// Time.
    pub time: Vec<f32>,
    /// Teacher commands.
    pub teacher: Vec<f32>,
    /// Privileged ray scans.
    pub privileged_rays: Vec<f32>,
}

impl Buffers {
    /// Buffers for every output of `env` (reward terms included).
    pub fn new(env: &VecEnv) -> Buffers {
        let n = env.num_envs();
        let l = env.lens();
        let obs = || [l.voxels, l.proprio, l.rays, l.height_scan].map(|len| vec![0.0; n * len]);
        Buffers {
            obs: obs(),
            final_obs: obs(),
            reward: vec![0.0; n],
            terms: vec![0.0; n * TERMS.len()],
            terminated: vec![false; n],
            truncated: vec![false; n],
            outcome: vec![RUNNING; n],
            progress: vec![0.0; n],
            time: vec![0.0; n],
            teacher: vec![0.0; n * l.teacher],
            privileged_rays: vec![0.0; n * l.privileged_rays],
        }
    }

    /// Slices of every buffer.
    pub fn outputs(&mut self) -> Outputs<'_> {
        let [v, p, r, h] = &mut self.obs;
        let [fv, fp, fr, fh] = &mut self.final_obs;
        Outputs {
            obs: ObsSlices {
                voxels: v,
                proprio: p,
                rays: r,
                height_scan: h,
            },
            final_obs: ObsSlices {
                voxels: fv,
                proprio: fp,
                rays: fr,
                height_scan: fh,
            },
            reward: &mut self.reward,
            terms: &mut self.terms,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            outcome: &mut self.outcome,
            progress: &mut self.progress,
            time: &mut self.time,
            teacher: &mut self.teacher,
            privileged_rays: &mut self.privileged_rays,
        }
    }
}

/// One env: its episode, the terrain it runs on, its teacher.
#[derive(Debug)]
struct Slot {
    arena: Arc<Arena>,
    episode: Episode,
    /// Episodes started so far (the next one's index is this).
    started: u64,
    course: Option<usize>,
    index: usize,
    level: usize,
    /// The training terrain kept for the rest of its block.
    block: Option<Block>,
    teacher: Option<Teacher>,
    last: Option<EpisodeResult>,
    scratch: Vec<f32>,
}

/// What a slot needs from the [`VecEnv`] while stepping (shared read-only).
struct Shared<'p, 'a> {
    cfg: &'p EnvConfig,
    prepared: &'p Prepared<'a>,
    num_envs: usize,
    seed: u64,
    needs: Needs,
    lens: OutputLens,
}

/// One env's part of the [`Outputs`].
#[derive(Default)]
struct EnvOut<'b> {
    obs: [&'b mut [f32]; 4],
    final_obs: [&'b mut [f32]; 4],
    reward: Option<&'b mut f32>,
    terms: &'b mut [f32],
    terminated: Option<&'b mut bool>,
    truncated: Option<&'b mut bool>,
    outcome: Option<&'b mut i8>,
    progress: Option<&'b mut f32>,
    time: Option<&'b mut f32>,
    teacher: &'b mut [f32],
    privileged_rays: &'b mut [f32],
}

static NO_OBSERVATION: Observation = Observation {
    voxels: Vec::new(),
    height_scan: Vec::new(),
    rays: Vec::new(),
    proprio: Vec::new(),
};

impl Shared<'_, '_> {
    /// Starts env `env`'s next episode (number `started`); `prev`: the training block the
    /// env walked last.
    fn draw(&self, env: usize, started: u64, prev: Option<&Block>) -> Result<(Drawn, Episode)> {
        let e = &self.cfg.eval;
        self.prepared.draw(
            env,
            started,
            self.num_envs,
            self.seed,
            &e.episode,
            prev,
            &|w: &World, t: &Trial| Episode::start(w, &e.robot, &e.observations, &e.episode, t),
        )
    }

    fn new_slot(&self, env: usize, started: u64, prev: Option<&Block>) -> Result<Slot> {
        let (d, episode) = self.draw(env, started, prev)?;
        Ok(Slot {
            arena: d.arena,
            episode,
            started: started + 1,
            course: d.course,
            index: d.index,
            level: d.level,
            block: d.block,
            teacher: None,
            last: None,
            scratch: Vec::new(),
        })
    }
}

impl Slot {
    /// Writes the current step's observations into `obs` and the privileged outputs.
    fn observe(&mut self, sh: &Shared, obs: &mut [&mut [f32]; 4], out: &mut EnvOut) -> Result<()> {
        let world = self.arena.world();
        let (o, _) = self.episode.observe(world, sh.needs);
        for (dst, src) in obs
            .iter_mut()
            .zip([&o.voxels, &o.proprio, &o.rays, &o.height_scan])
        {
            if !dst.is_empty() {
                dst.copy_from_slice(src);
            }
        }
        if !out.privileged_rays.is_empty() {
            if o.rays.len() == out.privileged_rays.len() {
                out.privileged_rays.copy_from_slice(&o.rays);
            } else {
                let state = self.episode.state();
                rays::write(
                    world,
                    state,
                    &sh.cfg.eval.observations.rays,
                    &mut self.scratch,
                );
                out.privileged_rays.copy_from_slice(&self.scratch);
            }
        }
        if !out.teacher.is_empty() {
            let teacher = self.teacher.get_or_insert_with(Teacher::default);
            let c = teacher.act(&NO_OBSERVATION, &self.episode.context(world))?;
            out.teacher.copy_from_slice(&c.to_array());
        }
        Ok(())
    }

    fn step(&mut self, sh: &Shared, env: usize, action: &[f32], mut out: EnvOut) -> Result<()> {
        let mut a = [0.0f32; ACTION_LEN];
        a.copy_from_slice(action);
        let before = (
            self.episode.distance_to_goal(),
            self.episode.state().command,
        );
        let st = self
            .episode
            .step(self.arena.world(), Command::from_array(a));
        let after = (
            self.episode.distance_to_goal(),
            self.episode.state().command,
        );
        let terms = sh.cfg.rewards.terms(
            (before.0, after.0),
            (before.1, after.1),
            &st.events,
            st.outcome,
        );
        set(&mut out.reward, terms.total());
        if !out.terms.is_empty() {
            out.terms.copy_from_slice(&terms.to_array());
        }
        set(&mut out.progress, self.episode.progress());
        set(&mut out.time, self.episode.time());
        let o = st.outcome;
        set(
            &mut out.terminated,
            matches!(o, Some(Outcome::Success | Outcome::Fell)),
        );
        set(&mut out.truncated, o.is_some_and(Outcome::timed_out));
        set(&mut out.outcome, o.map_or(RUNNING, outcome_code));
        if o.is_some() {
            // the ended episode's last observation (no privileged outputs for it)
            let mut fin = std::mem::take(&mut out.final_obs);
            if fin.iter().any(|s| !s.is_empty()) {
                self.observe(sh, &mut fin, &mut EnvOut::default())?;
            }
            self.restart(sh, env)?;
        }
        let mut obs = std::mem::take(&mut out.obs);
        self.observe(sh, &mut obs, &mut out)
    }

    /// Finishes the current episode (keeping its result) and starts the next.
    fn restart(&mut self, sh: &Shared, env: usize) -> Result<()> {
        let (d, episode) = sh.draw(env, self.started, self.block.as_ref())?;
        let old = std::mem::replace(&mut self.episode, episode);
        self.last = Some(old.finish(self.arena.world()));
        self.arena = d.arena;
        self.course = d.course;
        self.index = d.index;
        self.level = d.level;
        self.block = d.block;
        self.started += 1;
        self.teacher = None;
        Ok(())
    }
}

fn set<T>(slot: &mut Option<&mut T>, v: T) {
    if let Some(s) = slot {
        **s = v;
    }
}

/// N environments stepped together (module docs).
pub struct VecEnv<'a> {
    cfg: EnvConfig,
    prepared: Prepared<'a>,
    source: Source,
    seed: u64,
    num_envs: usize,
    slots: Vec<Slot>,
}

impl std::fmt::Debug for VecEnv<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("num_envs", &self.num_envs)
            .field("source", &self.source)
            .field("seed", &self.seed)
            .finish()
    }
}

impl<'a> VecEnv<'a> {
    /// `num_envs` environments on terrains from `source` (built or prepared here; a course
    /// source builds its courses in parallel). Call [`VecEnv::reset`] before stepping.
    pub fn new(
        library: &'a TileLibrary,
        cfg: EnvConfig,
        source: Source,
        num_envs: usize,
    ) -> Result<VecEnv<'a>> {
        cfg.validate()?;
        if num_envs == 0 {
            return Err(Error::config("num_envs", 0, "at least 1 environment"));
        }
        let l = lens_of(&cfg);
        let per_env = 2 * (l.voxels + l.proprio + l.rays + l.height_scan)
            + l.teacher
            + l.privileged_rays
            + TERMS.len()
            + 4;
        let values = num_envs.checked_mul(per_env);
        if num_envs > MAX_ENVS || values.is_none_or(|v| v > MAX_BUFFER_VALUES) {
            return Err(Error::TooLarge {
                what: "num_envs".into(),
                value: num_envs.to_string(),
                needed: format!("{num_envs} environments with {per_env} output values each"),
                limit: format!("{MAX_ENVS} environments and {MAX_BUFFER_VALUES} values"),
            });
        }
        let prepared = Prepared::new(library, &cfg.eval.courses, &source)?;
        Ok(VecEnv {
            seed: source.seed(),
            cfg,
            prepared,
            source,
            num_envs,
            slots: Vec::new(),
        })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The source.
    pub fn source(&self) -> &Source {
        &self.source
    }

    /// Values per env of each output.
    pub fn lens(&self) -> OutputLens {
        lens_of(&self.cfg)
    }

    /// Lower and upper bounds of the command (vx, vy, yaw rate, roll, pitch, body height)
    /// of the configured robot; the robot clamps to them (to a trial's jittered speed
    /// limits, within `1 ± speed_jitter` of these).
    pub fn action_bounds(&self) -> ([f32; ACTION_LEN], [f32; ACTION_LEN]) {
        let r = &self.cfg.eval.robot;
        let hi = [
            r.max_speed.0,
            r.max_speed.1,
            r.max_yaw_rate,
            r.max_tilt.0,
            r.max_tilt.1,
            r.height_range.1,
        ];
        let mut lo = hi.map(|x| -x);
        lo[5] = r.height_range.0;
        (lo, hi)
    }

    /// Number of courses (course sources; 0 for training terrains).
    pub fn course_count(&self) -> usize {
        self.prepared.course_count()
    }

    /// The built course `c` (course sources).
    pub fn course(&self, c: usize) -> Option<&crate::courses::Course> {
        self.prepared.course(c)
    }

    /// Starts every env's next episode (with `seed`: restarts every env's episode count at
    /// 0 under that master seed, replacing the source's) and writes their first
    /// observations; the other outputs are set to reward 0, not ended, [`RUNNING`].
    pub fn reset(&mut self, seed: Option<u64>, out: &mut Outputs) -> Result<()> {
        self.check(out)?;
        let restart = seed.is_some() || self.slots.is_empty();
        if let Some(s) = seed {
            self.seed = s;
        }
        let sh = Shared {
            cfg: &self.cfg,
            prepared: &self.prepared,
            num_envs: self.num_envs,
            seed: self.seed,
            needs: needs_of(&self.cfg),
            lens: lens_of(&self.cfg),
        };
        let starts: Vec<(u64, Option<Block>)> = if restart {
            vec![(0, None); self.num_envs]
        } else {
            self.slots
                .iter()
                .map(|s| (s.started, s.block.clone()))
                .collect()
        };
        let slots = starts
            .par_iter()
            .enumerate()
            .map(|(i, (k, b))| sh.new_slot(i, *k, b.as_ref()))
            .collect::<Vec<Result<Slot>>>();
        let mut new = Vec::with_capacity(self.num_envs);
        for s in slots {
            new.push(s?);
        }
        for (old, s) in self.slots.iter_mut().zip(new.iter_mut()) {
            s.last = old.last.take();
        }
        self.slots = new;
        let outs = split(out, self.num_envs, sh.lens);
        let results: Vec<Result<()>> = self
            .slots
            .par_iter_mut()
            .zip(outs)
            .map(|(slot, mut o)| {
                set(&mut o.reward, 0.0);
                o.terms.fill(0.0);
                set(&mut o.terminated, false);
                set(&mut o.truncated, false);
                set(&mut o.outcome, RUNNING);
                set(&mut o.progress, 0.0);
                set(&mut o.time, 0.0);
                let mut obs = std::mem::take(&mut o.obs);
                slot.observe(&sh, &mut obs, &mut o)
            })
            .collect();
        results.into_iter().collect()
    }

    /// Steps every env with its command from `actions` (`6 · num_envs` values, env-major),
    /// autoresetting the envs whose episode ends (module docs), and writes the outputs.
    pub fn step(&mut self, actions: &[f32], out: &mut Outputs) -> Result<()> {
        if self.slots.is_empty() {
            return Err(Error::config(
                "env",
                "(not reset)",
                "a reset before the first step",
            ));
        }
        let n = self.num_envs;
        if actions.len() != n * ACTION_LEN {
            return Err(Error::config(
                "actions",
                format!("{} values", actions.len()),
                &format!(
                    "{} values ({ACTION_LEN} per env × {n} envs)",
                    n * ACTION_LEN
                ),
            ));
        }
        if let Some(k) = actions.iter().position(|x| !x.is_finite()) {
            return Err(Error::config(
                &format!("actions[env {}][{}]", k / ACTION_LEN, k % ACTION_LEN),
                actions[k],
                "a finite number",
            ));
        }
        self.check(out)?;
        let sh = Shared {
            cfg: &self.cfg,
            prepared: &self.prepared,
            num_envs: n,
            seed: self.seed,
            needs: needs_of(&self.cfg),
            lens: lens_of(&self.cfg),
        };
        let outs = split(out, n, sh.lens);
        let results: Vec<Result<()>> = self
            .slots
            .par_iter_mut()
            .zip(actions.par_chunks(ACTION_LEN))
            .zip(outs)
            .enumerate()
            .map(|(i, ((slot, a), o))| slot.step(&sh, i, a, o))
            .collect();
        results.into_iter().collect()
    }

    /// The last finished episode of env `env` (since the env was made).
    pub fn last_result(&self, env: usize) -> Option<&EpisodeResult> {
        self.slots.get(env).and_then(|s| s.last.as_ref())
    }

    /// The current episode of env `env` (after a reset).
    pub fn episode(&self, env: usize) -> Option<&Episode> {
        self.slots.get(env).map(|s| &s.episode)
    }

    /// Where env `env`'s current episode comes from: the course index (`None` for training
    /// terrains), the trial (or training attempt) index and the difficulty level.
    pub fn origin(&self, env: usize) -> Option<(Option<usize>, usize, usize)> {
        self.slots.get(env).map(|s| (s.course, s.index, s.level))
    }

    /// The terrain env `env` walks now.
    pub fn terrain(&self, env: usize) -> Option<&crate::Terrain> {
        self.slots.get(env).map(|s| s.arena.terrain())
    }

    /// Checks every output slice's length (empty optional ones are fine).
    fn check(&self, out: &Outputs) -> Result<()> {
        let n = self.num_envs;
        let l = self.lens();
        let need = |name: &str, len: usize, per: usize, optional: bool| -> Result<()> {
            if len == n * per || (optional && len == 0) {
                Ok(())
            } else {
                Err(Error::config(
                    &format!("outputs.{name}"),
                    format!("{len} values"),
                    &format!("{} values ({per} per env × {n} envs)", n * per),
                ))
            }
        };
        for (prefix, obs, optional) in [
            ("obs", &out.obs, false),
            ("final_obs", &out.final_obs, true),
        ] {
            for (name, s, per) in [
                ("voxels", &obs.voxels, l.voxels),
                ("proprio", &obs.proprio, l.proprio),
                ("rays", &obs.rays, l.rays),
                ("height_scan", &obs.height_scan, l.height_scan),
            ] {
                need(&format!("{prefix}.{name}"), s.len(), per, optional)?;
            }
        }
        need("reward", out.reward.len(), 1, false)?;
        need("terms", out.terms.len(), TERMS.len(), true)?;
        need("terminated", out.terminated.len(), 1, false)?;
        need("truncated", out.truncated.len(), 1, false)?;
        need("outcome", out.outcome.len(), 1, false)?;
        need("progress", out.progress.len(), 1, false)?;
        need("time", out.time.len(), 1, false)?;
        need("teacher", out.teacher.len(), l.teacher, false)?;
        need(
            "privileged_rays",
            out.privileged_rays.len(),
            l.privileged_rays,
            false,
        )
    }
}

fn lens_of(cfg: &EnvConfig) -> OutputLens {
    let l = cfg.eval.observations.lens();
    let on = |k: ObsKind, len: usize| if cfg.has(k) { len } else { 0 };
    OutputLens {
        voxels: on(ObsKind::Voxels, l.voxels),
        proprio: on(ObsKind::Proprio, l.proprio),
        rays: on(ObsKind::Rays, l.rays),
        height_scan: on(ObsKind::HeightScan, l.height_scan),
        teacher: if cfg.teacher { ACTION_LEN } else { 0 },
        privileged_rays: if cfg.privileged_rays { l.rays } else { 0 },
    }
}

fn needs_of(cfg: &EnvConfig) -> Needs {
    Needs {
        voxels: cfg.has(ObsKind::Voxels),
        height_scan: cfg.has(ObsKind::HeightScan),
        rays: cfg.has(ObsKind::Rays),
    }
}

/// Splits `out` into one [`EnvOut`] per env (lengths checked by [`VecEnv::check`]).
fn split<'b>(out: &'b mut Outputs, n: usize, l: OutputLens) -> Vec<EnvOut<'b>> {
    fn chunks<T>(s: &mut [T], n: usize, len: usize) -> Vec<&mut [T]> {
        if len == 0 || s.is_empty() {
            (0..n).map(|_| <&mut [T]>::default()).collect()
        } else {
            s.chunks_mut(len).collect()
        }
    }
    fn each<T>(s: &mut [T], n: usize) -> Vec<Option<&mut T>> {
        if s.is_empty() {
            (0..n).map(|_| None).collect()
        } else {
            s.iter_mut().map(Some).collect()
        }
    }
    let obs = |o: &'b mut ObsSlices| {
        [
            chunks(o.voxels, n, l.voxels),
            chunks(o.proprio, n, l.proprio),
            chunks(o.rays, n, l.rays),
            chunks(o.height_scan, n, l.height_scan),
        ]
        .map(|v| v.into_iter())
    };
    let mut ob = obs(&mut out.obs);
    let mut fin = obs(&mut out.final_obs);
    let mut reward = each(out.reward, n).into_iter();
    let mut terms = chunks(out.terms, n, TERMS.len()).into_iter();
    let mut terminated = each(out.terminated, n).into_iter();
    let mut truncated = each(out.truncated, n).into_iter();
    let mut outcome = each(out.outcome, n).into_iter();
    let mut progress = each(out.progress, n).into_iter();
    let mut time = each(out.time, n).into_iter();
    let mut teacher = chunks(out.teacher, n, l.teacher).into_iter();
    let mut rays = chunks(out.privileged_rays, n, l.privileged_rays).into_iter();
    (0..n)
        .map(|_| {
            let next4 = |it: &mut [std::vec::IntoIter<&'b mut [f32]>; 4]| {
                [0, 1, 2, 3].map(|k| it[k].next().unwrap_or_default())
            };
            EnvOut {
                obs: next4(&mut ob),
                final_obs: next4(&mut fin),
                reward: reward.next().flatten(),
                terms: terms.next().unwrap_or_default(),
                terminated: terminated.next().flatten(),
                truncated: truncated.next().flatten(),
                outcome: outcome.next().flatten(),
                progress: progress.next().flatten(),
                time: time.next().flatten(),
                teacher: teacher.next().unwrap_or_default(),
                privileged_rays: rays.next().unwrap_or_default(),
            }
        })
        .collect()
}
