//! The evaluation harness: runs policies on the benchmark [`courses`](crate::courses) in a
//! rapier world and reports success rates.
//!
//! Data flows one way: a course's [`Terrain`](crate::Terrain) → [`world`] (rapier colliders)
//! → per step: [`observe`] (voxels, height scan, rays, proprioception) → [`policy`] (built-in
//! or ONNX) → [`robot`] (the reduced-order model follows the 6D command).

pub mod episode;
pub mod feasibility;
pub mod observe;
pub mod policy;
pub mod report;
pub mod robot;
pub mod table;
pub mod world;

pub use episode::{run_episode, EpisodeConfig, EpisodeResult, Outcome, Trial};
pub use observe::{Needs, Observation, ObservationConfig, Observer};
pub use policy::{Policy, PolicySource};
pub use robot::{Command, Robot, RobotConfig, RobotState};
pub use table::{evaluate, EvalConfig, Table};
pub use world::World;
