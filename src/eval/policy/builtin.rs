//! The built-in policies: the paper's two baselines and a privileged teacher.
//!
//! - `high` always walks straight ahead at `walk_speed` and the normal body height
//!   (`high_height`), level.
//! - `low` does the same crouched (`low_height`).
//!
//! Both send one constant command for the whole episode: the courses start the robot facing
//! the goal, so walking straight ahead reaches it if nothing stops the robot.
//! - `teacher` is privileged: at its first step it plans a path with the true geometry
//!   ([`feasibility::plan_cached`] with the [`feasibility::shared_cache`], so the trials of
//!   one course sample its lattice once: trunk poses heading start → goal, each with the
//!   body heights and the roll or pitch that fit there, exactly from the solids), then
//!   follows it: it holds the
//!   heading (yaw rate), moves along and across the path (vx, vy: sideways to line up with an
//!   opening or to the high side of a rolled plate), takes the body height nearest
//!   `high_height`, and at least [`TEACHER_HEIGHT_MARGIN`] over the lowest, that fits the path
//!   ahead from near to far, and the tilt of the tightest position close ahead (roll under a
//!   rolled plate, pitch along a pitched one, level before its low edge). It slows
//!   down while its height or tilt is far from the one it needs. Where no path reaches the
//!   goal it walks to the farthest reachable position with a level trunk and stops there, at
//!   the height that fits (standing in front of an obstacle too tall to climb, or of an
//!   overhang too low to pass; it never presses into a face it cannot pass).

use super::{Context, Policy, PolicySource};
use crate::eval::feasibility::{self, Plan};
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
        Ok(match self {
            Builtin::Teacher => Box::new(Teacher::default()),
            b => Box::new(*b),
        })
    }
}

impl Policy for Builtin {
    fn needs(&self) -> Needs {
        Needs::default()
    }

    /// `high` and `low` send their constant command; `teacher` called here (not through
    /// [`PolicySource::instance`]) plans afresh at every step.
    fn act(&mut self, obs: &Observation, ctx: &Context) -> Result<Command> {
        let r = ctx.robot;
        let height = match self {
            Builtin::High => r.high_height,
            Builtin::Low => r.low_height,
            Builtin::Teacher => return Teacher::default().act(obs, ctx),
        };
        Ok(Command {
            vx: r.walk_speed,
            height,
            ..Command::default()
        })
    }
}

/// How far ahead along its path the teacher plans its body height, m.
pub const TEACHER_LOOKAHEAD: f32 = 1.6;
/// How far ahead along its path the teacher looks for the tilt it needs, m.
pub const TEACHER_TILT_LOOKAHEAD: f32 = 0.6;
/// Gap the teacher keeps between the trunk top and a ceiling, m (the plan's).
pub const TEACHER_HEAD_MARGIN: f32 = feasibility::HEAD_MARGIN;
/// Extra step clearance the teacher keeps over what rises ahead, m (the plan's).
pub const TEACHER_STEP_MARGIN: f32 = feasibility::STEP_MARGIN;
/// Body height the teacher keeps over the lowest that fits the path ahead, where the
/// highest allows it, m.
pub const TEACHER_HEIGHT_MARGIN: f32 = 0.04;
/// Height (or tilt × half trunk size) error at which the teacher walks at a quarter of its
/// speed, m.
const TEACHER_SLOWDOWN: f32 = 0.12;
/// How far ahead along the path the teacher steers to, m.
const TEACHER_CARROT: f32 = 0.3;
/// Gain from position error to velocity, 1/s.
const TEACHER_GAIN: f32 = 3.0;
/// Gain from heading error to yaw rate, 1/s.
const TEACHER_YAW_GAIN: f32 = 3.0;

/// The privileged teacher of one episode: its plan (made at its first step) and how far
/// along it it is.
#[derive(Debug, Clone, Default)]
pub struct Teacher {
    plan: Option<Plan>,
    along: usize,
}

impl Teacher {
    /// The plan, once made.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }
}

impl Policy for Teacher {
    fn needs(&self) -> Needs {
        Needs::default()
    }

    fn act(&mut self, _obs: &Observation, ctx: &Context) -> Result<Command> {
        let r = ctx.robot;
        let s = ctx.state;
        let here = s.position.truncate();
        let plan = self.plan.get_or_insert_with(|| {
            let goal = ctx.goal.truncate();
            let cache = feasibility::shared_cache();
            let mut p = feasibility::plan_cached(ctx.world, r, here, goal, cache);
            // a way that does not reach the goal ends before what blocks it, level: not
            // with the nose tilted under an overhang it cannot pass
            if !p.reaches_goal {
                while p.path.len() > 1
                    && p.path
                        .last()
                        .is_some_and(|w| (w.roll, w.pitch) != (0.0, 0.0))
                {
                    p.path.pop();
                }
            }
            p
        });
        let path = &plan.path;
        if path.is_empty() {
            return Ok(Command {
                height: r.high_height,
                ..Command::default()
            });
        }
        // progress: the nearest path point, never going back
        let spacing = feasibility::ACROSS;
        let window = (1.0 / spacing) as usize;
        let last = path.len() - 1;
        let from = self.along.min(last);
        let to = (from + window).min(last);
        self.along = (from..=to)
            .min_by(|&a, &b| {
                path[a]
                    .at
                    .distance_squared(here)
                    .total_cmp(&path[b].at.distance_squared(here))
            })
            .unwrap_or(from);
        let k = self.along;
        // the path ahead, by distance along it
        let mut ahead = vec![(0.0f32, k)];
        let mut d = 0.0;
        for m in k + 1..=last {
            d += path[m - 1].at.distance(path[m].at);
            if d > TEACHER_LOOKAHEAD {
                break;
            }
            ahead.push((d, m));
        }
        // height: intersect the intervals from near to far until they conflict
        let (mut lo, mut hi) = r.height_range;
        for &(_, m) in &ahead {
            let (l, h) = (lo.max(path[m].lo), hi.min(path[m].hi));
            if l > h {
                break;
            }
            (lo, hi) = (l, h);
        }
        // with some room over the lowest that fits where there is room for it (the legs then
        // clear what rises a little off the path too)
        let height = r.high_height.max(lo + TEACHER_HEIGHT_MARGIN).min(hi);
        // tilt: that of the tightest position close ahead (level where a level trunk is
        // what fits the tightest place, e.g. under a pitched plate's low edge)
        let (roll, pitch) = ahead
            .iter()
            .filter(|&&(d, _)| d <= TEACHER_TILT_LOOKAHEAD)
            .min_by(|a, b| {
                let slack = |m: usize| path[m].hi - path[m].lo;
                slack(a.1).total_cmp(&slack(b.1))
            })
            .map_or((0.0, 0.0), |&(_, m)| (path[m].roll, path[m].pitch));
        // heading and motion towards a point a little ahead on the path
        let carrot = ahead
            .iter()
            .find(|&&(d, _)| d >= TEACHER_CARROT)
            .map_or(path[last].at, |&(_, m)| path[m].at);
        let turn = wrap(plan.yaw - s.yaw);
        let yaw_rate = TEACHER_YAW_GAIN * turn;
        let half = r.half_extents();
        let error = (s.body_height - height).abs()
            + (s.roll - roll).abs() * half.y
            + (s.pitch - pitch).abs() * half.x;
        let slow = (1.0 - error / TEACHER_SLOWDOWN).clamp(0.25, 1.0)
            * (1.0 - turn.abs() / 0.3).clamp(0.0, 1.0);
        let speed = r.walk_speed * slow;
        let want = (carrot - here) * TEACHER_GAIN;
        let want = want.clamp_length_max(speed);
        let local = glam::Vec2::from_angle(-s.yaw).rotate(want);
        Ok(Command {
            vx: local.x,
            vy: local.y,
            yaw_rate,
            roll,
            pitch,
            height,
        })
    }
}

/// An angle in (−π, π].
fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    a - t * ((a + std::f32::consts::PI) / t).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::courses::{self, CourseKind, CourseParams, CourseSpec};
    use crate::eval::robot::{Robot, RobotConfig};
    use crate::eval::world::World;
    use crate::TileLibrary;

    fn first_command(spec: CourseSpec) -> (Teacher, Command) {
        first_command_at(spec, 0.0)
    }

    /// The teacher's first command with the robot spawned at the start, heading `yaw`.
    fn first_command_at(spec: CourseSpec, yaw: f32) -> (Teacher, Command) {
        let r = RobotConfig::default();
        let c = courses::build(&TileLibrary::default(), &CourseParams::default(), &spec).unwrap();
        let world = World::new(&c.terrain).unwrap();
        let robot = Robot::spawn(&r, &world, c.start.truncate(), yaw).unwrap();
        let ctx = Context {
            world: &world,
            state: &robot.state,
            robot: &r,
            goal: c.goal,
            step: 0,
        };
        let mut t = Teacher::default();
        let cmd = t.act(&Observation::default(), &ctx).unwrap();
        (t, cmd)
    }

    /// Turned off the way, the teacher turns back (yaw rate against the error) and walks in
    /// the world's +x, which in its own frame needs vy of the right sign.
    #[test]
    fn the_teacher_turns_back_to_its_heading_and_moves_along_the_way() {
        for yaw in [0.25f32, -0.25] {
            let (_, cmd) = first_command_at(CourseSpec::flat(CourseKind::Obstacle, 0.1), yaw);
            assert!(cmd.yaw_rate * yaw < 0.0, "{yaw}: {cmd:?}");
            assert!(cmd.vy * yaw < 0.0, "{yaw}: {cmd:?}");
        }
    }

    /// Under a rolled plate whose level crouch does not fit, the plan goes to the high side
    /// rolled with the plate; before an obstacle too tall to climb it stops short of the
    /// face, standing.
    #[test]
    fn the_teacher_plans_roll_and_stops_before_what_it_cannot_climb() {
        let r = RobotConfig::default();
        let (t, _) = first_command(CourseSpec::with_second(CourseKind::TiltedRoll, 0.20, 0.25));
        let plan = t.plan().unwrap();
        assert!(plan.reaches_goal);
        let rolled = plan
            .path
            .iter()
            .filter(|w| (w.roll - 0.25).abs() < 0.03)
            .count();
        assert!(rolled > 5, "{rolled}");
        let (t, cmd) = first_command(CourseSpec::flat(CourseKind::Obstacle, 0.40));
        let plan = t.plan().unwrap();
        assert!(!plan.reaches_goal);
        let end = plan.path.last().unwrap().at.x + r.half_extents().x;
        let face = CourseParams::default().midpoint() as f32 - 0.5;
        assert!(end < face && end > face - 0.15, "{end} {face}");
        assert_eq!(cmd.height, r.high_height);
    }
}
