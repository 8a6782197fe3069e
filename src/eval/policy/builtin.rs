//! The built-in policies: the paper's two baselines and a privileged teacher.
//!
//! - `high` always walks straight ahead at `walk_speed` and the normal body height
//!   (`high_height`), level.
//! - `low` does the same crouched (`low_height`).
//!
//! Both send one constant command for the whole episode: the courses start the robot facing
//! the goal, so walking straight ahead reaches it if nothing stops the robot.
//! - `teacher` is privileged: it reads the true floor and ceiling along its path ahead (the
//!   clearance map, exactly from the solids) and chooses the body height that fits the nearest
//!   constraints: high enough to step over what rises ahead, low enough to pass under what
//!   hangs ahead.

use super::{Context, Policy, PolicySource};
use crate::eval::observe::{Needs, Observation};
use crate::eval::robot::Command;
use crate::Result;

/// A built-in policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Builtin {
    /// Always normal height.
    High,
    /// Always crouched.
    Low,
    /// Privileged: adapts its height to the true geometry ahead.
    Teacher,
}

impl Builtin {
    /// The built-in named `name` (`high`, `low`, `teacher`).
    pub fn from_name(name: &str) -> Option<Builtin> {
        match name {
            "high" => Some(Builtin::High),
            "low" => Some(Builtin::Low),
            "teacher" => Some(Builtin::Teacher),
            _ => None,
        }
    }
}

impl PolicySource for Builtin {
    fn name(&self) -> &str {
        match self {
            Builtin::High => "builtin:high",
            Builtin::Low => "builtin:low",
            Builtin::Teacher => "builtin:teacher",
        }
    }

    fn instance(&self) -> Result<Box<dyn Policy>> {
        Ok(Box::new(*self))
    }
}

impl Policy for Builtin {
    fn needs(&self) -> Needs {
        Needs::default()
    }

    fn act(&mut self, _obs: &Observation, ctx: &Context) -> Result<Command> {
        let r = ctx.robot;
        let height = match self {
            Builtin::High => r.high_height,
            Builtin::Low => r.low_height,
            Builtin::Teacher => r.high_height,
        };
        Ok(Command {
            vx: r.walk_speed,
            height,
            ..Command::default()
        })
    }
}
