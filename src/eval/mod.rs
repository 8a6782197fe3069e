//! The evaluation harness: runs policies on the benchmark [`courses`](crate::courses) in a
//! rapier world and reports success rates.
//!
//! Data flows one way: a course's [`Terrain`](crate::Terrain) → [`world`] (rapier colliders)
//! → per step: [`observe`] (voxels, height scan, rays, proprioception) → [`policy`] (built-in
//! or ONNX) → [`robot`] (the reduced-order model follows the 6D command).

pub mod episode;
pub mod observe;
pub mod policy;
pub mod robot;
pub mod world;

pub use observe::{Needs, Observation, ObservationConfig, Observer};
pub use policy::{Policy, PolicySource};
pub use robot::{Command, Robot, RobotConfig, RobotState};
pub use world::World;
