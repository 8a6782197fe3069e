//! Which courses the robot model can physically pass, and the privileged path search that
//! decides it where no closed rule does (and that the teacher follows).
//!
//! [`feasible`] states, from the robot model's numbers ([`RobotConfig`]: trunk size, body
//! height range, step clearance `step_gain · (h − step_zero_height)`, largest roll and pitch,
//! `skin`), whether a course can be passed by a controller that keeps the margins of the
//! search below (so that "feasible" is what the privileged teacher can be required to pass,
//! not a limit reached only by a perfect one). With `hx, hy, hz` the trunk's half extents,
//! `[h_min, h_max]` the body heights, `s(h)` the step clearance, `m = max(skin,`
//! [`HEAD_MARGIN`]`)` the head margin and `d =` [`ACROSS`] the search's lattice step:
//!
//! - **Obstacle** of height `v`: feasible iff `v <= s(h_max)` (the legs step over it at the
//!   highest body height; nothing hangs above).
//! - **Overhanging** of clearance `v`: feasible iff `v >= h_min + hz + m`: the slab is
//!   longer than the trunk, so the whole trunk top must pass under it, and tilting only
//!   raises one end.
//! - **Combined** of clearance `v` over an obstacle of height `o`: feasible iff
//!   `o <= s(h_max)` and `v >= h_min + hz + m` (climb standing, crouch on its top).
//! - **TiltedPitch** (clearance `v` at the low edge): the low edge sweeps over the whole
//!   trunk, so as Overhanging: `v >= h_min + hz + m`.
//! - **TiltedRoll** (angle `a`, clearance `v` at the low edge `y_e`, corridor up to `y_w`):
//!   the best pose is near the high wall rolled with the plate (roll `r = min(a, max roll)`).
//!   With the search's margins the trunk counts one lattice step wider all round
//!   (`w = hy + d`) and that ring keeps one more step off the wall (centre
//!   `y_c = y_w − hy − 2d`); the ceiling is taken half a step lower (`d/2 · tan a`, the
//!   lowest over a sample's cell). Feasible iff for `u = ±w`
//!   `v + (y_c + u − y_e)·tan a − (hz + u·sin r)/cos r − m − d/2·tan a >= h_min`.
//! - **NarrowOpening** of width `w` and height `h`: feasible iff `w >= 2·hy + 3d` (the
//!   trunk, one lattice step wider on each side, passes heading straight through whatever the
//!   lattice's alignment; the walls are taller than any step) and, with a lintel,
//!   `h >= h_min + hz + m`.
//! - **Procedural**: no closed rule; [`plan`] searches for a path (below). When it finds
//!   one the course is feasible (`Some(true)`); when it does not, the answer is `None`
//!   (unknown): the search is conservative, so not finding a path proves nothing.
//!
//! [`plan`] is a search over trunk poses heading along start → goal, on a lattice of
//! [`ALONG`] × [`ACROSS`] metres aligned with that way. From exact floor and ceiling samples
//! ([`crate::index::SolidIndex`]; near overhangs a sample's ceiling is the lowest over its
//! whole cell, so that an edge between samples is not missed) it gives every trunk position
//! the interval of body heights that fit: above the step the legs must clear (the highest
//! floor under the footprint, one sample wider all round, over the five-sample ground mean,
//! plus [`STEP_MARGIN`]) and the trunk's bottom over the floor, below the ceiling under the
//! trunk top (one sample wider all round, minus [`HEAD_MARGIN`]). The trunk is level unless
//! a tilt makes more room: where a ceiling keeps it below the normal height, the tilt of the
//! plane fitted to the ceiling over it (rounded to 0.05 rad, within the model's limits) is
//! taken if it adds [`TILT_GAIN`]; where less than [`TILT_SLACK`] of room is left, every roll
//! and pitch in steps of 0.05 rad is tried and the roomiest taken. Within
//! [`START_LENIENCY`] of the start the footprint may reach past the terrain's edge (the robot
//! was placed there). Neighbouring positions connect when both have room and their intervals
//! overlap; Dijkstra (preferring roomy positions) finds the shortest path to within
//! [`GOAL_REACH`] of the goal, or else to the reachable position farthest along the way.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use glam::Vec2;

use super::robot::RobotConfig;
use super::world::World;
use crate::courses::{Course, CourseKind};
use crate::index::SolidIndex;
use crate::solid::Solid;

/// Spacing of the search lattice along the way (start → goal), m.
pub const ALONG: f32 = 0.05;
/// Spacing of the search lattice across the way, m.
pub const ACROSS: f32 = 0.025;
/// Extra step clearance the search keeps over what rises under the legs, m.
pub const STEP_MARGIN: f32 = 0.01;
/// Gap the search keeps between the trunk top and a ceiling, m.
pub const HEAD_MARGIN: f32 = 0.01;
/// Room (m of body height) below which the search tries a tilted trunk.
pub const TILT_SLACK: f32 = 0.03;
/// The search ends within this distance of the goal, m.
pub const GOAL_REACH: f32 = 0.3;
/// Room (m of body height) a tilt along a sloped ceiling must add to be taken.
pub const TILT_GAIN: f32 = 0.01;
/// Within this distance of the start, trunk positions whose footprint reaches past the
/// terrain's edge are allowed (the robot was placed there), m.
pub const START_LENIENCY: f32 = 0.6;
/// Points per side of the grid over a sample's cell whose lowest ceiling the sample takes
/// (near overhangs).
const SUB: usize = 5;
/// Widest band across the way the search covers (centred on the start → goal line), m.
pub const MAX_BAND: f32 = 12.0;

/// Whether a course can be passed, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    /// `Some(true)` feasible, `Some(false)` not, `None` unknown.
    pub feasible: Option<bool>,
    /// The rule and the numbers that decided it.
    pub reason: String,
}

impl Feasibility {
    fn rule(ok: bool, reason: String) -> Feasibility {
        Feasibility {
            feasible: Some(ok),
            reason,
        }
    }
}

/// Whether the robot model can pass `course` (the rules of the module docs).
pub fn feasible(course: &Course, robot: &RobotConfig) -> Feasibility {
    let r = robot;
    let half = r.half_extents();
    let (h_min, h_max) = r.height_range;
    let lowest_top = h_min + half.z + r.skin.max(HEAD_MARGIN);
    let step = r.step_clearance(h_max);
    let spec = course.spec;
    let v = spec.value as f32;
    let under = |what: &str, c: f32| {
        Feasibility::rule(
            c >= lowest_top - 1e-6,
            format!(
                "{what} {c} m vs. the lowest trunk top {lowest_top} m (h_min {h_min} + half \
                 height {} + head margin {})",
                half.z,
                r.skin.max(HEAD_MARGIN)
            ),
        )
    };
    match spec.kind {
        CourseKind::Obstacle => Feasibility::rule(
            v <= step + 1e-6,
            format!("obstacle {v} m vs. the largest step clearance {step} m"),
        ),
        CourseKind::Overhanging | CourseKind::TiltedPitch => under("clearance", v),
        CourseKind::Combined => {
            let o = course.feature.reference_height;
            let mut f = under("clearance above the obstacle", v);
            if o > step + 1e-6 {
                f.feasible = Some(false);
            }
            f.reason += &format!("; obstacle {o} m vs. the largest step clearance {step} m");
            f
        }
        CourseKind::TiltedRoll => {
            let p = course
                .terrain
                .overhangs()
                .last()
                .map(|o| (o.rpy.x, o.size.z, o.center.y, o.size.y));
            let Some((a, t, yc_plate, w)) = p else {
                return Feasibility {
                    feasible: None,
                    reason: "no plate".into(),
                };
            };
            let (sin, cos) = a.sin_cos();
            // the plate's low bottom edge and the high wall
            let y_edge = yc_plate - w / 2.0 * cos + t / 2.0 * sin;
            let y_wall = course
                .feature
                .overhang
                .map_or(y_edge, |[_, max]| max.y.max(y_edge));
            // with the search's margins: the trunk one lattice step wider all round and its
            // ring one more step off the wall, the ceiling half a step lower (the lowest over
            // a sample's cell), the head margin kept
            let y_c = y_wall - half.y - 2.0 * ACROSS;
            let roll = a.min(r.max_tilt.0);
            let (rs, rc) = roll.sin_cos();
            let margin = r.skin.max(HEAD_MARGIN) + ACROSS / 2.0 * a.tan();
            let w = half.y + ACROSS;
            let best = [-w, w]
                .map(|u| v + (y_c + u - y_edge) * a.tan() - (half.z + u * rs) / rc - margin)
                .into_iter()
                .fold(f32::INFINITY, f32::min);
            Feasibility::rule(
                best >= h_min - 1e-6,
                format!(
                    "rolled {roll} rad against the high wall the trunk centre fits {best:.4} m \
                     high vs. h_min {h_min} m"
                ),
            )
        }
        CourseKind::NarrowOpening => {
            let need = 2.0 * half.y + 3.0 * ACROSS;
            let wide = v >= need - 1e-6;
            let mut reason =
                format!("opening {v} m wide vs. trunk width + 3 lattice steps {need} m");
            let mut ok = wide;
            if let Some(h) = course.feature.clearance {
                ok &= h >= lowest_top - 1e-6;
                reason += &format!("; opening {h} m high vs. the lowest trunk top {lowest_top} m");
            }
            Feasibility::rule(ok, reason)
        }
        CourseKind::Procedural => match World::new(&course.terrain) {
            Ok(world) => {
                let (start, goal) = (course.start.truncate(), course.goal.truncate());
                let p = plan_cached(&world, r, start, goal, shared_cache());
                if p.reaches_goal {
                    Feasibility::rule(
                        true,
                        format!(
                            "the search found a path of {:.1} m from start to goal",
                            p.length()
                        ),
                    )
                } else {
                    Feasibility {
                        feasible: None,
                        reason: "the (conservative) search found no path: unknown".into(),
                    }
                }
            }
            Err(e) => Feasibility {
                feasible: None,
                reason: format!("no world: {e}"),
            },
        },
    }
}

/// One trunk position of a [`Plan`]: where, and the body heights and tilt that fit there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Trunk centre (x, y), world frame.
    pub at: Vec2,
    /// Lowest body height that fits.
    pub lo: f32,
    /// Highest body height that fits.
    pub hi: f32,
    /// Roll of the trunk there, rad.
    pub roll: f32,
    /// Pitch of the trunk there, rad.
    pub pitch: f32,
}

/// A path of trunk positions from the start, heading `yaw` all the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Heading of the trunk along the whole path (start → goal), rad.
    pub yaw: f32,
    /// The positions, from the start.
    pub path: Vec<Waypoint>,
    /// Whether the path ends within [`GOAL_REACH`] of the goal (else it ends where the way
    /// ahead is blocked).
    pub reaches_goal: bool,
}

impl Plan {
    /// Length of the path, m.
    pub fn length(&self) -> f32 {
        self.path
            .windows(2)
            .map(|w| w[0].at.distance(w[1].at))
            .sum()
    }
}

/// Floor and ceiling samples on a lattice aligned with the way.
struct Lattice<'a> {
    origin: Vec2,
    axis: Vec2,
    side: Vec2,
    nu: usize,
    nv: usize,
    floor: &'a [f32],
    ceil: &'a [f32],
    robot: &'a RobotConfig,
    /// where the search starts
    start: Vec2,
    /// footprint half size in samples (along, across)
    ku: isize,
    kv: isize,
    /// tilt candidates (roll, pitch), level first
    tilts: Vec<(f32, f32)>,
}

/// Per lattice position: (lo, hi, roll, pitch).
type Fit = (f32, f32, f32, f32);

impl Lattice<'_> {
    fn point(&self, i: usize, j: usize) -> Vec2 {
        self.origin + self.axis * (i as f32 * ALONG) + self.side * (j as f32 * ACROSS)
    }

    fn at(&self, i: isize, j: isize) -> Option<(f32, f32)> {
        if i < 0 || j < 0 || i as usize >= self.nu || j as usize >= self.nv {
            return None;
        }
        let k = j as usize * self.nu + i as usize;
        Some((self.floor[k], self.ceil[k]))
    }

    /// Whether the footprint at `(i, j)` may reach past the terrain's edge (near the start).
    fn lenient(&self, i: usize, j: usize) -> bool {
        self.point(i, j).distance(self.start) < START_LENIENCY
    }

    /// Whether the fit at `(i, j)` is the same with and without start leniency: every sample
    /// of its footprint (one sample wider all round) inside the lattice is on the ground.
    fn universal(&self, i: usize, j: usize) -> bool {
        let (i, j) = (i as isize, j as isize);
        let (ku, kv) = (self.ku, self.kv);
        (-kv - 1..=kv + 1).all(|dj| {
            (-ku - 1..=ku + 1).all(|di| self.at(i + di, j + dj).is_none_or(|(f, _)| f.is_finite()))
        })
    }

    /// Whether a fit made without start leniency holds for this start at `(i, j)`.
    fn strict_holds(&self, i: usize, j: usize) -> bool {
        !self.lenient(i, j) || self.universal(i, j)
    }

    /// The body heights and tilt that fit with the trunk centred at `(i, j)`; `None` where
    /// the footprint leaves the lattice or ground.
    fn fit(&self, i: usize, j: usize) -> Option<Fit> {
        let (i, j) = (i as isize, j as isize);
        let (ku, kv) = (self.ku, self.kv);
        let r = self.robot;
        // near the start the footprint may reach past the terrain's edge (the robot stands
        // there): samples off the ground are then skipped
        let lenient = self.lenient(i as usize, j as usize);
        let (mut sum, mut n) = (0.0, 0);
        for (di, dj) in [(0, 0), (ku, kv), (ku, -kv), (-ku, kv), (-ku, -kv)] {
            let (f, _) = self.at(i + di, j + dj)?;
            if f.is_finite() {
                sum += f;
                n += 1;
            } else if !lenient || (di, dj) == (0, 0) {
                return None;
            }
        }
        let ground = sum / n as f32;
        let mut top = f32::NEG_INFINITY;
        for dj in -kv - 1..=kv + 1 {
            for di in -ku - 1..=ku + 1 {
                let (f, _) = self.at(i + di, j + dj)?;
                if f.is_finite() {
                    top = top.max(f);
                } else if !lenient {
                    return None;
                }
            }
        }
        let (h_min, h_max) = r.height_range;
        let legs = r.height_for_step(top - ground + STEP_MARGIN);
        let half = r.half_extents();
        let eval = |roll: f32, pitch: f32| -> (f32, f32) {
            let (sr, cr) = roll.sin_cos();
            let (sp, cp) = pitch.sin_cos();
            let n = cr * cp;
            let (mut room, mut under) = (f32::INFINITY, f32::NEG_INFINITY);
            for dj in -kv - 1..=kv + 1 {
                for di in -ku - 1..=ku + 1 {
                    let Some((f, c)) = self.at(i + di, j + dj) else {
                        continue;
                    };
                    let (x, y) = (di as f32 * ALONG, dj as f32 * ACROSS);
                    let slope = -x * cr * sp + y * sr;
                    room = room.min(c - (half.z + slope) / n);
                    if di.abs() <= ku && dj.abs() <= kv {
                        under = under.max(f - (-half.z + slope) / n);
                    }
                }
            }
            let lo = h_min.max(legs).max(under + r.skin + 0.005 - ground);
            let hi = h_max.min(room - HEAD_MARGIN - ground);
            (lo, hi)
        };
        let (lo, hi) = eval(0.0, 0.0);
        let mut best = (lo, hi, 0.0, 0.0);
        // under a sloped ceiling that limits the height: the trunk tilted with it
        if hi < r.high_height {
            if let Some((roll, pitch)) = self.ceiling_tilt(i, j) {
                let (l, h) = eval(roll, pitch);
                if h - l > best.1 - best.0 + TILT_GAIN {
                    best = (l, h, roll, pitch);
                }
            }
        }
        if best.1 - best.0 < TILT_SLACK {
            for &(roll, pitch) in &self.tilts[1..] {
                let (l, h) = eval(roll, pitch);
                if h - l > best.1 - best.0 + 1e-4 {
                    best = (l, h, roll, pitch);
                }
            }
        }
        Some(best)
    }

    /// The roll and pitch (multiples of 0.05 rad within the model's limits) of the plane
    /// fitted to the finite ceiling samples over the trunk at `(i, j)`, if it is tilted.
    fn ceiling_tilt(&self, i: isize, j: isize) -> Option<(f32, f32)> {
        let (ku, kv) = (self.ku, self.kv);
        let (mut n, mut sx, mut sy, mut sc) = (0.0f32, 0.0, 0.0, 0.0);
        let (mut sxx, mut syy, mut sxc, mut syc) = (0.0f32, 0.0, 0.0, 0.0);
        for dj in -kv..=kv {
            for di in -ku..=ku {
                let Some((_, c)) = self.at(i + di, j + dj) else {
                    continue;
                };
                if !c.is_finite() {
                    continue;
                }
                let (x, y) = (di as f32 * ALONG, dj as f32 * ACROSS);
                n += 1.0;
                (sx, sy, sc) = (sx + x, sy + y, sc + c);
                (sxx, syy, sxc, syc) = (sxx + x * x, syy + y * y, sxc + x * c, syc + y * c);
            }
        }
        if n < 9.0 {
            return None;
        }
        let slope = |s: f32, ss: f32, sxc: f32| {
            let var = ss - s * s / n;
            if var > 1e-6 {
                (sxc - s * sc / n) / var
            } else {
                0.0
            }
        };
        let (gx, gy) = (slope(sx, sxx, sxc), slope(sy, syy, syc));
        let (mr, mp) = self.robot.max_tilt;
        let q = |a: f32, m: f32| ((a / 0.05).round() * 0.05).clamp(-m, m);
        // roll (right side down) lifts +y; pitch (nose down) lowers +x
        let (roll, pitch) = (q(gy.atan(), mr), q(-gx.atan(), mp));
        ((roll, pitch) != (0.0, 0.0)).then_some((roll, pitch))
    }
}

/// Searches a path for the trunk from `start` to `goal` (module docs), heading along
/// start → goal. Deterministic; on a 10 × 6 m course it costs about 0.1 s (mean 84 ms, worst
/// 182 ms over the 73 default courses, one core, release build), most of it the body heights
/// and tilts that fit at each lattice position and the lattice's floor and ceiling samples:
/// [`plan_cached`] shares both between plans on the same lattice.
pub fn plan(world: &World, robot: &RobotConfig, start: Vec2, goal: Vec2) -> Plan {
    let frame = Frame::new(world, robot, start, goal);
    let (floor, ceil) = samples(world.index(), &frame.key);
    frame.search(robot, &floor, &ceil, None, start, goal)
}

/// [`plan`], sharing its work through `cache` with the other plans on the same lattice of
/// the same geometry (the trials of one course: their start offsets are across the way, so
/// the lattice is the same unless the band clamps): the floor and ceiling samples, and the
/// body heights and tilt that fit at each lattice position farther than
/// [`START_LENIENCY`] from the start (nearer, the fit depends on the start and is made
/// afresh). The plan is identical to [`plan`]'s: what is shared is reused only for a
/// bit-identical lattice (origin, axes, size) on equal solids and tile grid, with a robot
/// model equal in everything but the lags and speed limits (which the search does not read).
pub fn plan_cached(
    world: &World,
    robot: &RobotConfig,
    start: Vec2,
    goal: Vec2,
    cache: &PlanCache,
) -> Plan {
    let frame = Frame::new(world, robot, start, goal);
    let s = cache.get_or_make(world, robot, &frame.key);
    frame.search(robot, &s.floor, &s.ceil, Some(&s.fits), start, goal)
}

/// The lattice a plan samples: origin, axes and size (compared bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
struct LatticeKey {
    origin: Vec2,
    axis: Vec2,
    side: Vec2,
    nu: usize,
    nv: usize,
}

/// The robot model as far as the search reads it: lags and speed limits (what the trials
/// jitter) set to 0.
fn searched(robot: &RobotConfig) -> RobotConfig {
    RobotConfig {
        velocity_lag: 0.0,
        attitude_lag: 0.0,
        height_lag: 0.0,
        max_speed: (0.0, 0.0),
        max_yaw_rate: 0.0,
        max_acceleration: 0.0,
        walk_speed: 0.0,
        ..robot.clone()
    }
}

/// One lattice's shared work, with what it was made from.
#[derive(Debug)]
struct Shared {
    key: LatticeKey,
    /// the world's tile grid (width, height, tile size) and solids
    grid: (usize, usize, f32),
    solids: Vec<Solid>,
    robot: RobotConfig,
    floor: Vec<f32>,
    ceil: Vec<f32>,
    /// the fit at each position as made without start leniency, where a plan made it
    fits: Mutex<Vec<Option<Option<Fit>>>>,
}

/// What plans on the same lattice share ([`plan_cached`]): the floor and ceiling samples
/// and the fits of the most recently used `capacity` lattices. Reused only on a world with
/// equal solids and tile grid, a bit-identical lattice and an equal searched robot model,
/// so plans do not depend on what the cache holds, on the order of the plans or on the
/// threads that share it (`Sync`: locks guard the lists; samples and fits are made outside
/// them, and a fit is a pure function of what the key compares).
#[derive(Debug)]
pub struct PlanCache {
    capacity: usize,
    entries: Mutex<Vec<Arc<Shared>>>,
    hits: AtomicUsize,
    misses: AtomicUsize,
}

impl PlanCache {
    /// An empty cache of at most `capacity` lattices (at least 1; a 10 × 6 m course's
    /// lattice takes about 1.6 MB).
    pub fn new(capacity: usize) -> PlanCache {
        PlanCache {
            capacity: capacity.max(1),
            entries: Mutex::new(Vec::new()),
            hits: AtomicUsize::new(0),
            misses: AtomicUsize::new(0),
        }
    }

    /// Plans that found their lattice in the cache, and plans that made it, so far.
    pub fn stats(&self) -> (usize, usize) {
        (
            self.hits.load(Ordering::Relaxed),
            self.misses.load(Ordering::Relaxed),
        )
    }

    fn get_or_make(&self, world: &World, robot: &RobotConfig, key: &LatticeKey) -> Arc<Shared> {
        let terrain = world.terrain();
        let g = &terrain.grid;
        let grid = (g.width, g.height, g.tile_size);
        let robot = searched(robot);
        let same = |s: &Shared| {
            s.key == *key && s.grid == grid && s.robot == robot && s.solids == terrain.solids()
        };
        {
            let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(k) = entries.iter().position(|s| same(s)) {
                // most recently used last
                let s = entries.remove(k);
                entries.push(s.clone());
                self.hits.fetch_add(1, Ordering::Relaxed);
                return s;
            }
        }
        self.misses.fetch_add(1, Ordering::Relaxed);
        let (floor, ceil) = samples(world.index(), key);
        let s = Arc::new(Shared {
            key: *key,
            grid,
            solids: terrain.solids().to_vec(),
            robot: robot.clone(),
            fits: Mutex::new(vec![None; floor.len()]),
            floor,
            ceil,
        });
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        // another thread may have made the same lattice meanwhile: use the first
        if let Some(first) = entries.iter().find(|e| same(e)) {
            return first.clone();
        }
        entries.push(s.clone());
        if entries.len() > self.capacity {
            let extra = entries.len() - self.capacity;
            entries.drain(..extra);
        }
        s
    }
}

/// The process-wide [`PlanCache`] that the teacher ([`crate::eval::policy::builtin`]) and
/// [`feasible`] plan with: two lattices per available core, at least 8 and at most 32, so
/// that the courses a table runs at the same time (each on all its trials) keep theirs.
pub fn shared_cache() -> &'static PlanCache {
    static CACHE: OnceLock<PlanCache> = OnceLock::new();
    CACHE.get_or_init(|| {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        PlanCache::new((2 * cores).clamp(8, 32))
    })
}

/// A plan's lattice and heading.
struct Frame {
    key: LatticeKey,
    yaw: f32,
}

impl Frame {
    fn new(world: &World, robot: &RobotConfig, start: Vec2, goal: Vec2) -> Frame {
        let way = goal - start;
        let axis = way.try_normalize().unwrap_or(Vec2::X);
        let side = axis.perp();
        let yaw = axis.y.atan2(axis.x);
        let half = robot.half_extents();
        let reach = half.x.max(half.y) + 3.0 * ALONG;
        // the band across the way: the terrain's extent, at most MAX_BAND
        let ext = world.terrain().extent();
        let corners = [
            Vec2::ZERO,
            Vec2::new(ext.x, 0.0),
            ext,
            Vec2::new(0.0, ext.y),
        ];
        let line = start.dot(side);
        let (mut v0, mut v1) = corners
            .iter()
            .map(|c| c.dot(side))
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        v0 = v0.max(line - MAX_BAND / 2.0);
        v1 = v1.min(line + MAX_BAND / 2.0);
        let u0 = start.dot(axis) - reach - 0.5;
        let u1 = goal.dot(axis) + reach + 0.5;
        let snap = |x: f32, d: f32| (x / d).floor() * d;
        let (u0, v0) = (snap(u0, ALONG), snap(v0, ACROSS));
        let nu = ((u1 - u0) / ALONG).ceil().max(1.0) as usize + 1;
        let nv = ((v1 - v0) / ACROSS).ceil().max(1.0) as usize + 1;
        let origin = axis * u0 + side * v0;
        Frame {
            key: LatticeKey {
                origin,
                axis,
                side,
                nu,
                nv,
            },
            yaw,
        }
    }

    fn search(
        &self,
        robot: &RobotConfig,
        floor: &[f32],
        ceil: &[f32],
        shared: Option<&Mutex<Vec<Option<Option<Fit>>>>>,
        start: Vec2,
        goal: Vec2,
    ) -> Plan {
        let half = robot.half_extents();
        let mut tilts = vec![(0.0, 0.0)];
        for (m, both) in [(robot.max_tilt.0, true), (robot.max_tilt.1, false)] {
            let steps = (m / 0.05 + 1e-3).floor() as usize;
            for s in 1..=steps {
                let a = (s as f32 * 0.05).min(m);
                for a in [a, -a] {
                    tilts.push(if both { (a, 0.0) } else { (0.0, a) });
                }
            }
        }
        let k = &self.key;
        let lattice = Lattice {
            origin: k.origin,
            axis: k.axis,
            side: k.side,
            nu: k.nu,
            nv: k.nv,
            floor,
            ceil,
            robot,
            start,
            ku: (half.x / ALONG).round() as isize,
            kv: (half.y / ACROSS).round() as isize,
            tilts,
        };
        let n = k.nu * k.nv;
        // the fits other plans made, but not where this start makes them lenient
        let mut fits = match shared {
            Some(m) => m.lock().unwrap_or_else(|e| e.into_inner()).clone(),
            None => vec![None; n],
        };
        for (q, f) in fits.iter_mut().enumerate() {
            if f.is_some() && !lattice.strict_holds(q % k.nu, q / k.nu) {
                *f = None;
            }
        }
        let known: Vec<bool> = fits.iter().map(Option::is_some).collect();
        let plan = search(&lattice, &mut fits, start, goal, self.yaw);
        if let Some(m) = shared {
            let mut all = m.lock().unwrap_or_else(|e| e.into_inner());
            for (q, f) in fits.into_iter().enumerate() {
                if f.is_some()
                    && !known[q]
                    && all[q].is_none()
                    && !lattice.lenient(q % k.nu, q / k.nu)
                {
                    all[q] = f;
                }
            }
        }
        plan
    }
}

/// Floor and ceiling at every lattice point (`-∞` floor off the ground, `+∞` ceiling where
/// nothing hangs).
fn samples(index: &SolidIndex, key: &LatticeKey) -> (Vec<f32>, Vec<f32>) {
    let LatticeKey {
        origin,
        axis,
        side,
        nu,
        nv,
    } = *key;
    let mut floor = Vec::with_capacity(nu * nv);
    let mut ceil = Vec::with_capacity(nu * nv);
    let point =
        |i: usize, j: usize| origin + axis * (i as f32 * ALONG) + side * (j as f32 * ACROSS);
    for j in 0..nv {
        for i in 0..nu {
            let p = point(i, j);
            match index.floor(p) {
                Some(f) => {
                    floor.push(f);
                    ceil.push(index.ceiling(p, f));
                }
                None => {
                    floor.push(f32::NEG_INFINITY);
                    ceil.push(f32::INFINITY);
                }
            }
        }
    }
    // near overhangs, the lowest ceiling over the sample's whole cell (SUB × SUB points
    // across it), so that an edge between samples is not missed
    let coarse = ceil.clone();
    let near = |i: usize, j: usize| {
        (j.saturating_sub(1)..=(j + 1).min(nv - 1)).any(|b| {
            (i.saturating_sub(1)..=(i + 1).min(nu - 1)).any(|a| coarse[b * nu + a].is_finite())
        })
    };
    for j in 0..nv {
        for i in 0..nu {
            if !floor[j * nu + i].is_finite() || !near(i, j) {
                continue;
            }
            let p = point(i, j);
            let mut c = ceil[j * nu + i];
            for b in 0..SUB {
                for a in 0..SUB {
                    let t = |k: usize| k as f32 / (SUB - 1) as f32 - 0.5;
                    let q = p + axis * (t(a) * ALONG) + side * (t(b) * ACROSS);
                    if let Some(f) = index.floor(q) {
                        c = c.min(index.ceiling(q, f));
                    }
                }
            }
            ceil[j * nu + i] = c;
        }
    }
    (floor, ceil)
}

/// Dijkstra over the lattice positions (8-neighbours) from the one nearest `start`.
/// `fits` holds the positions' fits already known, and gets those the search makes.
fn search(
    l: &Lattice,
    fits: &mut [Option<Option<Fit>>],
    start: Vec2,
    goal: Vec2,
    yaw: f32,
) -> Plan {
    let n = l.nu * l.nv;
    let cell_of = |p: Vec2| {
        let d = p - l.origin;
        let i = (d.dot(l.axis) / ALONG)
            .round()
            .clamp(0.0, (l.nu - 1) as f32) as usize;
        let j = (d.dot(l.side) / ACROSS)
            .round()
            .clamp(0.0, (l.nv - 1) as f32) as usize;
        (i, j)
    };
    let mut fit = |i: usize, j: usize| -> Option<Fit> {
        let k = j * l.nu + i;
        *fits[k].get_or_insert_with(|| l.fit(i, j))
    };
    let (si, sj) = cell_of(start);
    let s = sj * l.nu + si;
    let mut dist = vec![u64::MAX; n];
    let mut prev = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    dist[s] = 0;
    heap.push(Reverse((0u64, s)));
    let axis_u = |k: usize| (k % l.nu) as f32;
    let mut end = s;
    let mut reached = false;
    let steps: [(isize, isize, u64); 8] = {
        let (a, c) = ((ALONG * 1000.0) as u64, (ACROSS * 1000.0) as u64);
        let d = ((a * a + c * c) as f64).sqrt() as u64;
        [
            (1, 0, a),
            (-1, 0, a),
            (0, 1, c),
            (0, -1, c),
            (1, 1, d),
            (1, -1, d),
            (-1, 1, d),
            (-1, -1, d),
        ]
    };
    while let Some(Reverse((dk, k))) = heap.pop() {
        if dk > dist[k] {
            continue;
        }
        let (i, j) = (k % l.nu, k / l.nu);
        if l.point(i, j).distance(goal) <= GOAL_REACH {
            end = k;
            reached = true;
            break;
        }
        if (axis_u(k), Reverse(dist[k])) > (axis_u(end), Reverse(dist[end])) {
            end = k;
        }
        let here = if k == s {
            // the start may be tight: any height works there
            fit(i, j).map(|(lo, hi, r, p)| (lo.min(hi), hi.max(lo), r, p))
        } else {
            fit(i, j)
        };
        let Some((lo, hi, _, _)) = here else {
            continue;
        };
        for &(di, dj, w) in &steps {
            let (ni, nj) = (i as isize + di, j as isize + dj);
            if ni < 0 || nj < 0 || ni as usize >= l.nu || nj as usize >= l.nv {
                continue;
            }
            let (ni, nj) = (ni as usize, nj as usize);
            let Some((nlo, nhi, _, _)) = fit(ni, nj) else {
                continue;
            };
            if nlo > nhi || lo.max(nlo) > hi.min(nhi) {
                continue;
            }
            // prefer roomy positions: up to 4x the cost where there is no room to spare
            let slack = (nhi - nlo).min(0.1);
            let cost = w + (w as f32 * 3.0 * (0.1 - slack) / 0.1) as u64;
            let nk = nj * l.nu + ni;
            let nd = dk + cost;
            if nd < dist[nk] {
                dist[nk] = nd;
                prev[nk] = k;
                heap.push(Reverse((nd, nk)));
            }
        }
    }
    let mut ks = vec![end];
    while let Some(&k) = ks.last() {
        if prev[k] == usize::MAX {
            break;
        }
        ks.push(prev[k]);
    }
    ks.reverse();
    let path = ks
        .into_iter()
        .map(|k| {
            let (i, j) = (k % l.nu, k / l.nu);
            let (lo, hi, roll, pitch) = fit(i, j).unwrap_or((0.0, 0.0, 0.0, 0.0));
            Waypoint {
                at: l.point(i, j),
                lo,
                hi,
                roll,
                pitch,
            }
        })
        .collect();
    Plan {
        yaw,
        path,
        reaches_goal: reached,
    }
}
