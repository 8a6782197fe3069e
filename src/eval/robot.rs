//! The reduced-order robot: an ANYmal-C-sized trunk that follows the low-level policy's 6D
//! command, moved through the [`World`] by rapier shape casts.
//!
//! The robot is two boxes: the **trunk** (with its yaw, roll and pitch) and the **legs**, a
//! box with the trunk's footprint (yaw only) from the step clearance above the ground mean up
//! to the trunk's bottom. The step clearance is `step_gain · (body height − step_zero_height)`,
//! so a crouched robot cannot lift its feet high and is stopped by lower obstacles.
//!
//! # Invariants
//!
//! Whatever the command sequence (turning, rolling, pitching, changing height, reversing,
//! strafing, in any order), after every step that is not a fall:
//! - **No penetration.** Neither the trunk nor the leg box intersects any solid deeper than
//!   `skin`: every change of the state passes the *validity test* (the boxes shrunk by half
//!   the skin intersect nothing), or is refused.
//! - **Step clearance.** The legs never get onto a riser taller than the current step
//!   clearance: such a riser would be inside the leg box. The corner ground samples are inset
//!   by `skin`, so a riser the leg box merely touches cannot raise the ground mean (and with
//!   it the legs) either.
//! - **Ceilings never pin the robot.** A trunk pressed against a ceiling can lower (down to
//!   `height_range.0`, or until the legs rest on what is under them) and move away along or
//!   under it: hits of a cast on a surface the box already touches and moves
//!   parallel to (within about 6°) are grazes and do not stop the motion, and a body held
//!   down by a ceiling resets its height set point to where it is.
//!
//! Each step of `dt` seconds:
//! 1. The command is clamped to the limits of [`RobotConfig`]; velocities, yaw rate, roll,
//!    pitch and the body-height set point track it with a first-order lag (time constants
//!    `velocity_lag`, `attitude_lag`, `height_lag`) and rate limits (`max_acceleration`,
//!    `max_tilt_rate`, `max_height_rate`).
//! 2. The yaw turns unless the turned trunk or leg box fails the validity test.
//! 3. The horizontal motion is resolved by shape casts of both boxes against every collider,
//!    sliding along what they hit (up to three contacts per step); grazes are skipped.
//! 4. The ground height is the mean of five downward rapier ray casts (trunk centre and the
//!    four corners of its footprint, inset by `skin`), as in the paper. Fewer than three hits
//!    within `leg_reach` below the feet, or a drop of the mean by more than `max_drop` in one
//!    step, is a fall.
//! 5. Placement: the robot at the new position must pass the validity test; the trunk then
//!    moves vertically towards ground + body-height set point (rising, it is cast upwards and
//!    stops under an overhang; lowering, the trunk and the leg box's bottom are cast down and
//!    stop on what is under them) and must pass it again, and a ceiling must not hold the body
//!    below `height_range.0`. If not, the motion is refused: the largest part of it that
//!    places (by bisection), else none, else not even the turn. Roll and pitch then change
//!    only if the tilted trunk passes the validity test.
//!
//! Trunk contacts, ceiling contacts and leg blocks are reported per step ([`StepEvents`]).
//! What this does not model: leg kinematics and individual footholds, slipping, dynamics of
//! the trunk (mass, inertia, momentum), and contacts of the legs with overhangs above the
//! trunk.

use std::cell::Cell;

use glam::{Quat, Vec2, Vec3};
use rapier3d::parry::query::ShapeCastOptions;
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::{Collider, ColliderHandle, Pose, QueryFilter, QueryPipeline};
use serde::{Deserialize, Serialize};

use super::world::World;
use crate::config::positive;
use crate::error::parse_ron;
use crate::solid::Tag;
use crate::{Error, Result};

/// The documented defaults (what `Default` gives, checked by a unit test).
#[cfg(test)]
const DEFAULT_RON: &str = include_str!("robot.ron");

/// Parameters of the robot model (defaults in `src/eval/robot.ron`). Lengths in metres,
/// angles in radians, times in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Trunk box size: length (x), width (y), height (z).
    pub trunk: (f32, f32, f32),
    /// Body heights (trunk centre above the ground mean) the legs can hold.
    pub height_range: (f32, f32),
    /// Body height at the start of an episode.
    pub initial_height: f32,
    /// Step clearance per metre of body height above `step_zero_height`.
    pub step_gain: f32,
    /// Body height at which the step clearance is zero.
    pub step_zero_height: f32,
    /// Largest |vx| and |vy|, m/s.
    pub max_speed: (f32, f32),
    /// Largest |yaw rate|, rad/s.
    pub max_yaw_rate: f32,
    /// Largest |roll| and |pitch|, rad.
    pub max_tilt: (f32, f32),
    /// Time constant of velocity and yaw-rate tracking, s.
    pub velocity_lag: f32,
    /// Time constant of roll and pitch tracking, s.
    pub attitude_lag: f32,
    /// Time constant of body-height tracking, s.
    pub height_lag: f32,
    /// Largest horizontal acceleration, m/s².
    pub max_acceleration: f32,
    /// Largest body-height rate, m/s.
    pub max_height_rate: f32,
    /// Largest roll and pitch rate, rad/s.
    pub max_tilt_rate: f32,
    /// Largest drop of the ground mean in one step before it counts as a fall, m.
    pub max_drop: f32,
    /// How far below the feet the ground samples look, m.
    pub leg_reach: f32,
    /// Gap kept to the world when a cast stops the robot, m; also the deepest any box of the
    /// robot may penetrate a solid, and the inset of the corner ground samples.
    pub skin: f32,
    /// Body height of the built-in `high` policy.
    pub high_height: f32,
    /// Body height of the built-in `low` policy.
    pub low_height: f32,
    /// Forward speed of the built-in policies, m/s.
    pub walk_speed: f32,
}

impl Default for RobotConfig {
    /// The values of `src/eval/robot.ron` (a unit test keeps the two equal).
    fn default() -> Self {
        RobotConfig {
            trunk: (0.80, 0.40, 0.20),
            height_range: (0.25, 0.60),
            initial_height: 0.52,
            step_gain: 1.0,
            step_zero_height: 0.21,
            max_speed: (1.0, 0.5),
            max_yaw_rate: 1.0,
            max_tilt: (0.4, 0.4),
            velocity_lag: 0.15,
            attitude_lag: 0.15,
            height_lag: 0.20,
            max_acceleration: 2.0,
            max_height_rate: 0.5,
            max_tilt_rate: 1.5,
            max_drop: 0.45,
            leg_reach: 1.0,
            skin: 0.002,
            high_height: 0.52,
            low_height: 0.32,
            walk_speed: 0.8,
        }
    }
}

impl RobotConfig {
    /// Parses a robot config from RON text; errors name `file`, line and column.
    pub fn from_ron(text: &str, file: &str) -> Result<RobotConfig> {
        let cfg: RobotConfig = parse_ron(text, file)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value's range: the trunk, the body heights, the gains and limits, and
    /// the step model, in that order (the first fault is reported).
    pub fn validate(&self) -> Result<()> {
        self.validate_trunk()?;
        self.validate_heights()?;
        self.validate_gains_and_limits()?;
        self.validate_step_model()
    }

    /// The trunk's three sizes are finite and > 0.
    fn validate_trunk(&self) -> Result<()> {
        let (l, w, h) = self.trunk;
        positive("robot.trunk.length", l)?;
        positive("robot.trunk.width", w)?;
        positive("robot.trunk.height", h)
    }

    /// `height_range` is ordered and above half the trunk's height, and every body height
    /// (initial, `high`'s, `low`'s) lies in it.
    fn validate_heights(&self) -> Result<()> {
        let h = self.trunk.2;
        let (lo, hi) = self.height_range;
        if !(lo.is_finite() && hi.is_finite() && lo > h * 0.5 && lo <= hi) {
            return Err(Error::config(
                "robot.height_range",
                format!("({lo}, {hi})"),
                "(low, high) with half the trunk height < low <= high",
            ));
        }
        for (field, x) in [
            ("robot.initial_height", self.initial_height),
            ("robot.high_height", self.high_height),
            ("robot.low_height", self.low_height),
        ] {
            if !(lo..=hi).contains(&x) {
                return Err(Error::config(
                    field,
                    x,
                    &format!("a body height within height_range [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }

    /// The step gain, speed, tilt and rate limits, lags, fall thresholds, skin and walking
    /// speed are finite and > 0.
    fn validate_gains_and_limits(&self) -> Result<()> {
        for (field, x) in [
            ("robot.step_gain", self.step_gain),
            ("robot.max_speed.x", self.max_speed.0),
            ("robot.max_speed.y", self.max_speed.1),
            ("robot.max_yaw_rate", self.max_yaw_rate),
            ("robot.max_tilt.roll", self.max_tilt.0),
            ("robot.max_tilt.pitch", self.max_tilt.1),
            ("robot.velocity_lag", self.velocity_lag),
            ("robot.attitude_lag", self.attitude_lag),
            ("robot.height_lag", self.height_lag),
            ("robot.max_acceleration", self.max_acceleration),
            ("robot.max_height_rate", self.max_height_rate),
            ("robot.max_tilt_rate", self.max_tilt_rate),
            ("robot.max_drop", self.max_drop),
            ("robot.leg_reach", self.leg_reach),
            ("robot.skin", self.skin),
            ("robot.walk_speed", self.walk_speed),
        ] {
            positive(field, x)?;
        }
        Ok(())
    }

    /// `step_zero_height` is finite.
    fn validate_step_model(&self) -> Result<()> {
        if !self.step_zero_height.is_finite() {
            return Err(Error::config(
                "robot.step_zero_height",
                self.step_zero_height,
                "a finite number",
            ));
        }
        Ok(())
    }

    /// Half extents of the trunk box.
    pub fn half_extents(&self) -> Vec3 {
        Vec3::new(self.trunk.0, self.trunk.1, self.trunk.2) * 0.5
    }

    /// How high the feet can lift at body height `h`: `step_gain · (h − step_zero_height)`,
    /// at least 0.
    pub fn step_clearance(&self, h: f32) -> f32 {
        (self.step_gain * (h - self.step_zero_height)).max(0.0)
    }

    /// The lowest body height whose step clearance is `rise`.
    pub fn height_for_step(&self, rise: f32) -> f32 {
        self.step_zero_height + rise.max(0.0) / self.step_gain
    }

    /// The five ground-sample points (trunk centre, then the footprint corners inset by
    /// `skin`) in the yaw-aligned frame, z = 0. The inset keeps a corner sample off the top
    /// of a solid the leg box touches (within its tolerance) beside it: such a sample would
    /// raise the ground mean, and with it the legs, over a riser they cannot clear.
    pub fn ground_sample_offsets(&self) -> [Vec2; 5] {
        let inset = |half: f32| (half - self.skin).max(half * 0.5);
        let (hx, hy) = (inset(self.trunk.0 * 0.5), inset(self.trunk.1 * 0.5));
        [
            Vec2::ZERO,
            Vec2::new(hx, hy),
            Vec2::new(hx, -hy),
            Vec2::new(-hx, hy),
            Vec2::new(-hx, -hy),
        ]
    }
}

/// The low-level command: what the high-level policy asks the robot to do.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Forward velocity in the yaw-aligned frame, m/s.
    pub vx: f32,
    /// Leftward velocity in the yaw-aligned frame, m/s.
    pub vy: f32,
    /// Yaw rate, rad/s, counter-clockwise seen from above.
    pub yaw_rate: f32,
    /// Trunk roll, rad (positive: right side down).
    pub roll: f32,
    /// Trunk pitch, rad (positive: nose down).
    pub pitch: f32,
    /// Body height: trunk centre above the mean of the five ground samples, m.
    pub height: f32,
}

impl Command {
    /// The six numbers in contract order (vx, vy, yaw rate, roll, pitch, body height).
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

    /// A command from six numbers in contract order.
    pub fn from_array(a: [f32; 6]) -> Command {
        Command {
            vx: a[0],
            vy: a[1],
            yaw_rate: a[2],
            roll: a[3],
            pitch: a[4],
            height: a[5],
        }
    }

    /// The command within the robot's limits (non-finite numbers become 0, or the lowest
    /// body height).
    pub fn clamped(self, cfg: &RobotConfig) -> Command {
        let c = |x: f32, m: f32| if x.is_finite() { x.clamp(-m, m) } else { 0.0 };
        let (lo, hi) = cfg.height_range;
        Command {
            vx: c(self.vx, cfg.max_speed.0),
            vy: c(self.vy, cfg.max_speed.1),
            yaw_rate: c(self.yaw_rate, cfg.max_yaw_rate),
            roll: c(self.roll, cfg.max_tilt.0),
            pitch: c(self.pitch, cfg.max_tilt.1),
            height: if self.height.is_finite() {
                self.height.clamp(lo, hi)
            } else {
                lo
            },
        }
    }
}

/// Where the robot is and how it moves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotState {
    /// Trunk centre, world frame.
    pub position: Vec3,
    /// Heading, rad (0 = +x).
    pub yaw: f32,
    /// Trunk roll, rad.
    pub roll: f32,
    /// Trunk pitch, rad.
    pub pitch: f32,
    /// Trunk velocity over the last step, world frame, m/s.
    pub velocity: Vec3,
    /// Roll, pitch and yaw rates over the last step, rad/s.
    pub angular_velocity: Vec3,
    /// Trunk centre above the ground mean, m.
    pub body_height: f32,
    /// Mean of the five ground samples, m.
    pub ground: f32,
    /// Tracked velocity set point in the yaw-aligned frame (after lag and limits), m/s.
    pub planar_velocity: Vec2,
    /// Tracked yaw rate set point, rad/s.
    pub yaw_rate: f32,
    /// Tracked body-height set point, m.
    pub height_setpoint: f32,
    /// The last command, as clamped.
    pub command: Command,
    /// Time since the episode started, s.
    pub time: f32,
}

impl RobotState {
    /// Heading rotation (yaw about +z only).
    pub fn heading(&self) -> Quat {
        Quat::from_rotation_z(self.yaw)
    }

    /// Trunk orientation: yaw · pitch · roll.
    pub fn orientation(&self) -> Quat {
        attitude(self.yaw, self.roll, self.pitch)
    }

    /// A world point in the yaw-aligned frame at the trunk centre (x forward, y left, z up).
    pub fn to_yaw_frame(&self, p: Vec3) -> Vec3 {
        self.heading().inverse() * (p - self.position)
    }

    /// A point of the yaw-aligned frame in the world.
    pub fn from_yaw_frame(&self, p: Vec3) -> Vec3 {
        self.position + self.heading() * p
    }
}

fn attitude(yaw: f32, roll: f32, pitch: f32) -> Quat {
    Quat::from_rotation_z(yaw) * Quat::from_rotation_y(pitch) * Quat::from_rotation_x(roll)
}

/// What happened during one step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StepEvents {
    /// The trunk touched the world: it was stopped moving horizontally, rising (into an
    /// overhang), lowering (onto something under it), turning or tilting, or the step's
    /// motion was refused because the trunk would not fit.
    pub trunk_contact: bool,
    /// The legs were stopped by something higher than the step clearance: moving, turning, or
    /// when the new ground would have put a solid into the leg box.
    pub legs_blocked: bool,
    /// The robot fell (no ground under it, or a drop larger than `max_drop`).
    pub fell: bool,
    /// The trunk touched an overhang-tagged solid (a ceiling): one of the trunk contacts above
    /// was with an overhang, or the step's motion was refused because under the ceiling there
    /// the legs could not hold the body up (body height below `height_range.0`).
    pub ceiling_contact: bool,
}

/// The robot in a world.
#[derive(Debug, Clone)]
pub struct Robot<'c> {
    cfg: &'c RobotConfig,
    /// Current state.
    pub state: RobotState,
}

impl<'c> Robot<'c> {
    /// Puts the robot at `start` (x, y) heading `yaw`, standing on the ground there at
    /// `initial_height`, or, where that does not fit (a low ceiling, a riser under the
    /// footprint), at the nearest body height in `height_range` (steps of 1 cm) at which the
    /// trunk and the leg box are clear of every solid; that height is also the set point.
    /// Errors if there is no ground under it or no body height fits.
    pub fn spawn(cfg: &'c RobotConfig, world: &World, start: Vec2, yaw: f32) -> Result<Robot<'c>> {
        let top = world.terrain().bounds().max.z + 1.0;
        let at = |what: &str| {
            Error::config(
                "start",
                format!("({}, {})", start.x, start.y),
                &format!("a start point with {what}"),
            )
        };
        let reach = top - world.terrain().bottom + 1.0;
        let ground = ground_mean(cfg, world, start.extend(top), yaw, reach)
            .ok_or_else(|| at("ground under the whole robot"))?;
        let probe = Probe::new(cfg, world);
        let height = spawn_heights(cfg)
            .into_iter()
            .find(|&h| {
                probe
                    .blocker(start.extend(ground + h), yaw, 0.0, 0.0, ground)
                    .is_none()
            })
            .ok_or_else(|| at("room for the trunk and the legs at some body height"))?;
        let state = RobotState {
            position: start.extend(ground + height),
            yaw,
            roll: 0.0,
            pitch: 0.0,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            body_height: height,
            ground,
            planar_velocity: Vec2::ZERO,
            yaw_rate: 0.0,
            height_setpoint: height,
            command: Command {
                height,
                ..Command::default()
            },
            time: 0.0,
        };
        Ok(Robot { cfg, state })
    }

    /// The robot with parameters `cfg` in `state` (a state an earlier robot with the same
    /// parameters reached): what an [`Episode`](super::episode::Episode), which owns its
    /// parameters and state, steps through.
    pub(crate) fn resume(cfg: &'c RobotConfig, state: RobotState) -> Robot<'c> {
        Robot { cfg, state }
    }

    /// The robot's parameters.
    pub fn config(&self) -> &RobotConfig {
        self.cfg
    }

    /// Advances the robot by `dt` seconds following `command`, in the phases of the module
    /// docs: set points, yaw, horizontal motion, placement (ground and vertical motion, or
    /// refusal of the motion), tilt.
    pub fn step(&mut self, world: &World, command: Command, dt: f32) -> StepEvents {
        let cfg = self.cfg;
        let cmd = command.clamped(cfg);
        let mut ev = StepEvents::default();
        let old = self.state.clone();
        let s = &mut self.state;
        s.command = cmd;
        s.time += dt;
        let (roll, pitch) = track_set_points(cfg, s, cmd, dt);
        let probe = Probe::new(cfg, world);
        probe.turn(s, dt, &mut ev);
        let (applied, swept) = probe.slide(s, dt, &mut ev);
        let (at, placed) = match probe.place(s, s.position + applied, s.yaw, swept) {
            Placement::NoGround => {
                s.position += applied;
                ev.fell = true;
                return ev;
            }
            Placement::Placed(p) => (s.position + applied, p),
            Placement::Refused(c) => {
                probe.note(&mut ev, c);
                probe.retreat(s, applied, old.yaw)
            }
        };
        if let Some(c) = placed.stop {
            probe.note(&mut ev, c);
        }
        if old.ground - placed.ground > cfg.max_drop {
            ev.fell = true;
        }
        s.position = Vec3::new(at.x, at.y, placed.z);
        s.ground = placed.ground;
        s.body_height = s.position.z - s.ground;
        if s.body_height < s.height_setpoint {
            // held down (under a ceiling): the set point does not wind up above the body
            let (lo, hi) = cfg.height_range;
            s.height_setpoint = s.body_height.clamp(lo, hi);
        }
        probe.tilt(s, roll, pitch, &mut ev);
        s.velocity = (s.position - old.position) / dt;
        s.angular_velocity =
            Vec3::new(s.roll - old.roll, s.pitch - old.pitch, s.yaw - old.yaw) / dt;
        ev
    }
}

/// The body heights [`Robot::spawn`] tries: `initial_height`, then every centimetre of
/// `height_range` by its distance from it (lower first on a tie), then the range's ends.
fn spawn_heights(cfg: &RobotConfig) -> Vec<f32> {
    let (lo, hi) = cfg.height_range;
    let h0 = cfg.initial_height;
    let mut heights = vec![h0];
    for k in 1..=((hi - lo) / 0.01).ceil() as usize {
        let d = 0.01 * k as f32;
        heights.extend(
            [h0 - d, h0 + d]
                .into_iter()
                .filter(|h| (lo..=hi).contains(h)),
        );
    }
    heights.extend([lo, hi]);
    heights
}

/// Step phase 1: the set points follow the clamped command with first-order lags and rate
/// limits. Returns the roll and pitch to try (applied by [`Probe::tilt`] if the tilted trunk
/// stays clear).
fn track_set_points(cfg: &RobotConfig, s: &mut RobotState, cmd: Command, dt: f32) -> (f32, f32) {
    let lag = |x: f32, target: f32, tau: f32, max_rate: f32| {
        let step = (target - x) * (dt / tau).min(1.0);
        x + step.clamp(-max_rate * dt, max_rate * dt)
    };
    let v_target = Vec2::new(cmd.vx, cmd.vy);
    let dv = (v_target - s.planar_velocity) * (dt / cfg.velocity_lag).min(1.0);
    s.planar_velocity += dv.clamp_length_max(cfg.max_acceleration * dt);
    s.yaw_rate = lag(s.yaw_rate, cmd.yaw_rate, cfg.velocity_lag, f32::INFINITY);
    s.height_setpoint = lag(
        s.height_setpoint,
        cmd.height,
        cfg.height_lag,
        cfg.max_height_rate,
    );
    let roll = lag(s.roll, cmd.roll, cfg.attitude_lag, cfg.max_tilt_rate);
    let pitch = lag(s.pitch, cmd.pitch, cfg.attitude_lag, cfg.max_tilt_rate);
    (roll, pitch)
}

/// Step phase 4: the ground under a trunk centred at `at` heading `yaw` ([`ground_mean`] from
/// the trunk's bottom down to `leg_reach` below the last ground `last`); `None` is a fall.
fn find_ground(cfg: &RobotConfig, world: &World, at: Vec3, yaw: f32, last: f32) -> Option<f32> {
    let from = at.z - cfg.half_extents().z;
    let reach = (from - last).max(0.0) + cfg.leg_reach;
    ground_mean(cfg, world, Vec3::new(at.x, at.y, from), yaw, reach)
}

/// A cast hit that starts closer than this fraction of its motion began within the skin
/// (parry then reports the contact normal instead of the cast's).
const START_TOI: f32 = 1e-4;

/// A hit at the start of a cast whose normal is within this cosine of perpendicular to the
/// motion only grazes the collider (a ceiling above a horizontal motion): the motion does not
/// go deeper, so the cast ignores that collider and goes on. The validity test after each
/// phase catches what this tolerance could let creep in.
const GRAZE: f32 = 1e-3;

/// A hit within `skin` of travel from the start whose normal is within this cosine of
/// perpendicular to the motion (about 6°) is a surface the box already touches, not one it
/// moves into: parry reports such hits, with a slightly tilted normal, for a trunk pressed
/// under a flat ceiling and moving sideways. They are grazes too.
const SHALLOW: f32 = 0.1;

/// Colliders one cast may ignore as grazed.
const MAX_GRAZED: usize = 4;

/// Halvings when a phase's full motion is refused and the largest acceptable part is sought.
const BISECTIONS: usize = 8;

/// How far (m) below `height_range.0` a ceiling may hold the body before the motion that
/// led there is refused.
const SQUEEZE: f32 = 1e-4;

/// Which box of the robot a contact concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Trunk,
    Legs,
}

/// A box of the robot touching a collider.
#[derive(Debug, Clone, Copy)]
struct Contact {
    part: Part,
    handle: ColliderHandle,
}

/// The first collider a cast stops at: fraction of the motion, the collider's outward normal
/// (world frame), and the contact.
#[derive(Debug, Clone, Copy)]
struct Hit {
    t: f32,
    normal: Vec3,
    contact: Contact,
}

/// Where the robot stands after a horizontal motion: the ground mean, the trunk centre's
/// height, and the contact that stopped the vertical motion short of its target, if any.
#[derive(Debug, Clone, Copy)]
struct Placed {
    ground: f32,
    z: f32,
    stop: Option<Contact>,
}

/// Whether the robot can stand at a horizontal position.
#[derive(Debug, Clone, Copy)]
enum Placement {
    /// Fewer than three ground samples find ground: a fall.
    NoGround,
    /// It does not fit there: the trunk or the leg box would intersect a solid, or a ceiling
    /// would hold the body below the lowest height the legs can hold.
    Refused(Contact),
    /// It stands there.
    Placed(Placed),
}

/// The robot's boxes, the world's queries and the cast options, shared by the phases of one
/// step.
struct Probe<'a, 't> {
    cfg: &'a RobotConfig,
    world: &'a World<'t>,
    trunk: Cuboid,
    /// The trunk shrunk by the validity margin (half the skin) on every side.
    trunk_guard: Cuboid,
    margin: f32,
    /// Grazes the casts have skipped so far (see [`Probe::cast`]).
    grazes: Cell<u32>,
    queries: QueryPipeline<'a>,
    options: ShapeCastOptions,
}

impl<'a, 't> Probe<'a, 't> {
    fn new(cfg: &'a RobotConfig, world: &'a World<'t>) -> Probe<'a, 't> {
        let half = cfg.half_extents();
        let margin = cfg.skin * 0.5;
        Probe {
            cfg,
            world,
            trunk: Cuboid::new(half),
            trunk_guard: Cuboid::new((half - Vec3::splat(margin)).max(Vec3::splat(1e-4))),
            margin,
            grazes: Cell::new(0),
            queries: world.queries(QueryFilter::new()),
            options: ShapeCastOptions {
                max_time_of_impact: 1.0,
                target_distance: cfg.skin,
                stop_at_penetration: false,
                compute_impact_geometry_on_penetration: true,
            },
        }
    }

    /// Records a contact in the step's events.
    fn note(&self, ev: &mut StepEvents, c: Contact) {
        match c.part {
            Part::Trunk => {
                ev.trunk_contact = true;
                if self.world.tag(c.handle) == Tag::Overhang {
                    ev.ceiling_contact = true;
                }
            }
            Part::Legs => ev.legs_blocked = true,
        }
    }

    /// Casts `shape` at `pose` along `motion` against every collider, skipping colliders it
    /// only grazes ([`GRAZE`]); the cast stops `skin` short of what it hits.
    fn cast(&self, pose: &Pose, motion: Vec3, shape: &Cuboid, part: Part) -> Option<Hit> {
        let dir = motion.normalize_or_zero();
        let length = motion.length();
        let mut grazed = [None::<ColliderHandle>; MAX_GRAZED];
        let mut n = 0;
        loop {
            let found = if n == 0 {
                self.queries.cast_shape(pose, motion, shape, self.options)
            } else {
                let skip = |h: ColliderHandle, _: &Collider| !grazed[..n].contains(&Some(h));
                self.world
                    .queries(QueryFilter::new().predicate(&skip))
                    .cast_shape(pose, motion, shape, self.options)
            };
            let (handle, h) = found?;
            let t = h.time_of_impact.clamp(0.0, 1.0);
            let approach = -h.normal1.dot(dir);
            let grazing = (t < START_TOI && approach < GRAZE)
                || (t * length < self.cfg.skin && approach < SHALLOW);
            if n < MAX_GRAZED && grazing {
                grazed[n] = Some(handle);
                self.grazes.set(self.grazes.get() + 1);
                n += 1;
                continue;
            }
            return Some(Hit {
                t,
                normal: h.normal1,
                contact: Contact { part, handle },
            });
        }
    }

    /// The validity test: the first solid the trunk (centre `p`, attitude `yaw`, `roll`,
    /// `pitch`) or the leg box over `ground` intersects by more than the margin (the boxes
    /// shrunk by half the skin intersect it).
    fn blocker(&self, p: Vec3, yaw: f32, roll: f32, pitch: f32, ground: f32) -> Option<Contact> {
        self.trunk_blocker(p, attitude(yaw, roll, pitch))
            .or_else(|| self.legs_blocker(p, yaw, ground))
    }

    fn trunk_blocker(&self, p: Vec3, q: Quat) -> Option<Contact> {
        let pose = Pose::from_parts(p, q);
        self.queries
            .intersect_shape(pose, &self.trunk_guard)
            .next()
            .map(|(handle, _)| Contact {
                part: Part::Trunk,
                handle,
            })
    }

    fn legs_blocker(&self, p: Vec3, yaw: f32, ground: f32) -> Option<Contact> {
        let (pose, shape) = legs(self.cfg, p, yaw, ground)?;
        let half = shape.half_extents - Vec3::splat(self.margin);
        if half.min_element() <= 0.0 {
            return None;
        }
        self.queries
            .intersect_shape(pose, &Cuboid::new(half))
            .next()
            .map(|(handle, _)| Contact {
                part: Part::Legs,
                handle,
            })
    }

    /// Step phase 2: the yaw turns, if the turned trunk and the turned leg box stay clear.
    fn turn(&self, s: &mut RobotState, dt: f32, ev: &mut StepEvents) {
        if s.yaw_rate == 0.0 {
            return;
        }
        let yaw = s.yaw + s.yaw_rate * dt;
        match self.blocker(s.position, yaw, s.roll, s.pitch, s.ground) {
            Some(c) => self.note(ev, c),
            None => s.yaw = yaw,
        }
    }

    /// Step phase 3: the horizontal motion, by shape casts of the trunk and the leg box
    /// against every collider, sliding along what they hit (up to three contacts). Returns
    /// the motion (z = 0), and whether the casts found the whole of it clear (no hit, no
    /// graze skipped); [`Probe::place`] decides whether the robot can stand there.
    fn slide(&self, s: &RobotState, dt: f32, ev: &mut StepEvents) -> (Vec3, bool) {
        let motion = (Quat::from_rotation_z(s.yaw) * s.planar_velocity.extend(0.0)) * dt;
        let legs = legs(self.cfg, s.position, s.yaw, s.ground);
        let trunk_q = s.orientation();
        let mut applied = Vec3::ZERO;
        let mut remaining = motion;
        let grazes = self.grazes.get();
        let mut swept = true;
        for _ in 0..3 {
            if remaining.length_squared() < 1e-12 {
                break;
            }
            let pose = Pose::from_parts(s.position + applied, trunk_q);
            let mut hit = self.cast(&pose, remaining, &self.trunk, Part::Trunk);
            if let Some((mut lp, shape)) = legs {
                lp.translation += applied;
                if let Some(h) = self.cast(&lp, remaining, &shape, Part::Legs) {
                    if hit.is_none_or(|t| h.t < t.t) {
                        hit = Some(h);
                    }
                }
            }
            let Some(h) = hit else {
                applied += remaining;
                break;
            };
            swept = false;
            self.note(ev, h.contact);
            applied += remaining * h.t;
            remaining *= 1.0 - h.t;
            // slide: drop the part of the motion into the contact, keeping it horizontal
            let n = Vec2::new(h.normal.x, h.normal.y);
            let nn = n.length_squared();
            if nn < 1e-12 {
                break;
            }
            let into = remaining.truncate().dot(n);
            if into < 0.0 {
                remaining -= (n * (into / nn)).extend(0.0);
            }
        }
        swept &= self.grazes.get() == grazes;
        (Vec3::new(applied.x, applied.y, 0.0), swept)
    }

    /// Step phases 4 and 5a: whether the robot, moved horizontally to `at` (z: the trunk's
    /// current height) with heading `yaw`, can stand there, and where. The ground is the new
    /// ground mean; the robot there must pass the validity test at its current height; then
    /// the trunk moves vertically towards ground + set point (rising it is cast upwards and
    /// stops under a ceiling; lowering the trunk and the leg box's bottom are cast downwards
    /// and stop on what is under them), and must pass the validity test again; and a ceiling
    /// must not hold the body below `height_range.0`. `swept`: the casts found the way from
    /// the state's position to `at` clear (same heading and attitude); then the first validity
    /// test is needed only if the new ground lowers the leg box's bottom.
    fn place(&self, s: &RobotState, at: Vec3, yaw: f32, swept: bool) -> Placement {
        let cfg = self.cfg;
        let Some(ground) = find_ground(cfg, self.world, at, yaw, s.ground) else {
            return Placement::NoGround;
        };
        let bottom = |z: f32, ground: f32| ground + cfg.step_clearance(z - ground);
        let known_clear =
            swept && yaw == s.yaw && bottom(at.z, ground) >= bottom(s.position.z, s.ground);
        if !known_clear {
            if let Some(c) = self.blocker(at, yaw, s.roll, s.pitch, ground) {
                return Placement::Refused(c);
            }
        }
        let target = ground + s.height_setpoint;
        let (z, stop) = self.move_vertically(at, yaw, s.roll, s.pitch, ground, target);
        if let Some(c) = stop {
            if z < ground + cfg.height_range.0 - SQUEEZE {
                return Placement::Refused(c);
            }
        }
        Placement::Placed(Placed { ground, z, stop })
    }

    /// The vertical motion from `at` (which passes the validity test) towards `target`:
    /// the trunk's height and the contact that stopped it short, if any (a leg box resting
    /// on what is under it stops the lowering silently).
    fn move_vertically(
        &self,
        at: Vec3,
        yaw: f32,
        roll: f32,
        pitch: f32,
        ground: f32,
        target: f32,
    ) -> (f32, Option<Contact>) {
        let cfg = self.cfg;
        let z0 = at.z;
        let dz = target - z0;
        if dz == 0.0 {
            return (z0, None);
        }
        let q = attitude(yaw, roll, pitch);
        let mut t = 1.0;
        let mut stop = None;
        if let Some(h) = self.cast(
            &Pose::from_parts(at, q),
            Vec3::Z * dz,
            &self.trunk,
            Part::Trunk,
        ) {
            t = h.t;
            stop = Some(h.contact);
        }
        if dz < 0.0 {
            // the leg box's bottom comes down with the step clearance
            if let Some((pose, shape)) = legs(cfg, at, yaw, ground) {
                let b0 = ground + cfg.step_clearance(z0 - ground);
                let b1 = ground + cfg.step_clearance(target - ground);
                if b1 < b0 {
                    if let Some(h) = self.cast(&pose, Vec3::Z * (b1 - b0), &shape, Part::Legs) {
                        let bottom = b0 + (b1 - b0) * h.t;
                        let z_legs = ground + cfg.height_for_step(bottom - ground);
                        let tl = ((z_legs - z0) / dz).clamp(0.0, 1.0);
                        if tl < t {
                            t = tl;
                            stop = None;
                        }
                    }
                }
            }
        }
        let mut z = if t >= 1.0 { target } else { z0 + dz * t };
        let at_z = |z: f32| Vec3::new(at.x, at.y, z);
        if let Some(c) = self.blocker(at_z(z), yaw, roll, pitch, ground) {
            // the casts' tolerance let something in: the largest part that passes
            stop = Some(c);
            let (mut lo, mut hi) = (0.0, t);
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                if self
                    .blocker(at_z(z0 + dz * mid), yaw, roll, pitch, ground)
                    .is_some()
                {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            z = z0 + dz * lo;
        }
        (z, stop)
    }

    /// When the robot cannot stand where the step's horizontal motion `applied` took it: the
    /// largest part of the motion at which it can; else no motion; else not even the step's
    /// turn (the heading goes back to `old_yaw`); else it stays exactly where it was.
    fn retreat(&self, s: &mut RobotState, applied: Vec3, old_yaw: f32) -> (Vec3, Placed) {
        if applied != Vec3::ZERO {
            let (mut lo, mut hi) = (0.0, 1.0);
            let mut best = None;
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                let at = s.position + applied * mid;
                match self.place(s, at, s.yaw, false) {
                    Placement::Placed(p) => {
                        best = Some((at, p));
                        lo = mid;
                    }
                    _ => hi = mid,
                }
            }
            if let Some(found) = best {
                return found;
            }
            if let Placement::Placed(p) = self.place(s, s.position, s.yaw, false) {
                return (s.position, p);
            }
        }
        if s.yaw != old_yaw {
            s.yaw = old_yaw;
            if let Placement::Placed(p) = self.place(s, s.position, s.yaw, false) {
                return (s.position, p);
            }
        }
        let stay = Placed {
            ground: s.ground,
            z: s.position.z,
            stop: None,
        };
        (s.position, stay)
    }

    /// Step phase 5b: roll and pitch change only if the tilted trunk passes the validity
    /// test.
    fn tilt(&self, s: &mut RobotState, roll: f32, pitch: f32, ev: &mut StepEvents) {
        if (roll, pitch) == (s.roll, s.pitch) {
            return;
        }
        match self.trunk_blocker(s.position, attitude(s.yaw, roll, pitch)) {
            Some(c) => self.note(ev, c),
            None => {
                s.roll = roll;
                s.pitch = pitch;
            }
        }
    }
}

/// Mean of the five ground samples under a robot at `p` (rays from `p.z` down `reach`
/// metres); `None` if fewer than three find ground.
fn ground_mean(cfg: &RobotConfig, world: &World, p: Vec3, yaw: f32, reach: f32) -> Option<f32> {
    let rot = Quat::from_rotation_z(yaw);
    let mut sum = 0.0;
    let mut n = 0;
    for o in cfg.ground_sample_offsets() {
        if let Some(z) = world.ground_below(p + rot * o.extend(0.0), reach) {
            sum += z;
            n += 1;
        }
    }
    (n >= 3).then(|| sum / n as f32)
}

/// The leg box under a trunk centred at `p` over ground `ground`: pose and shape, or `None`
/// when the legs are no longer than the step clearance. It has the trunk's footprint (yaw
/// only) and reaches from `ground + step_clearance(p.z - ground)` up to the trunk's bottom.
fn legs(cfg: &RobotConfig, p: Vec3, yaw: f32, ground: f32) -> Option<(Pose, Cuboid)> {
    let half = cfg.half_extents();
    let bottom = ground + cfg.step_clearance(p.z - ground);
    let hz = (p.z - half.z - bottom) * 0.5;
    (hz > 1e-3).then(|| {
        (
            Pose::from_parts(p.truncate().extend(bottom + hz), Quat::from_rotation_z(yaw)),
            Cuboid::new(Vec3::new(half.x, half.y, hz)),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::courses::{self, CourseKind, CourseParams, CourseSpec};
    use crate::{Terrain, TileLibrary};

    /// A course's terrain, start, and the x of its feature's near face (the obstacle's if
    /// it has one).
    fn course(kind: CourseKind, value: f64) -> (Terrain, Vec2, f32) {
        let c = courses::build(
            &TileLibrary::default(),
            &CourseParams::default(),
            &CourseSpec::flat(kind, value),
        )
        .unwrap();
        let [near, _] = c.feature.obstacle.or(c.feature.overhang).unwrap();
        (c.terrain, c.start.truncate(), near.x)
    }

    fn walk(
        world: &World,
        cfg: &RobotConfig,
        start: Vec2,
        cmd: Command,
        secs: f32,
    ) -> Robot<'static> {
        let cfg: &'static RobotConfig = Box::leak(Box::new(cfg.clone()));
        let mut r = Robot::spawn(cfg, world, start, 0.0).unwrap();
        for _ in 0..(secs * 50.0) as usize {
            r.step(world, cmd, 0.02);
        }
        r
    }

    #[test]
    fn the_default_config_is_valid_and_round_trips() {
        let cfg = RobotConfig::default();
        cfg.validate().unwrap();
        assert_eq!(
            RobotConfig::from_ron(DEFAULT_RON, "robot.ron").unwrap(),
            cfg
        );
        let partial = RobotConfig::from_ron("(walk_speed: 0.6)", "r.ron").unwrap();
        assert_eq!(partial.walk_speed, 0.6);
        assert_eq!(partial.trunk, cfg.trunk);
        let text = ron::to_string(&cfg).unwrap();
        assert_eq!(RobotConfig::from_ron(&text, "r.ron").unwrap(), cfg);
        let e = RobotConfig::from_ron("(trunk: (0.8, 0.4))", "r.ron").unwrap_err();
        assert!(RobotConfig::from_ron("(speed: 1.0)", "r.ron").is_err());
        assert!(e.to_string().contains("r.ron:1"), "{e}");
        let bad = RobotConfig {
            low_height: 0.9,
            ..cfg
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("low_height") && e.contains("0.9"), "{e}");
    }

    #[test]
    fn commands_are_clamped_to_the_limits() {
        let cfg = RobotConfig::default();
        let c = Command::from_array([5.0, -5.0, f32::NAN, 1.0, -1.0, 2.0]).clamped(&cfg);
        assert_eq!(c.to_array(), [1.0, -0.5, 0.0, 0.4, -0.4, 0.6]);
        let c = Command::from_array([0.0; 6]).clamped(&cfg);
        assert_eq!(c.height, 0.25);
    }

    #[test]
    fn on_flat_ground_it_tracks_speed_height_and_yaw_with_lag() {
        let (terrain, start, _) = course(CourseKind::Obstacle, 0.05);
        let world = World::new(&terrain).unwrap();
        let cfg = RobotConfig::default();
        let cmd = Command {
            vx: 0.5,
            height: 0.40,
            ..Command::default()
        };
        let r = walk(&world, &cfg, start, cmd, 2.0);
        let s = &r.state;
        // 0.5 m/s for 2 s, less what the lag and the acceleration limit cost (about 0.1 m)
        let dx = s.position.x - start.x;
        assert!((0.85..0.95).contains(&dx), "{dx}");
        assert!((s.velocity.x - 0.5).abs() < 1e-3, "{:?}", s.velocity);
        assert!((s.body_height - 0.40).abs() < 2e-3, "{}", s.body_height);
        assert!(s.ground.abs() < 1e-6, "{}", s.ground);
        assert_eq!(s.position.y, start.y);
        // height changes no faster than max_height_rate
        let mut r = Robot::spawn(&cfg, &world, start, 0.0).unwrap();
        let mut t = 0.0;
        while r.state.body_height > 0.33 {
            r.step(
                &world,
                Command {
                    height: 0.32,
                    ..cmd
                },
                0.02,
            );
            t += 0.02;
        }
        assert!(t >= (0.52 - 0.33) / cfg.max_height_rate - 0.02, "{t}");
        // turning
        let turn = Command {
            yaw_rate: 0.5,
            height: 0.52,
            ..Command::default()
        };
        let r = walk(&world, &cfg, start, turn, 2.0);
        assert!((r.state.yaw - 0.5 * 2.0).abs() < 0.1, "{}", r.state.yaw);
    }

    #[test]
    fn it_steps_onto_what_its_legs_clear_and_is_stopped_by_what_they_do_not() {
        let cfg = RobotConfig::default();
        let high = Command {
            vx: 0.8,
            height: cfg.high_height,
            ..Command::default()
        };
        // the 3 m long combined obstacle (0.25 m) with a high overhang: climbs on top
        let (terrain, start, face) = course(CourseKind::Combined, 0.8);
        let world = World::new(&terrain).unwrap();
        let r = walk(&world, &cfg, start, high, 3.0);
        assert!((r.state.ground - 0.25).abs() < 1e-4, "{}", r.state.ground);
        assert!((r.state.position.z - 0.25 - cfg.high_height).abs() < 2e-3);
        // crouched, the same obstacle stops the legs at its face
        let low = Command {
            height: cfg.low_height,
            ..high
        };
        let mut r = Robot::spawn(&cfg, &world, start, 0.0).unwrap();
        let mut blocked = false;
        for _ in 0..150 {
            blocked |= r.step(&world, low, 0.02).legs_blocked;
        }
        assert!(blocked);
        let front = r.state.position.x + cfg.half_extents().x;
        assert!((front - face).abs() < 0.01, "{front}");
        assert!(r.state.ground.abs() < 1e-6);
    }

    #[test]
    fn overhangs_stop_the_trunk_and_hold_it_down() {
        let cfg = RobotConfig::default();
        let (terrain, start, face) = course(CourseKind::Overhanging, 0.5);
        let world = World::new(&terrain).unwrap();
        let high = Command {
            vx: 0.8,
            height: cfg.high_height,
            ..Command::default()
        };
        let mut r = Robot::spawn(&cfg, &world, start, 0.0).unwrap();
        let mut contact = false;
        for _ in 0..250 {
            contact |= r.step(&world, high, 0.02).trunk_contact;
        }
        assert!(contact);
        let front = r.state.position.x + cfg.half_extents().x;
        assert!((front - face).abs() < 0.01, "{front}");
        // crouched it passes under; asking to stand up there presses the trunk to the ceiling
        let low = Command {
            height: cfg.low_height,
            ..high
        };
        let mut r = Robot::spawn(&cfg, &world, start, 0.0).unwrap();
        while r.state.position.x < face + 0.5 {
            r.step(&world, low, 0.02);
        }
        let mut contact = false;
        for _ in 0..25 {
            let stand = Command {
                vx: 0.0,
                height: cfg.high_height,
                ..high
            };
            contact |= r.step(&world, stand, 0.02).trunk_contact;
        }
        assert!(contact);
        let top = r.state.position.z + cfg.half_extents().z;
        assert!((top - 0.5).abs() < 0.01 && top <= 0.5, "{top}");
    }
}
