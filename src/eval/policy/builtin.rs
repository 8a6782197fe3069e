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
//!   hangs ahead; its pitch follows the slope of the ceiling over it (tilted plates). It walks
//!   straight ahead and slows down while its body height is far from the one it needs.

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
        let (height, vx, pitch) = match self {
            Builtin::High => (r.high_height, r.walk_speed, 0.0),
            Builtin::Low => (r.low_height, r.walk_speed, 0.0),
            Builtin::Teacher => {
                let (h, pitch) = teacher_plan(ctx);
                // slow down while the body is far from the height it needs
                let error = (ctx.state.body_height - h).abs();
                let slow = (1.0 - error / TEACHER_SLOWDOWN).clamp(0.25, 1.0);
                (h, r.walk_speed * slow, pitch)
            }
        };
        Ok(Command {
            vx,
            pitch,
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

/// The teacher's body height and pitch. The pitch follows the slope of the true ceiling over
/// the trunk where it stands (least squares over the footprint samples under an overhang;
/// level when nothing or a level slab hangs above), within `max_tilt`. For the height, trunk
/// positions ahead (from where it is to [`TEACHER_LOOKAHEAD`]) each bound it from below
/// (step over the highest floor under the footprint, relative to the five-sample ground mean
/// there) and from above (the pitched trunk's top under the lowest ceiling); the bounds are
/// intersected from near to far until they conflict, and the height nearest to `high_height`
/// within them is chosen, so the nearest constraints win.
fn teacher_plan(ctx: &Context) -> (f32, f32) {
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
    // pitch: nose down by the ceiling's slope over the footprint where it stands
    let (mut n, mut su, mut sc, mut suu, mut suc) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
    for (m, row) in profile.iter().enumerate().take(nx + 1) {
        let u = -half.x + m as f32 * du;
        for &(_, c) in row {
            if c.is_finite() {
                (n, su, sc, suu, suc) = (n + 1.0, su + u, sc + c, suu + u * u, suc + u * c);
            }
        }
    }
    let denominator = n * suu - su * su;
    let slope = if n >= 6.0 && denominator > 1e-6 {
        (n * suc - su * sc) / denominator
    } else {
        0.0
    };
    // a ceiling falling forward (slope < 0) asks for the nose down (positive pitch)
    let pitch = (-slope).atan().clamp(-r.max_tilt.1, r.max_tilt.1);
    let (sin, cos) = pitch.sin_cos();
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
        // (the trunk's top at offset u along it, pitched: centre + half.z·cos − u·sin)
        let (mut top, mut room) = (f32::NEG_INFINITY, f32::INFINITY);
        for (m, row) in profile[k..=k + nx + 1].iter().enumerate() {
            let u = (-half.x + m as f32 * du).min(half.x);
            for &(f, c) in row {
                top = top.max(f);
                room = room.min(c - (half.z * cos - u * sin));
            }
        }
        let need = r.height_for_step(top - ground + TEACHER_STEP_MARGIN);
        let fit = room - ground - TEACHER_HEAD_MARGIN;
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
    (r.high_height.clamp(lo, hi), pitch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::courses::{self, CourseKind, CourseParams, CourseSpec};
    use crate::eval::robot::{Robot, RobotConfig};
    use crate::eval::world::World;
    use crate::TileLibrary;
    use glam::Quat;
    use glam::Vec3;

    /// Under a plate tilted nose-down by `tilt`, the teacher pitches the same way, and low
    /// enough that the pitched trunk's top clears the plate.
    #[test]
    fn the_teacher_pitches_with_a_tilted_ceiling() {
        let r = RobotConfig::default();
        for tilt in [0.0f32, 0.15, -0.2] {
            let mut c = courses::build(
                &TileLibrary::default(),
                &CourseParams::default(),
                &CourseSpec::flat(CourseKind::Overhanging, 0.7),
            )
            .unwrap();
            let mut o = c.terrain.overhangs()[0].clone();
            o.rotation = Quat::from_rotation_y(tilt);
            o.rpy = Vec3::new(0.0, tilt, 0.0);
            let below = o.center;
            c.terrain.replace_overhang(0, o).unwrap();
            let world = World::new(&c.terrain).unwrap();
            let robot = Robot::spawn(&r, &world, below.truncate(), 0.0).unwrap();
            let ctx = Context {
                world: &world,
                state: &robot.state,
                robot: &r,
                goal: c.goal,
                step: 0,
            };
            let cmd = Builtin::Teacher.act(&Observation::default(), &ctx).unwrap();
            assert!(
                (cmd.pitch - tilt).abs() < 0.01,
                "tilt {tilt}: pitch {}",
                cmd.pitch
            );
            // the plate's underside over the trunk's front and rear ends
            let half = r.half_extents();
            let bottom = |x: f32| {
                let i = world.index();
                let p = glam::Vec2::new(below.x + x, below.y);
                i.ceiling(p, i.floor(p).unwrap())
            };
            for u in [-half.x, half.x] {
                let top = cmd.height + half.z * cmd.pitch.cos() - u * cmd.pitch.sin();
                assert!(
                    top < bottom(u),
                    "tilt {tilt}: top {top} at {u} under {}",
                    bottom(u)
                );
            }
        }
    }
}
