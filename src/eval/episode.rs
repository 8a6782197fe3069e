//! One episode: a policy drives the robot from a start towards a goal until it reaches the
//! goal, falls, or runs out of time.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::observe::{ObservationConfig, Observer};
use super::policy::{Context, Policy};
use super::robot::{Robot, RobotConfig};
use super::world::World;
use crate::{Error, Result};

/// How episodes run.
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
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            policy_rate: 50.0,
            time_limit: 30.0,
            goal_radius: 0.5,
            start_jitter: 0.5,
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
        if !(self.start_jitter.is_finite() && self.start_jitter >= 0.0) {
            return Err(Error::config(
                "episode.start_jitter",
                self.start_jitter,
                "a finite number of at least 0",
            ));
        }
        Ok(())
    }

    /// Steps in a full episode.
    pub fn max_steps(&self) -> usize {
        (self.time_limit * self.policy_rate).round() as usize
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Reached the goal in time.
    Success,
    /// Still short of the goal when time ran out.
    Timeout,
    /// Fell off an edge.
    Fell,
}

/// What happened in one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
}

/// The start, goal and seed of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// Start (x, y; the robot stands on the ground there), facing the goal.
    pub start: Vec2,
    /// Goal (x, y).
    pub goal: Vec2,
    /// Seed of the sensor noise.
    pub seed: u64,
}

/// Runs one episode of `policy` in `world`.
pub fn run_episode(
    world: &World,
    robot: &RobotConfig,
    observations: &ObservationConfig,
    cfg: &EpisodeConfig,
    trial: &Trial,
    policy: &mut dyn Policy,
) -> Result<EpisodeResult> {
    let to_goal = trial.goal - trial.start;
    let distance = to_goal.length();
    let yaw = to_goal.y.atan2(to_goal.x);
    let mut bot = Robot::spawn(robot, world, trial.start, yaw)?;
    let goal = trial.goal.extend(
        world
            .ground_below(trial.goal.extend(bot.state.position.z + 10.0), 100.0)
            .unwrap_or(0.0),
    );
    let mut observer = Observer::new(observations, robot, trial.seed);
    let needs = policy.needs();
    let dt = 1.0 / cfg.policy_rate;
    let steps = cfg.max_steps();
    let mut result = EpisodeResult {
        outcome: Outcome::Timeout,
        time: cfg.time_limit,
        progress: 0.0,
        trunk_contact_steps: 0,
        blocked_steps: 0,
        final_position: bot.state.position,
    };
    for step in 0..steps {
        let time_left = cfg.time_limit - step as f32 * dt;
        let obs = observer.observe(world, &bot.state, goal, time_left, cfg.time_limit, needs);
        let ctx = Context {
            world,
            state: &bot.state,
            robot,
            goal,
            step,
        };
        let command = policy.act(obs, &ctx)?;
        let ev = bot.step(world, command, dt);
        result.trunk_contact_steps += u32::from(ev.trunk_contact);
        result.blocked_steps += u32::from(ev.legs_blocked);
        let p = bot.state.position.truncate();
        if distance > 0.0 {
            let along = (p - trial.start).dot(to_goal) / (distance * distance);
            result.progress = result.progress.max(along.clamp(0.0, 1.0));
        }
        result.final_position = bot.state.position;
        let elapsed = (step + 1) as f32 * dt;
        if ev.fell {
            result.outcome = Outcome::Fell;
            result.time = elapsed;
            break;
        }
        if p.distance(trial.goal) <= cfg.goal_radius {
            result.outcome = Outcome::Success;
            result.time = elapsed;
            result.progress = 1.0;
            break;
        }
    }
    Ok(result)
}
