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
        let (height, vx) = match self {
            Builtin::High => (r.high_height, r.walk_speed),
            Builtin::Low => (r.low_height, r.walk_speed),
            Builtin::Teacher => {
                let h = teacher_height(ctx);
                // slow down while the body is far from the height it needs
                let error = (ctx.state.body_height - h).abs();
                let slow = (1.0 - error / TEACHER_SLOWDOWN).clamp(0.25, 1.0);
                (h, r.walk_speed * slow)
            }
        };
        Ok(Command {
            vx,
            height,
            ..Command::default()
        })
    }
}

/// How far ahead of the trunk centre the teacher looks, m.
pub const TEACHER_LOOKAHEAD: f32 = 1.6;
/// Largest spacing of the teacher's samples along its path, m.
const TEACHER_STEP: f32 = 0.05;
/// Gap the teacher keeps between the trunk top and a ceiling, m.
pub const TEACHER_HEAD_MARGIN: f32 = 0.03;
/// Extra step clearance the teacher keeps over what rises ahead, m.
pub const TEACHER_STEP_MARGIN: f32 = 0.03;
/// Height error at which the teacher walks at a quarter of its speed, m.
const TEACHER_SLOWDOWN: f32 = 0.12;

/// The teacher's body height: for trunk positions ahead (from where it is to
/// [`TEACHER_LOOKAHEAD`]), each footprint sample's true floor and ceiling bound the height
/// from below (step over the highest floor under the footprint, relative to the five-sample
/// ground mean there) and from above (trunk top under the lowest ceiling); the bounds are
/// intersected from near to far until they conflict, and the height nearest to `high_height`
/// within them is chosen, so the nearest constraints win.
fn teacher_height(ctx: &Context) -> f32 {
    let r = ctx.robot;
    let index = ctx.world.index();
    let half = r.half_extents();
    let heading = glam::Vec2::from_angle(ctx.state.yaw);
    let side = heading.perp();
    let centre = ctx.state.position.truncate();
    let at = |u: f32, v: f32| centre + heading * u + side * v;
    // the true floor and ceiling along three lines (the footprint's sides and middle), from
    // the trunk's rear to one sample beyond its front at the farthest position
    let nx = (r.trunk.0 / TEACHER_STEP).ceil().max(1.0) as usize;
    let du = r.trunk.0 / nx as f32;
    let steps = (TEACHER_LOOKAHEAD / du).ceil() as usize;
    let lines = [-half.y, 0.0, half.y];
    let profile: Vec<[(f32, f32); 3]> = (0..=steps + nx + 1)
        .map(|m| {
            let u = -half.x + m as f32 * du;
            lines.map(|v| {
                let p = at(u, v);
                index
                    .floor(p)
                    .map_or((f32::NEG_INFINITY, f32::INFINITY), |f| {
                        (f, index.ceiling(p, f))
                    })
            })
        })
        .collect();
    let (mut lo, mut hi) = r.height_range;
    for k in 0..=steps {
        let u0 = k as f32 * du;
        // the ground mean the robot would measure there (its five samples)
        let mut sum = 0.0;
        let mut n = 0;
        for o in r.ground_sample_offsets() {
            if let Some(f) = index.floor(at(u0 + o.x, o.y)) {
                sum += f;
                n += 1;
            }
        }
        if n < 3 {
            break; // an edge ahead: plan no further
        }
        let ground = sum / n as f32;
        // the footprint and one sample beyond its front: what the legs and the trunk run
        // into on the way to the next position
        let (mut top, mut ceiling) = (f32::NEG_INFINITY, f32::INFINITY);
        for row in &profile[k..=k + nx + 1] {
            for &(f, c) in row {
                top = top.max(f);
                ceiling = ceiling.min(c);
            }
        }
        let need = r.height_for_step(top - ground + TEACHER_STEP_MARGIN);
        let fit = ceiling - ground - half.z - TEACHER_HEAD_MARGIN;
        let (l, h) = (lo.max(need), hi.min(fit));
        if l > h {
            if k == 0 {
                // no height fits where it stands: keep under the ceiling
                lo = lo.min(hi.min(fit).max(r.height_range.0));
                hi = lo;
            }
            break;
        }
        (lo, hi) = (l, h);
    }
    r.high_height.clamp(lo, hi)
}
