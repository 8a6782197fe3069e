//! The evaluation harness: runs policies on the benchmark [`courses`](crate::courses) in a
//! rapier world and reports success rates with their intervals, how every failure happened
//! and which commands each policy used.
//!
//! Data flows one way: a course's [`Terrain`](crate::Terrain) → [`world`] (rapier colliders)
//! → per step: [`observe`] (voxels, height scan, rays, proprioception) → [`policy`] (built-in
//! or ONNX) → [`robot`] (the reduced-order model follows the 6D command); [`table`] runs the
//! episodes (whole or as [`shard`]s), [`stats`] and [`report`] summarise them.

pub mod dispatch;
pub mod env;
pub mod episode;
pub mod feasibility;
pub mod observe;
pub mod policy;
pub mod report;
pub mod robot;
pub mod shard;
pub mod stats;
pub mod table;
pub mod world;

pub use episode::{
    run_episode, CommandMeans, Episode, EpisodeConfig, EpisodeResult, EpisodeStep, Outcome,
    RobotJitter, Trial,
};
pub use observe::{Needs, Observation, ObservationConfig, Observer};
pub use policy::{Policy, PolicySource};
pub use robot::{Command, Robot, RobotConfig, RobotState};
pub use table::{evaluate, evaluate_specs, EvalConfig, Table};
pub use world::World;
