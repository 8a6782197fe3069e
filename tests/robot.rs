//! Property tests of the reduced-order robot (`eval::robot`): random and adversarial command
//! sequences on every benchmark course and on small generated terrains with overhangs, checked
//! after EVERY step against the model's invariants (README "The evaluation model"):
//!
//! - neither the trunk nor the leg box intersects any solid deeper than `skin` (checked here
//!   with rapier intersection queries of the boxes shrunk by `skin`, independently of the
//!   robot's own tests);
//! - the legs never get onto a riser taller than the step clearance (the leg box, from
//!   ground + step clearance up to the trunk's bottom, stays clear; obstacles taller than the
//!   largest step clearance are never climbed);
//! - after a ceiling contact, lowering or moving away (some horizontal direction) makes
//!   progress.
//!
//! Plus regression tests of two exploits of earlier versions: wiggling the yaw at full height
//! to get the legs over 0.40 m and 0.45 m obstacles, and standing up under an overhang, which
//! left the trunk pinned under the ceiling for the rest of the episode.

#![cfg(feature = "eval")]

use glam::{Vec2, Vec3};
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::{Pose, QueryFilter};
use terraingen::courses::{self, Course, CourseKind, CourseParams, CourseSpec};
use terraingen::eval::{Command, Robot, RobotConfig, World};
use terraingen::rng::derive;
use terraingen::{generate, Config, Terrain, TileLibrary};

const DT: f32 = 0.02;

/// A uniform number in [lo, hi) from a seed and a counter.
fn uniform(seed: u64, k: u64, lo: f32, hi: f32) -> f32 {
    let u = (derive(seed, &[k]) >> 40) as f32 / (1u64 << 24) as f32;
    lo + (hi - lo) * u
}

/// The first solid the trunk or the leg box of `r` penetrates deeper than `skin`, described.
fn penetration(world: &World, cfg: &RobotConfig, r: &Robot) -> Option<String> {
    let s = &r.state;
    let half = cfg.half_extents();
    let skin = cfg.skin;
    // parry's own dispatcher, not the robot's (whose pre-test this check must not share)
    let q = world.reference_queries(QueryFilter::new());
    let trunk = Cuboid::new(half - Vec3::splat(skin));
    if let Some((h, _)) = q
        .intersect_shape(Pose::from_parts(s.position, s.orientation()), &trunk)
        .next()
    {
        return Some(format!("trunk in collider {h:?} at {s:?}"));
    }
    let bottom = s.ground + cfg.step_clearance(s.body_height);
    let top = s.position.z - half.z;
    let hz = (top - bottom) * 0.5 - skin;
    if hz > 0.0 {
        let centre = s.position.truncate().extend(bottom + (top - bottom) * 0.5);
        let legs = Cuboid::new(Vec3::new(half.x - skin, half.y - skin, hz));
        let hit = q
            .intersect_shape(Pose::from_parts(centre, s.heading()), &legs)
            .next()
            .map(|(h, _)| h);
        if let Some(h) = hit {
            return Some(format!(
                "leg box ({bottom:.3}..{top:.3}) in collider {h:?} at {s:?}"
            ));
        }
    }
    None
}

/// Whether a robot just in ceiling contact can lower its body or move away from where it is
/// (in one of eight horizontal directions of its frame).
fn can_escape(world: &World, cfg: &RobotConfig, r: &Robot) -> bool {
    let h0 = r.state.body_height;
    let mut low = r.clone();
    let down = Command {
        height: cfg.height_range.0,
        ..Command::default()
    };
    for _ in 0..15 {
        low.step(world, down, DT);
    }
    if low.state.body_height < h0 - 0.005 {
        return true;
    }
    let p0 = r.state.position.truncate();
    (0..8).any(|k| {
        let a = k as f32 * std::f32::consts::FRAC_PI_4;
        let cmd = Command {
            vx: 0.6 * a.cos(),
            vy: 0.4 * a.sin(),
            height: h0,
            ..Command::default()
        };
        let mut m = r.clone();
        // long enough to brake from full speed into the contact and reverse (the velocity
        // lag and rate limit take about 20 steps to stop 0.8 m/s)
        for _ in 0..60 {
            m.step(world, cmd, DT);
        }
        m.state.position.truncate().distance(p0) > 0.02
    })
}

/// +1 for the first `n` steps, -1 for the next `n`, and so on.
fn flip(k: usize, n: usize) -> f32 {
    if (k / n).is_multiple_of(2) {
        1.0
    } else {
        -1.0
    }
}

/// A command sequence.
#[derive(Debug, Clone, Copy)]
enum Drive {
    /// A new random command (partly beyond the limits) every 5 to 40 steps.
    Random(u64),
    /// Full height, walking on, yaw rate ±1 rad/s switching every 0.4 s.
    YawWiggle,
    /// Walking on with the body height swinging over its whole range, period 1 s.
    OscillatingHeight,
    /// Walking on with roll and pitch at their limits, flipping every 0.5 s, high and low.
    MaxTilt,
    /// Forward, strafe left, forward, strafe right, back: 1 s each, into whatever is there.
    ReverseStrafe,
    /// Crouched walking for 190 steps, then standing up fully while walking on.
    StandUp,
}

const DRIVES: [Drive; 9] = [
    Drive::Random(1),
    Drive::Random(2),
    Drive::Random(3),
    Drive::Random(4),
    Drive::YawWiggle,
    Drive::OscillatingHeight,
    Drive::MaxTilt,
    Drive::ReverseStrafe,
    Drive::StandUp,
];

impl Drive {
    fn command(self, k: usize) -> Command {
        let t = k as f32 * DT;
        let walk = Command {
            vx: 0.8,
            height: 0.52,
            ..Command::default()
        };
        match self {
            Drive::Random(seed) => {
                // segment boundaries from the seed: the command is constant within a segment
                let mut start = 0;
                let mut seg = 0u64;
                loop {
                    let len = 5 + (derive(seed, &[seg, 99]) % 36) as usize;
                    if k < start + len {
                        break;
                    }
                    start += len;
                    seg += 1;
                }
                let u = |j: u64, lo: f32, hi: f32| uniform(seed, seg * 8 + j, lo, hi);
                Command {
                    vx: u(0, -0.5, 1.2),
                    vy: u(1, -0.7, 0.7),
                    yaw_rate: u(2, -1.3, 1.3),
                    roll: u(3, -0.5, 0.5),
                    pitch: u(4, -0.5, 0.5),
                    height: u(5, 0.2, 0.65),
                }
            }
            Drive::YawWiggle => Command {
                yaw_rate: flip(k, 20),
                height: 0.60,
                ..walk
            },
            Drive::OscillatingHeight => Command {
                height: 0.425 + 0.175 * (std::f32::consts::TAU * t).sin(),
                ..walk
            },
            Drive::MaxTilt => {
                let sign = flip(k, 25);
                Command {
                    roll: 0.4 * sign,
                    pitch: -0.4 * sign,
                    height: if flip(k, 100) > 0.0 { 0.60 } else { 0.25 },
                    ..walk
                }
            }
            Drive::ReverseStrafe => {
                let (vx, vy) = match (k / 50) % 5 {
                    0 | 2 => (1.0, 0.0),
                    1 => (0.2, 0.5),
                    3 => (0.2, -0.5),
                    _ => (-1.0, 0.0),
                };
                Command {
                    vx,
                    vy,
                    height: if flip(k, 250) > 0.0 { 0.60 } else { 0.32 },
                    ..Command::default()
                }
            }
            Drive::StandUp => Command {
                height: if k < 190 { 0.32 } else { 0.60 },
                ..walk
            },
        }
    }
}

/// What one driven episode saw.
#[derive(Debug, Default)]
struct Seen {
    steps: usize,
    ceiling_contacts: usize,
    escapes_checked: usize,
    legs_blocked: usize,
    max_ground: f32,
    max_x: f32,
}

/// Drives a robot spawned at `start` for `steps` steps (or until it falls), checking every
/// step that nothing is penetrated and, at some ceiling contacts (at most one per 25 steps),
/// that it can escape. `None` if it cannot be spawned there.
fn drive(
    world: &World,
    cfg: &RobotConfig,
    start: Vec2,
    yaw: f32,
    d: Drive,
    steps: usize,
    label: &str,
) -> Option<Seen> {
    let mut r = Robot::spawn(cfg, world, start, yaw).ok()?;
    if let Some(p) = penetration(world, cfg, &r) {
        panic!("{label} {d:?}: at spawn: {p}");
    }
    let mut seen = Seen {
        max_ground: r.state.ground,
        max_x: r.state.position.x,
        ..Seen::default()
    };
    let mut last_check = None;
    for k in 0..steps {
        let cmd = d.command(k);
        let ev = r.step(world, cmd, DT);
        if ev.fell {
            break;
        }
        seen.steps += 1;
        if let Some(p) = penetration(world, cfg, &r) {
            panic!("{label} {d:?}: step {k}, command {cmd:?}, events {ev:?}: {p}");
        }
        seen.legs_blocked += ev.legs_blocked as usize;
        seen.max_ground = seen.max_ground.max(r.state.ground);
        seen.max_x = seen.max_x.max(r.state.position.x);
        if ev.ceiling_contact {
            seen.ceiling_contacts += 1;
            if last_check.is_none_or(|l| k >= l + 25) {
                last_check = Some(k);
                seen.escapes_checked += 1;
                assert!(
                    can_escape(world, cfg, &r),
                    "{label} {d:?}: step {k}: stuck after a ceiling contact at {:?}",
                    r.state
                );
            }
        }
    }
    Some(seen)
}

fn course(spec: &CourseSpec) -> Course {
    courses::build(&TileLibrary::default(), &CourseParams::default(), spec).unwrap()
}

/// Every drive on every course of `kind`, from three lateral offsets; returns the ceiling
/// contacts seen, and checks the obstacles no step clearance clears are never climbed.
fn drive_courses(kind: CourseKind) -> usize {
    let cfg = RobotConfig::default();
    let top_clearance = cfg.step_clearance(cfg.height_range.1);
    let mut contacts = 0;
    for spec in courses::kind_grid(&CourseParams::default(), kind) {
        let c = course(&spec);
        let value = spec.value;
        let world = World::new(&c.terrain).unwrap();
        for (j, d) in DRIVES.iter().enumerate() {
            let dy = [-0.3, 0.0, 0.3][j % 3];
            let start = c.start.truncate() + Vec2::new(0.0, dy);
            let label = spec.name();
            let Some(seen) = drive(&world, &cfg, start, 0.0, *d, 750, &label) else {
                // a procedural terrain's site may have no room 0.3 m beside it
                assert_eq!(kind, CourseKind::Procedural, "{label}: no spawn");
                continue;
            };
            contacts += seen.ceiling_contacts;
            if let (CourseKind::Obstacle, Some([near, _])) = (kind, c.feature.obstacle) {
                if value as f32 > top_clearance {
                    assert!(
                        seen.max_ground < 0.05 && seen.max_x < near.x,
                        "{label} {d:?}: climbed an obstacle above the step clearance: {seen:?}"
                    );
                }
            }
        }
    }
    contacts
}

#[test]
fn no_drive_penetrates_anything_on_the_overhanging_courses() {
    let contacts = drive_courses(CourseKind::Overhanging);
    assert!(contacts > 100, "{contacts}");
}

#[test]
fn no_drive_penetrates_or_climbs_too_high_on_the_obstacle_courses() {
    drive_courses(CourseKind::Obstacle);
}

#[test]
fn no_drive_penetrates_anything_on_the_combined_courses() {
    let contacts = drive_courses(CourseKind::Combined);
    assert!(contacts > 100, "{contacts}");
}

#[test]
fn no_drive_penetrates_anything_under_tilted_plates() {
    for kind in [CourseKind::TiltedPitch, CourseKind::TiltedRoll] {
        let contacts = drive_courses(kind);
        assert!(contacts > 100, "{kind}: {contacts}");
    }
}

#[test]
fn no_drive_penetrates_anything_in_narrow_openings_or_procedural_terrains() {
    let contacts = drive_courses(CourseKind::NarrowOpening);
    assert!(contacts > 100, "{contacts}");
    drive_courses(CourseKind::Procedural);
}

fn generated(seed: u64) -> Terrain {
    let config = Config {
        grid: (5, 5),
        ..Config::default()
    };
    generate(&TileLibrary::default(), &config, seed).unwrap()
}

#[test]
fn no_drive_penetrates_anything_on_generated_terrains_with_overhangs() {
    let cfg = RobotConfig::default();
    let (mut contacts, mut checked, mut spawned, mut overhangs) = (0, 0, 0, 0);
    for seed in 1..=6 {
        let terrain = generated(seed);
        overhangs += terrain.overhangs().len();
        let world = World::new(&terrain).unwrap();
        let b = terrain.bounds();
        let mut starts = 0;
        for i in 0..25u64 {
            if starts == 4 {
                break;
            }
            let start = Vec2::new(
                uniform(seed, 1000 + i, b.min.x + 1.0, b.max.x - 1.0),
                uniform(seed, 2000 + i, b.min.y + 1.0, b.max.y - 1.0),
            );
            let yaw = uniform(seed, 3000 + i, -3.0, 3.0);
            let mut any = false;
            for d in DRIVES
                .iter()
                .chain(&[Drive::Random(seed + 10), Drive::Random(seed + 20)])
            {
                let label = format!("generated seed {seed} start {start} yaw {yaw}");
                if let Some(seen) = drive(&world, &cfg, start, yaw, *d, 500, &label) {
                    any = true;
                    contacts += seen.ceiling_contacts;
                    checked += seen.escapes_checked;
                }
            }
            starts += any as usize;
        }
        spawned += starts;
    }
    assert!(overhangs > 0 && spawned >= 18, "{overhangs} {spawned}");
    assert!(contacts > 100 && checked > 10, "{contacts} {checked}");
}

/// Exploit (a): at 0.60 m the step clearance is 0.39 m; wiggling the yaw must not get the legs
/// over a 0.40 m or 0.45 m obstacle (turning into the obstacle is refused like walking into
/// it).
#[test]
fn a_yaw_wiggle_at_full_height_does_not_cross_obstacles_above_the_step_clearance() {
    let cfg = RobotConfig::default();
    assert!(cfg.step_clearance(0.60) < 0.40);
    for value in [0.40, 0.45] {
        let c = course(&CourseSpec::flat(CourseKind::Obstacle, value));
        let world = World::new(&c.terrain).unwrap();
        let [near, _] = c.feature.obstacle.unwrap();
        for (phase, period) in [(0, 40), (10, 40), (0, 30), (5, 50)] {
            for dy in [-0.4, 0.0, 0.4] {
                let start = c.start.truncate() + Vec2::new(0.0, dy);
                let mut r = Robot::spawn(&cfg, &world, start, 0.0).unwrap();
                let mut blocked = 0;
                for k in 0..1500 {
                    let cmd = Command {
                        vx: 0.8,
                        yaw_rate: flip(k + phase, period / 2),
                        height: 0.60,
                        ..Command::default()
                    };
                    let ev = r.step(&world, cmd, DT);
                    assert!(!ev.fell);
                    blocked += ev.legs_blocked as usize;
                    assert!(
                        r.state.ground < 0.05 && r.state.position.x < near.x,
                        "{value} {phase} {period} {dy}: over the obstacle at step {k}: {:?}",
                        r.state
                    );
                    if let Some(p) = penetration(&world, &cfg, &r) {
                        panic!("{value} {phase} {period} {dy}: step {k}: {p}");
                    }
                }
                assert!(blocked > 100, "{value}: legs blocked only {blocked} steps");
            }
        }
    }
}

/// Exploit (b): crouching under a 0.45 to 0.60 m overhang and standing up at step 190 pressed
/// the trunk to the ceiling, after which every move was refused. Now it can strafe, lower,
/// and walk on to the goal with the trunk against the ceiling.
#[test]
fn standing_up_under_an_overhang_does_not_pin_the_robot() {
    let cfg = RobotConfig::default();
    for value in [0.45, 0.50, 0.55, 0.60] {
        let c = course(&CourseSpec::flat(CourseKind::Overhanging, value));
        let world = World::new(&c.terrain).unwrap();
        let [near, far] = c.feature.overhang.unwrap();
        let goal = c.goal.truncate();
        let mut r = Robot::spawn(&cfg, &world, c.start.truncate(), 0.0).unwrap();
        let crouch = Command {
            vx: 0.8,
            height: 0.32,
            ..Command::default()
        };
        for _ in 0..190 {
            r.step(&world, crouch, DT);
        }
        assert!(
            r.state.position.x + cfg.half_extents().x > near.x,
            "{value}"
        );
        let stand = Command {
            height: 0.60,
            ..crouch
        };
        let mut contact = false;
        for _ in 0..25 {
            contact |= r.step(&world, stand, DT).ceiling_contact;
        }
        let top = r.state.position.z + cfg.half_extents().z;
        assert!(
            contact && (top - value as f32).abs() < 0.01,
            "{value}: {top}"
        );
        // sideways under the ceiling, standing pressed against it
        let y0 = r.state.position.y;
        for _ in 0..25 {
            r.step(
                &world,
                Command {
                    vx: 0.0,
                    vy: 0.4,
                    ..stand
                },
                DT,
            );
        }
        assert!(
            r.state.position.y - y0 > 0.1,
            "{value}: strafe {:?}",
            r.state
        );
        assert!(penetration(&world, &cfg, &r).is_none());
        // lowering
        let h0 = r.state.body_height;
        for _ in 0..25 {
            r.step(
                &world,
                Command {
                    vx: 0.0,
                    height: 0.30,
                    ..stand
                },
                DT,
            );
        }
        assert!(
            r.state.body_height < h0 - 0.04,
            "{value}: {h0} -> {:?}",
            r.state
        );
        // stands up again and walks on to the goal
        let mut reached = false;
        for k in 0..1000 {
            let ev = r.step(&world, stand, DT);
            assert!(!ev.fell, "{value}");
            if let Some(p) = penetration(&world, &cfg, &r) {
                panic!("{value}: step {k}: {p}");
            }
            if r.state.position.x > goal.x - 0.5 {
                reached = true;
                break;
            }
        }
        assert!(
            reached && r.state.position.x > far.x,
            "{value}: {:?}",
            r.state
        );
        assert!((r.state.body_height - 0.60).abs() < 0.01, "{:?}", r.state);
    }
}

/// Spawning under an overhang stands the robot at the highest body height near the initial
/// one that fits (at most touching the ceiling), and refuses where none does.
#[test]
fn spawning_under_an_overhang_finds_a_body_height_that_fits() {
    let cfg = RobotConfig::default();
    let half = cfg.half_extents();
    for value in courses::sweep(&CourseParams::default(), CourseKind::Overhanging) {
        let c = course(&CourseSpec::flat(CourseKind::Overhanging, value));
        let world = World::new(&c.terrain).unwrap();
        let [near, far] = c.feature.overhang.unwrap();
        let under = Vec2::new(0.5 * (near.x + far.x), c.start.y);
        let room = value as f32 - half.z;
        match Robot::spawn(&cfg, &world, under, 0.0) {
            Ok(r) => {
                let h = r.state.body_height;
                assert!(penetration(&world, &cfg, &r).is_none(), "{value}");
                assert!(h <= room + 1e-4 || h == cfg.initial_height, "{value}: {h}");
                if room >= cfg.initial_height {
                    assert_eq!(h, cfg.initial_height, "{value}");
                } else {
                    assert!(h > room - 0.011, "{value}: {h} well below {room}");
                }
                assert_eq!(r.state.height_setpoint, h);
            }
            Err(e) => {
                assert!(room < cfg.height_range.0, "{value}: {e}");
            }
        }
    }
}
