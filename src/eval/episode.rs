//! One episode: a policy drives the robot from a start towards a goal until it reaches the
//! goal, falls, runs out of time, or is stuck (below); how it ended is classified (success,
//! fall, blocked by a step, blocked by a ceiling, plain timeout) and the commands it sent are
//! summarised.
//!
//! **Stuck.** An episode also ends, as a failure, before its time limit when the robot has
//! been stuck at a block for [`EpisodeConfig::stuck_time`] seconds (default 5; 0 turns
//! it off): over that window it got less than [`STALL_DISTANCE`] nearer the goal, its
//! trunk moved less than [`STUCK_SLIDE`] horizontally and [`STUCK_MOVE`] vertically, turned less than
//! [`STUCK_TURN`] and changed its body height by less than [`STUCK_MOVE`], *and* the timeout
//! classification at that step ([`Outcome`]) finds a block (a step or a ceiling, not a plain
//! timeout). The outcome is that block, the time the step's, and [`EpisodeResult::stuck`]
//! says it ended so. A robot that stands still in the open is no block and runs on; one
//! that strafes, turns, crouches or rises is not stuck; one pressed at a slant against a face
//! slides along it more slowly than 5 cm/s and is. Without this rule such episodes ran to
//! the time limit with the same outcome: most failures of the default table are blocks
//! reached in about 3 s, and the 27 s after them were most of the table's time.
//!
//! What varies between the episodes of one cell: a [`Trial`] holds the start and goal (shifted
//! sideways by [`crate::eval::table::trial`]) and a seed, which seeds the sensor noise and the
//! trial's [`Variation`] (a start yaw offset from the goal direction and the robot's parameter
//! jitter, [`EpisodeConfig::variation`]). The distributions are set by [`EpisodeConfig`].

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::observe::{Needs, Observation, ObservationConfig, Observer};
use super::policy::{Context, Policy};
use super::robot::{Command, Robot, RobotConfig, RobotState, StepEvents};
use super::world::World;
use crate::{Error, Result};

/// How episodes run, and the per-trial distributions (each uniform; a range of 0 turns it
/// off).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Policy (and simulation) steps per second.
    pub policy_rate: f32,
    /// Seconds the robot has to reach the goal.
    pub time_limit: f32,
    /// The goal is reached when the trunk centre is within this horizontal distance, m.
    pub goal_radius: f32,
    /// Each trial shifts start and goal sideways (perpendicular to start → goal) by a uniform
    /// random offset in ±this, m.
    pub start_jitter: f32,
    /// Each trial turns the robot's start heading away from the goal direction by a uniform
    /// random angle in ±this, rad. Default 0.05: `builtin:high` and `builtin:low` send
    /// constant commands and do not steer, and over the courses' 6 m a turn of 0.05 rad moves
    /// them at most 0.30 m sideways, within `goal_radius`; larger turns would make them miss
    /// the goal whatever the terrain.
    pub start_yaw: f32,
    /// Each trial multiplies the robot's `velocity_lag`, `attitude_lag` and `height_lag`
    /// (each drawn on its own) by a uniform factor in `1 ± this` (0.2: 0.8 to 1.2).
    pub lag_jitter: f32,
    /// Each trial multiplies the robot's `max_speed` (both components) by a uniform factor
    /// in `1 ± this` (0.1: 0.9 to 1.1).
    pub speed_jitter: f32,
    /// Seconds a robot stuck at a block may stay so before the episode ends as a failure
    /// (module docs); 0 turns the rule off (every failure then runs to the time limit).
    /// Default 5.
    pub stuck_time: f32,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            policy_rate: 50.0,
            time_limit: 30.0,
            goal_radius: 0.5,
            start_jitter: 0.5,
            start_yaw: 0.05,
            lag_jitter: 0.2,
            speed_jitter: 0.1,
            stuck_time: 5.0,
        }
    }
}

impl EpisodeConfig {
    /// Checks the values' ranges.
    pub fn validate(&self) -> Result<()> {
        for (field, x, max) in [
            ("episode.policy_rate", self.policy_rate, 10_000.0),
            ("episode.time_limit", self.time_limit, 3600.0),
            ("episode.goal_radius", self.goal_radius, 100.0),
        ] {
            if !(x.is_finite() && x > 0.0 && x <= max) {
                return Err(Error::config(
                    field,
                    x,
                    &format!("a number greater than 0 and at most {max}"),
                ));
            }
        }
        if !(self.stuck_time.is_finite() && (0.0..=3600.0).contains(&self.stuck_time)) {
            return Err(Error::config(
                "episode.stuck_time",
                self.stuck_time,
                "seconds from 0 (off) to 3600",
            ));
        }
        if !(self.start_jitter.is_finite() && self.start_jitter >= 0.0) {
            return Err(Error::config(
                "episode.start_jitter",
                self.start_jitter,
                "a finite number of at least 0",
            ));
        }
        for (field, x, max, what) in [
            (
                "episode.start_yaw",
                self.start_yaw,
                std::f32::consts::PI,
                "an angle from 0 to pi rad",
            ),
            (
                "episode.lag_jitter",
                self.lag_jitter,
                0.9,
                "a fraction from 0 to 0.9 (the lags stay positive)",
            ),
            (
                "episode.speed_jitter",
                self.speed_jitter,
                0.9,
                "a fraction from 0 to 0.9 (the speed limits stay positive)",
            ),
        ] {
            if !(x.is_finite() && (0.0..=max).contains(&x)) {
                return Err(Error::config(field, x, what));
            }
        }
        Ok(())
    }

    /// Steps in a full episode.
    pub fn max_steps(&self) -> usize {
        (self.time_limit * self.policy_rate).round() as usize
    }

    /// Steps in the window [`Outcome`] looks back over at a timeout ([`BLOCK_WINDOW`]
    /// seconds, at least one step).
    pub fn window_steps(&self) -> usize {
        ((BLOCK_WINDOW * self.policy_rate).round() as usize).max(1)
    }

    /// Steps a robot must be stuck before its episode ends (module docs); `None` when the
    /// rule is off.
    pub fn stuck_steps(&self) -> Option<usize> {
        (self.stuck_time > 0.0)
            .then(|| ((self.stuck_time * self.policy_rate).round() as usize).max(1))
    }
}

/// Most the trunk may move horizontally over the stuck window and still count as stuck, m
/// (a robot pressed against a face at a slant slides along it at a few cm/s; one moving on
/// purpose, e.g. strafing to an opening, moves more).
pub const STUCK_SLIDE: f32 = 0.25;

/// Most the trunk may move vertically, and its body height change, over the stuck window and
/// still count as stuck, m.
pub const STUCK_MOVE: f32 = 0.05;

/// Most the trunk may turn over the stuck window and still count as stuck, rad.
pub const STUCK_TURN: f32 = 0.1;

/// Steps after a stuck check that found no block before the next check.
const STUCK_RECHECK: usize = 25;

/// Seconds before a timeout in which a block is looked for ([`Outcome`]).
pub const BLOCK_WINDOW: f32 = 2.0;

/// Least progress towards the goal, m, over the last [`BLOCK_WINDOW`] seconds that counts as
/// still moving.
pub const STALL_DISTANCE: f32 = 0.05;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Reached the goal in time.
    Success,
    /// Fell off an edge.
    Fell,
    /// Time ran out at a step: in the last [`BLOCK_WINDOW`] seconds the robot got less than
    /// [`STALL_DISTANCE`] nearer the goal while its legs were stopped or its trunk touched the
    /// world, and the ground just ahead of its front (obstacles included) rises above what
    /// its legs can step over; or its legs were stopped with neither such a step nor an
    /// overhang found (a bump under a corner); or it stalled touching nothing with such a
    /// step within [`STOP_AHEAD`] of its front (it stopped in front of a step it cannot
    /// climb).
    BlockedByStep,
    /// Time ran out with the robot stopped by an overhang: its trunk touched the world in the
    /// last [`BLOCK_WINDOW`] seconds while still creeping on, or it stalled there touching
    /// with no step ahead and an overhang over its trunk or at its front (or with only its
    /// trunk touching): pressed under a ceiling or into an overhang's face; or it stalled
    /// touching nothing, with no step but an overhang lower than its trunk's top within
    /// [`STOP_AHEAD`] of its front (it stopped in front of a ceiling it cannot pass at its
    /// height).
    BlockedByCeiling,
    /// Time ran out without either block: too slow, lost, or stopped by the policy.
    Timeout,
}

impl Outcome {
    /// Every outcome, in report order.
    pub const ALL: [Outcome; 5] = [
        Outcome::Success,
        Outcome::Fell,
        Outcome::BlockedByStep,
        Outcome::BlockedByCeiling,
        Outcome::Timeout,
    ];

    /// The name in reports (`blocked_by_step`).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Fell => "fell",
            Outcome::BlockedByStep => "blocked_by_step",
            Outcome::BlockedByCeiling => "blocked_by_ceiling",
            Outcome::Timeout => "timeout",
        }
    }

    /// Whether time ran out (any block or a plain timeout).
    pub fn timed_out(self) -> bool {
        matches!(
            self,
            Outcome::BlockedByStep | Outcome::BlockedByCeiling | Outcome::Timeout
        )
    }
}

/// Means over an episode's steps of the command the robot followed (the clamped command,
/// [`super::RobotState::command`]): the "commands used". Single precision, so that they
/// survive a shard file's JSON unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CommandMeans {
    /// Mean |vx|, m/s.
    pub vx: f32,
    /// Mean |vy|, m/s.
    pub vy: f32,
    /// Mean |yaw rate|, rad/s.
    pub yaw_rate: f32,
    /// Mean |roll|, rad.
    pub roll: f32,
    /// Mean |pitch|, rad.
    pub pitch: f32,
    /// Mean body height commanded, m.
    pub height: f32,
}

impl CommandMeans {
    /// The fields in order (`vx`, `vy`, `yaw_rate`, `roll`, `pitch`, `height`).
    pub fn to_array(self) -> [f32; 6] {
        [
            self.vx,
            self.vy,
            self.yaw_rate,
            self.roll,
            self.pitch,
            self.height,
        ]
    }

    /// From [`CommandMeans::to_array`]'s order.
    pub fn from_array(a: [f32; 6]) -> CommandMeans {
        CommandMeans {
            vx: a[0],
            vy: a[1],
            yaw_rate: a[2],
            roll: a[3],
            pitch: a[4],
            height: a[5],
        }
    }

    /// The mean of several, field by field, summed in double precision (all zero for
    /// none).
    pub fn mean_of<'a>(all: impl IntoIterator<Item = &'a CommandMeans>) -> CommandMeans {
        let mut sum = [0.0f64; 6];
        let mut n = 0usize;
        for m in all {
            for (s, x) in sum.iter_mut().zip(m.to_array()) {
                *s += f64::from(x);
            }
            n += 1;
        }
        CommandMeans::from_array(sum.map(|s| if n > 0 { (s / n as f64) as f32 } else { 0.0 }))
    }
}

/// What happened in one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Seconds until it ended.
    pub time: f32,
    /// Largest fraction of the start → goal distance covered (0 to 1).
    pub progress: f32,
    /// Steps in which the trunk touched the world.
    pub trunk_contact_steps: u32,
    /// Steps in which the legs were stopped by something too high to step over.
    pub blocked_steps: u32,
    /// Where the trunk centre ended.
    pub final_position: Vec3,
    /// The commands followed, averaged over the episode's steps.
    pub commands: CommandMeans,
    /// Whether the episode ended before its time limit because the robot was stuck at a
    /// block (module docs); the outcome is then that block.
    #[serde(default)]
    pub stuck: bool,
}

/// Factors on the robot's parameters for one trial (1 = as configured).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotJitter {
    /// Factor on `velocity_lag`.
    pub velocity_lag: f32,
    /// Factor on `attitude_lag`.
    pub attitude_lag: f32,
    /// Factor on `height_lag`.
    pub height_lag: f32,
    /// Factor on both components of `max_speed`.
    pub max_speed: f32,
}

impl Default for RobotJitter {
    fn default() -> Self {
        RobotJitter::NONE
    }
}

impl RobotJitter {
    /// No change.
    pub const NONE: RobotJitter = RobotJitter {
        velocity_lag: 1.0,
        attitude_lag: 1.0,
        height_lag: 1.0,
        max_speed: 1.0,
    };

    /// `robot` with these factors applied.
    pub fn apply(&self, robot: &RobotConfig) -> RobotConfig {
        RobotConfig {
            velocity_lag: robot.velocity_lag * self.velocity_lag,
            attitude_lag: robot.attitude_lag * self.attitude_lag,
            height_lag: robot.height_lag * self.height_lag,
            max_speed: (
                robot.max_speed.0 * self.max_speed,
                robot.max_speed.1 * self.max_speed,
            ),
            ..robot.clone()
        }
    }
}

/// The start, goal and seed of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// Start (x, y; the robot stands on the ground there).
    pub start: Vec2,
    /// Goal (x, y).
    pub goal: Vec2,
    /// Seed of the sensor noise and of the trial's variation
    /// ([`EpisodeConfig::variation`]: start yaw, robot jitter).
    pub seed: u64,
}

/// Seed tag of a trial's variation.
const VARY: u64 = 0x5641_5259;

/// How one trial's start heading and robot differ from the nominal ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Variation {
    /// Start heading relative to the start → goal direction, rad (0: facing the goal).
    pub yaw: f32,
    /// Factors on the robot's parameters.
    pub jitter: RobotJitter,
}

impl EpisodeConfig {
    /// The variation of the trial with seed `seed`: from the stream `stream(seed, [VARY])`,
    /// in this order, uniform numbers for the start yaw (±`start_yaw`) and the factors on
    /// `velocity_lag`, `attitude_lag`, `height_lag` (each `1 ± lag_jitter`) and `max_speed`
    /// (`1 ± speed_jitter`). The draws are always made, so a range of 0 turns its part off
    /// and keeps the others.
    pub fn variation(&self, seed: u64) -> Variation {
        use rand::Rng;
        let mut rng = crate::rng::stream(seed, &[VARY]);
        let mut u = || -> f32 { rng.random_range(-1.0f32..=1.0) };
        let yaw = self.start_yaw * u();
        let jitter = RobotJitter {
            velocity_lag: 1.0 + self.lag_jitter * u(),
            attitude_lag: 1.0 + self.lag_jitter * u(),
            height_lag: 1.0 + self.lag_jitter * u(),
            max_speed: 1.0 + self.speed_jitter * u(),
        };
        Variation { yaw, jitter }
    }
}

/// Runs one episode of `policy` in `world`: the robot starts at the trial's start turned by
/// its [`Variation`]'s yaw from the goal direction, and is `robot` with the variation's
/// [`RobotJitter`] applied (the policy's [`Context`] sees the jittered robot). A loop over an
/// [`Episode`].
pub fn run_episode(
    world: &World,
    robot: &RobotConfig,
    observations: &ObservationConfig,
    cfg: &EpisodeConfig,
    trial: &Trial,
    policy: &mut dyn Policy,
) -> Result<EpisodeResult> {
    let mut episode = Episode::start(world, robot, observations, cfg, trial)?;
    let needs = policy.needs();
    while episode.outcome().is_none() {
        let (obs, ctx) = episode.observe(world, needs);
        let command = policy.act(obs, &ctx)?;
        episode.step(world, command);
    }
    Ok(episode.finish(world))
}

/// What one [`Episode::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeStep {
    /// The robot's events in the step (trunk contact, blocked legs, fall, ceiling contact).
    pub events: StepEvents,
    /// How the episode ended, if it did in this step (success, fall, or at the time limit
    /// one of the timeout classes).
    pub outcome: Option<Outcome>,
}

/// One episode, stepped by its caller: [`Episode::start`], then per step
/// [`Episode::observe`] and [`Episode::step`] until a step reports an outcome, then
/// [`Episode::finish`]. It owns its (jittered) robot parameters, its state and its
/// [`Observer`], and borrows nothing: every method takes the [`World`] it runs in (always
/// the same one), so an environment can keep episodes next to the worlds they run in.
/// [`run_episode`] is the loop over it.
#[derive(Debug, Clone)]
pub struct Episode {
    cfg: EpisodeConfig,
    trial: Trial,
    /// The robot with the trial's jitter.
    robot: RobotConfig,
    state: RobotState,
    goal: Vec3,
    observer: Observer,
    dt: f32,
    steps: usize,
    step: usize,
    result: EpisodeResult,
    /// The last step with legs blocked / trunk contact.
    last_blocked: Option<usize>,
    last_contact: Option<usize>,
    /// The distance to the goal by step.
    to_go: Vec<f32>,
    /// The trunk's pose by step (position, yaw, body height) while the stuck rule is on.
    poses: Vec<(Vec3, f32, f32)>,
    /// The first step at which the stuck rule looks.
    stuck_check: usize,
    sums: [f64; 6],
    ended: Option<Outcome>,
}

impl Episode {
    /// Starts trial `trial` in `world`: spawns the robot (`robot` with the trial's
    /// [`RobotJitter`]) at the trial's start, turned by the variation's yaw from the goal
    /// direction, and makes the episode's [`Observer`] (seeded by the trial's seed). Errors
    /// where the robot cannot stand at the start ([`Robot::spawn`]).
    pub fn start(
        world: &World,
        robot: &RobotConfig,
        observations: &ObservationConfig,
        cfg: &EpisodeConfig,
        trial: &Trial,
    ) -> Result<Episode> {
        let vary = cfg.variation(trial.seed);
        let robot = vary.jitter.apply(robot);
        let to_goal = trial.goal - trial.start;
        let yaw = to_goal.y.atan2(to_goal.x) + vary.yaw;
        let state = Robot::spawn(&robot, world, trial.start, yaw)?.state;
        let goal = trial.goal.extend(
            world
                .ground_below(trial.goal.extend(state.position.z + 10.0), 100.0)
                .unwrap_or(0.0),
        );
        let observer = Observer::new(observations, &robot, trial.seed);
        let steps = cfg.max_steps();
        let mut to_go = Vec::with_capacity(steps + 1);
        to_go.push(trial.start.distance(trial.goal));
        let stuck_steps = cfg.stuck_steps();
        let mut poses = Vec::with_capacity(stuck_steps.map_or(0, |_| steps + 1));
        if stuck_steps.is_some() {
            poses.push((state.position, state.yaw, state.body_height));
        }
        let result = EpisodeResult {
            outcome: Outcome::Timeout,
            time: cfg.time_limit,
            progress: 0.0,
            trunk_contact_steps: 0,
            blocked_steps: 0,
            final_position: state.position,
            commands: CommandMeans::default(),
            stuck: false,
        };
        let mut episode = Episode {
            cfg: cfg.clone(),
            trial: *trial,
            robot,
            state,
            goal,
            observer,
            dt: 1.0 / cfg.policy_rate,
            steps,
            step: 0,
            result,
            last_blocked: None,
            last_contact: None,
            to_go,
            poses,
            stuck_check: stuck_steps.unwrap_or(usize::MAX),
            sums: [0.0; 6],
            ended: None,
        };
        if steps == 0 {
            // no time at all: classified where it stands, as a time limit reached
            let outcome = episode.classify(world);
            episode.result.outcome = outcome;
            episode.ended = Some(outcome);
        }
        Ok(episode)
    }

    /// The observations of the current step (only what `needs` asks for; proprioception
    /// always) and the [`Context`] a policy acts in.
    pub fn observe<'a>(
        &'a mut self,
        world: &'a World<'a>,
        needs: Needs,
    ) -> (&'a Observation, Context<'a>) {
        let time_left = self.cfg.time_limit - self.step as f32 * self.dt;
        let obs = self.observer.observe(
            world,
            &self.state,
            self.goal,
            time_left,
            self.cfg.time_limit,
            needs,
        );
        let ctx = Context {
            world,
            state: &self.state,
            robot: &self.robot,
            goal: self.goal,
            step: self.step,
        };
        (obs, ctx)
    }

    /// The [`Context`] of the current step without observing (for a privileged policy that
    /// reads none, such as the teacher).
    pub fn context<'a>(&'a self, world: &'a World<'a>) -> Context<'a> {
        Context {
            world,
            state: &self.state,
            robot: &self.robot,
            goal: self.goal,
            step: self.step,
        }
    }

    /// Advances the robot one policy step following `command` (clamped to the robot's limits
    /// by [`Robot::step`]). The step's outcome is set when it reaches the goal, falls, leaves
    /// the robot stuck at a block (module docs), or takes the last step of the time limit
    /// (then classified as in [`Outcome`]). After an
    /// outcome the episode is over: a further step changes nothing and reports it again.
    pub fn step(&mut self, world: &World, command: Command) -> EpisodeStep {
        if let Some(outcome) = self.ended {
            return EpisodeStep {
                events: StepEvents::default(),
                outcome: Some(outcome),
            };
        }
        let step = self.step;
        let mut bot = Robot::resume(&self.robot, self.state.clone());
        let ev = bot.step(world, command, self.dt);
        self.state = bot.state;
        self.step += 1;
        let c = self.state.command;
        for (s, x) in self.sums.iter_mut().zip([
            c.vx.abs(),
            c.vy.abs(),
            c.yaw_rate.abs(),
            c.roll.abs(),
            c.pitch.abs(),
            c.height,
        ]) {
            *s += f64::from(x);
        }
        let result = &mut self.result;
        result.trunk_contact_steps += u32::from(ev.trunk_contact);
        result.blocked_steps += u32::from(ev.legs_blocked);
        if ev.trunk_contact {
            self.last_contact = Some(step);
        }
        if ev.legs_blocked {
            self.last_blocked = Some(step);
        }
        let trial = &self.trial;
        let to_goal = trial.goal - trial.start;
        let distance = to_goal.length();
        let p = self.state.position.truncate();
        self.to_go.push(p.distance(trial.goal));
        if distance > 0.0 {
            let along = (p - trial.start).dot(to_goal) / (distance * distance);
            result.progress = result.progress.max(along.clamp(0.0, 1.0));
        }
        result.final_position = self.state.position;
        let elapsed = (step + 1) as f32 * self.dt;
        if ev.fell {
            result.outcome = Outcome::Fell;
            result.time = elapsed;
            self.ended = Some(Outcome::Fell);
        } else if p.distance(trial.goal) <= self.cfg.goal_radius {
            result.outcome = Outcome::Success;
            result.time = elapsed;
            result.progress = 1.0;
            self.ended = Some(Outcome::Success);
        } else if self.step >= self.steps {
            let outcome = self.classify(world);
            self.result.outcome = outcome;
            self.ended = Some(outcome);
        } else if let Some(outcome) = self.stuck(world) {
            self.result.outcome = outcome;
            self.result.time = elapsed;
            self.result.stuck = true;
            self.ended = Some(outcome);
        }
        EpisodeStep {
            events: ev,
            outcome: self.ended,
        }
    }

    /// The block the robot is stuck at after this step, if it is (module docs): records the
    /// pose, and when the last [`EpisodeConfig::stuck_steps`] barely moved it, classifies as
    /// at a timeout; a plain timeout there is no block, and the rule looks again
    /// [`STUCK_RECHECK`] steps later.
    fn stuck(&mut self, world: &World) -> Option<Outcome> {
        let window = self.cfg.stuck_steps()?;
        let s = &self.state;
        let now = (s.position, s.yaw, s.body_height);
        self.poses.push(now);
        if self.step < self.stuck_check {
            return None;
        }
        let (p, yaw, h) = self.poses[self.step - window];
        let still = self.to_go[self.step - window] - self.to_go[self.step] < STALL_DISTANCE
            && (now.0 - p).truncate().length() < STUCK_SLIDE
            && (now.0.z - p.z).abs() < STUCK_MOVE
            && wrap_angle(now.1 - yaw).abs() < STUCK_TURN
            && (now.2 - h).abs() < STUCK_MOVE;
        if !still {
            return None;
        }
        match self.classify(world) {
            Outcome::BlockedByStep => Some(Outcome::BlockedByStep),
            Outcome::BlockedByCeiling => Some(Outcome::BlockedByCeiling),
            _ => {
                self.stuck_check = self.step + STUCK_RECHECK;
                None
            }
        }
    }

    /// The timeout class of the robot where it stands now ([`Outcome`]).
    fn classify(&self, world: &World) -> Outcome {
        let (state, robot) = (&self.state, &self.robot);
        let at = ahead(world, state, robot, &AHEAD);
        let before = ahead(world, state, robot, &[0.15, STOP_AHEAD]);
        let window = self.cfg.window_steps();
        classify_timeout(
            &self.to_go,
            self.last_blocked,
            self.last_contact,
            at,
            before,
            window,
        )
    }

    /// The result: the outcome (an episode finished before its end is classified as a
    /// timeout there, as if time had run out at this step), time, progress, contact counts,
    /// final position and mean commands.
    pub fn finish(mut self, world: &World) -> EpisodeResult {
        if self.step > 0 {
            let n = self.step as f64;
            self.result.commands = CommandMeans::from_array(self.sums.map(|s| (s / n) as f32));
        }
        if self.ended.is_none() {
            self.result.outcome = self.classify(world);
            self.result.time = self.step as f32 * self.dt;
        }
        self.result
    }

    /// How the episode ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.ended
    }

    /// Policy steps taken.
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// Steps in a full episode ([`EpisodeConfig::max_steps`]).
    pub fn max_steps(&self) -> usize {
        self.steps
    }

    /// Seconds since the start.
    pub fn time(&self) -> f32 {
        self.step as f32 * self.dt
    }

    /// Largest fraction of the start → goal distance covered so far (0 to 1).
    pub fn progress(&self) -> f32 {
        self.result.progress
    }

    /// Horizontal distance from the trunk centre to the goal now, m.
    pub fn distance_to_goal(&self) -> f32 {
        self.to_go.last().copied().unwrap_or(0.0)
    }

    /// The robot's true state.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// The robot's parameters in this episode (with the trial's jitter).
    pub fn robot(&self) -> &RobotConfig {
        &self.robot
    }

    /// The goal (on the ground below it), world frame.
    pub fn goal(&self) -> Vec3 {
        self.goal
    }

    /// The trial.
    pub fn trial(&self) -> &Trial {
        &self.trial
    }

    /// The episode's settings.
    pub fn config(&self) -> &EpisodeConfig {
        &self.cfg
    }

    /// The episode's observer (its noise generator and observation settings).
    pub fn observer(&self) -> &Observer {
        &self.observer
    }
}

/// An angle in (−π, π].
fn wrap_angle(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    a - t * ((a + std::f32::consts::PI) / t).floor()
}

/// How far ahead of the trunk's front [`ahead`] looks for a step, m.
const AHEAD: [f32; 3] = [0.02, 0.05, 0.1];

/// How far ahead of the trunk's front a timeout looks for what a robot that stalled without
/// touching anything stopped in front of, m.
pub const STOP_AHEAD: f32 = 0.25;

/// Slack under the legs' bottom within which ground counts as rising into them, m.
const STEP_SLACK: f32 = 0.02;

/// Slack over the trunk's top within which an overhang counts as pressing on it, m.
const HEAD_SLACK: f32 = 0.02;

/// What the robot stands at when time runs out (from the solids, exactly).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Ahead {
    /// The ground just ahead of the trunk's front ([`AHEAD`]), anywhere across its width,
    /// rises above the bottom of the legs (the step clearance over the ground mean, less
    /// [`STEP_SLACK`]): something the legs cannot step over.
    step: bool,
    /// An overhang's bottom is below the trunk's top (plus [`HEAD_SLACK`]) over the trunk's
    /// footprint or just ahead of it: the trunk is under a ceiling or at an overhang's face.
    overhang: bool,
}

/// [`Ahead`] of the robot in `state`, looking `reach` (m) ahead of its front.
fn ahead(world: &World, state: &super::RobotState, robot: &RobotConfig, reach: &[f32]) -> Ahead {
    let index = world.index();
    let h = robot.half_extents();
    let forward = Vec2::from_angle(state.yaw);
    let side = forward.perp();
    let centre = state.position.truncate();
    let top = state.position.z + h.z + HEAD_SLACK;
    let legs = state.ground + robot.step_clearance(state.body_height) - STEP_SLACK;
    let across = [-0.99f32, -0.5, 0.0, 0.5, 0.99].map(|s| side * (h.y * s));
    let at = |u: f32| across.map(|v| centre + forward * u + v);
    let front = reach.iter().flat_map(|&d| at(h.x + d));
    let step = front
        .clone()
        .any(|p| index.floor(p).is_some_and(|f| f > legs));
    let over = [-1.0f32, -0.5, 0.0, 0.5, 1.0]
        .iter()
        .flat_map(|&u| at(h.x * u * 0.99))
        .chain(front);
    let overhang = over.into_iter().any(|p| {
        index
            .floor(p)
            .is_some_and(|f| index.ceiling(p, f.min(state.ground)) < top)
    });
    Ahead { step, overhang }
}

/// Why time ran out: `to_go[k]` is the distance to the goal after `k` steps, `last_blocked`
/// and `last_contact` the last steps (0-based) with blocked legs and trunk contact, `ahead`
/// what the robot stands at in the end ([`Ahead`]), `before` what lies up to [`STOP_AHEAD`]
/// ahead of it, `window` the steps looked back over (see [`Outcome`]).
fn classify_timeout(
    to_go: &[f32],
    last_blocked: Option<usize>,
    last_contact: Option<usize>,
    ahead: Ahead,
    before: Ahead,
    window: usize,
) -> Outcome {
    let steps = to_go.len() - 1;
    let from = steps.saturating_sub(window);
    let recent = |s: Option<usize>| s.is_some_and(|s| s >= from);
    let stalled = to_go[from] - to_go[steps] < STALL_DISTANCE;
    if stalled && (recent(last_blocked) || recent(last_contact)) {
        if ahead.step {
            Outcome::BlockedByStep
        } else if ahead.overhang || !recent(last_blocked) {
            Outcome::BlockedByCeiling
        } else {
            // legs stopped by the ground with no step found ahead (a bump at a corner)
            Outcome::BlockedByStep
        }
    } else if recent(last_contact) {
        Outcome::BlockedByCeiling
    } else if stalled && (ahead.step || before.step) {
        Outcome::BlockedByStep
    } else if stalled && (ahead.overhang || before.overhang) {
        Outcome::BlockedByCeiling
    } else {
        Outcome::Timeout
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeouts_are_classified_by_the_last_window() {
        let stalled = vec![5.0, 4.0, 3.0, 3.0, 3.0, 3.0];
        let moving = vec![5.0, 4.5, 4.0, 3.5, 3.0, 2.5];
        let c = classify_timeout;
        let at = |step, overhang| Ahead { step, overhang };
        let none = at(false, false);
        // stalled with blocked legs or trunk contact: a step if the ground ahead rises, an
        // overhang (a face at leg or trunk height, or a ceiling) if one is there
        for (blocked, contact) in [(Some(3), None), (None, Some(4)), (Some(4), Some(4))] {
            for overhang in [false, true] {
                assert_eq!(
                    c(&stalled, blocked, contact, at(true, overhang), none, 3),
                    Outcome::BlockedByStep
                );
            }
            assert_eq!(
                c(&stalled, blocked, contact, at(false, true), none, 3),
                Outcome::BlockedByCeiling
            );
        }
        // neither found: stopped legs are the ground's doing, a touching trunk the world's
        assert_eq!(
            c(&stalled, Some(4), None, at(false, false), none, 3),
            Outcome::BlockedByStep
        );
        assert_eq!(
            c(&stalled, None, Some(4), at(false, false), none, 3),
            Outcome::BlockedByCeiling
        );
        // still moving: blocked legs are no block, trunk contact is a ceiling (creeping
        // under it)
        assert_eq!(
            c(&moving, Some(3), None, at(true, false), none, 3),
            Outcome::Timeout
        );
        assert_eq!(
            c(&moving, None, Some(4), at(false, true), none, 3),
            Outcome::BlockedByCeiling
        );
        // blocked or touching long before the window, or never: stopped in front of what
        // lies ahead (at the front or up to STOP_AHEAD before it), else a plain timeout
        for (blocked, contact) in [(Some(0), Some(1)), (None, None)] {
            let c = |a, b| c(&stalled, blocked, contact, a, b, 3);
            assert_eq!(c(at(true, true), none), Outcome::BlockedByStep);
            assert_eq!(c(none, at(true, false)), Outcome::BlockedByStep);
            assert_eq!(c(none, at(false, true)), Outcome::BlockedByCeiling);
            assert_eq!(c(none, none), Outcome::Timeout);
        }
        assert_eq!(
            c(&moving, None, None, none, at(true, true), 3),
            Outcome::Timeout
        );
        assert_eq!(
            c(&[1.0], None, None, at(false, false), none, 3),
            Outcome::Timeout
        );
    }

    #[test]
    fn trial_settings_are_checked_and_jitter_scales_the_robot() {
        let mut cfg = EpisodeConfig::default();
        cfg.validate().unwrap();
        for set in [
            |c: &mut EpisodeConfig| c.lag_jitter = 1.0,
            |c: &mut EpisodeConfig| c.speed_jitter = -0.1,
            |c: &mut EpisodeConfig| c.start_yaw = f32::NAN,
        ] {
            let mut bad = cfg.clone();
            set(&mut bad);
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        cfg.lag_jitter = 0.0;
        cfg.speed_jitter = 0.0;
        cfg.validate().unwrap();
        let r = RobotConfig::default();
        assert_eq!(RobotJitter::NONE.apply(&r), r);
        let j = RobotJitter {
            velocity_lag: 0.8,
            attitude_lag: 1.2,
            height_lag: 1.1,
            max_speed: 0.9,
        }
        .apply(&r);
        assert_eq!(j.velocity_lag, r.velocity_lag * 0.8);
        assert_eq!(j.max_speed, (r.max_speed.0 * 0.9, r.max_speed.1 * 0.9));
        assert_eq!(j.walk_speed, r.walk_speed);
        j.validate().unwrap();
        // variations: within their ranges, seeded, off at 0
        let cfg = EpisodeConfig {
            start_yaw: 0.3,
            ..EpisodeConfig::default()
        };
        let vs: Vec<Variation> = (0..50).map(|s| cfg.variation(s)).collect();
        assert_eq!(vs[7], cfg.variation(7));
        assert!(vs.iter().all(|v| v.yaw.abs() <= 0.3
            && (v.jitter.height_lag - 1.0).abs() <= 0.2 + 1e-6
            && (v.jitter.max_speed - 1.0).abs() <= 0.1 + 1e-6));
        assert!(vs.iter().any(|v| v.yaw > 0.15) && vs.iter().any(|v| v.yaw < -0.15));
        assert!(vs.iter().any(|v| v.jitter.velocity_lag < 0.9));
        let off = EpisodeConfig {
            lag_jitter: 0.0,
            speed_jitter: 0.0,
            ..cfg.clone()
        };
        assert_eq!(off.variation(7).jitter, RobotJitter::NONE);
        assert_eq!(off.variation(7).yaw, vs[7].yaw);
    }

    /// The stuck rule ends an episode blocked at a face ~5 s after it stopped there, with the
    /// outcome, progress and final position the full episode has; a robot standing still in
    /// the open is no block and runs to the time limit; with the rule off every failure
    /// runs to the limit.
    #[test]
    fn stuck_episodes_end_early_with_the_outcome_of_the_full_episode() {
        use crate::courses::{self, CourseKind, CourseParams, CourseSpec};
        use crate::eval::policy::builtin::Builtin;
        use crate::eval::policy::PolicySource;
        struct Stand;
        impl Policy for Stand {
            fn needs(&self) -> Needs {
                Needs::default()
            }
            fn act(&mut self, _: &Observation, ctx: &Context) -> Result<Command> {
                Ok(Command {
                    height: ctx.robot.high_height,
                    ..Command::default()
                })
            }
        }
        let lib = crate::TileLibrary::default();
        let robot = RobotConfig::default();
        let obs = ObservationConfig::default();
        let on = EpisodeConfig::default();
        assert_eq!(on.stuck_time, 5.0, "the rule is on by default");
        let off = EpisodeConfig {
            stuck_time: 0.0,
            ..EpisodeConfig::default()
        };
        assert_eq!(on.stuck_steps(), Some(250));
        assert_eq!(off.stuck_steps(), None);
        let run = |spec: CourseSpec, cfg: &EpisodeConfig, policy: &mut dyn Policy| {
            let c = courses::build(&lib, &CourseParams::default(), &spec).unwrap();
            let world = World::new(&c.terrain).unwrap();
            let trial = Trial {
                start: c.start.truncate(),
                goal: c.goal.truncate(),
                seed: 3,
            };
            run_episode(&world, &robot, &obs, cfg, &trial, policy).unwrap()
        };
        for (spec, policy, block) in [
            (
                CourseSpec::flat(CourseKind::Obstacle, 0.40),
                Builtin::High,
                Outcome::BlockedByStep,
            ),
            (
                CourseSpec::flat(CourseKind::Overhanging, 0.40),
                Builtin::High,
                Outcome::BlockedByCeiling,
            ),
            (
                CourseSpec::flat(CourseKind::Obstacle, 0.40),
                Builtin::Teacher,
                Outcome::BlockedByStep,
            ),
        ] {
            let early = run(spec, &on, policy.instance().unwrap().as_mut());
            let full = run(spec, &off, policy.instance().unwrap().as_mut());
            let what = format!("{} {spec:?}", policy.name());
            assert_eq!((early.outcome, full.outcome), (block, block), "{what}");
            assert!(early.stuck && !full.stuck, "{what}: {early:?} {full:?}");
            assert_eq!(full.time, on.time_limit, "{what}");
            // the block is reached after about 3 s (the feature's face is 3 m ahead)
            assert!(
                early.time > on.stuck_time && early.time < 12.0,
                "{what}: {}",
                early.time
            );
            assert!((early.progress - full.progress).abs() < 0.01, "{what}");
            // where it ended differs by the slide along the face in the rest of the 30 s
            let moved = early.final_position.distance(full.final_position);
            assert!(moved < 1.0, "{what}: {moved}");
            assert!(
                (early.final_position.x - full.final_position.x).abs() < 0.01,
                "{what}"
            );
            assert!(
                early.blocked_steps + early.trunk_contact_steps > 0 || policy == Builtin::Teacher
            );
        }
        // standing in the open: no block ahead, so a plain timeout at the limit
        let open = run(
            CourseSpec::flat(CourseKind::Obstacle, 0.05),
            &on,
            &mut Stand,
        );
        assert_eq!(
            (open.outcome, open.stuck, open.time),
            (Outcome::Timeout, false, on.time_limit)
        );
        // the rule's setting is checked
        for bad in [-1.0, f32::NAN, 4000.0] {
            let cfg = EpisodeConfig {
                stuck_time: bad,
                ..on.clone()
            };
            assert!(cfg.validate().is_err(), "{bad}");
        }
    }
}
