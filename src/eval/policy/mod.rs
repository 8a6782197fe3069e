//! Policies: what chooses the robot's 6D command each step, behind one trait.
//!
//! A [`PolicySource`] is loaded once (`builtin:high`, `builtin:low`, `builtin:teacher`, or an
//! ONNX file) and makes a fresh [`Policy`] for every episode, so episodes run in parallel and
//! a recurrent policy's hidden state starts from zeros each time.

pub mod builtin;
pub mod onnx;

use std::path::Path;
use std::sync::Arc;

use glam::Vec3;

use super::observe::{Needs, Observation, ObservationConfig};
use super::robot::{Command, RobotConfig, RobotState};
use super::world::World;
use crate::Result;

/// What a policy may read besides its observations. Only privileged policies (the teacher)
/// look at the world and the true state; everything else must come from the observations.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The world (true geometry).
    pub world: &'a World<'a>,
    /// The robot's true state.
    pub state: &'a RobotState,
    /// The robot's parameters.
    pub robot: &'a RobotConfig,
    /// The goal, world frame.
    pub goal: Vec3,
    /// Policy steps since the episode started.
    pub step: usize,
}

/// One episode's policy: called at the policy rate with that step's observations.
pub trait Policy: Send {
    /// Which observations it reads (the others are not computed).
    fn needs(&self) -> Needs;
    /// The command for this step.
    fn act(&mut self, obs: &Observation, ctx: &Context) -> Result<Command>;
}

/// A loaded policy that makes one [`Policy`] per episode.
pub trait PolicySource: Send + Sync {
    /// The name it is reported under (`builtin:high`, or the file name).
    fn name(&self) -> &str;
    /// A fresh policy for one episode.
    fn instance(&self) -> Result<Box<dyn Policy>>;
}

pub use crate::error::policy::{Cause, PolicyAt, PolicyErrorKind, TractStage, ACCEPTED};

/// Loads `spec`: `builtin:high`, `builtin:low`, `builtin:teacher`, or an ONNX file, checked
/// against the I/O contract for observations shaped by `obs`.
pub fn load(spec: &str, obs: &ObservationConfig) -> Result<Arc<dyn PolicySource>> {
    if let Some(name) = spec.strip_prefix("builtin:") {
        return builtin::Builtin::from_name(name)
            .map(|b| Arc::new(b) as Arc<dyn PolicySource>)
            .ok_or_else(|| PolicyErrorKind::UnknownBuiltin.of(spec));
    }
    let path = Path::new(spec);
    if !path.is_file() {
        return Err(PolicyErrorKind::NotFound {
            exists: path.exists(),
        }
        .of(spec));
    }
    Ok(Arc::new(onnx::OnnxPolicy::load(path, obs)?))
}
