//! The privileged teacher against the feasibility rules: it passes every course the robot
//! model can pass (0 feasible-but-failed), passes none that the rules call infeasible, and
//! never presses into what it cannot pass, uses the command components each course asks
//! for; the paper's High/Low pattern still holds.

#![cfg(feature = "eval")]

use rayon::prelude::*;
use terraingen::courses::{self, Course, CourseBuilder, CourseKind, CourseParams};
use terraingen::eval::episode::{run_episode, EpisodeConfig, EpisodeResult, Outcome};
use terraingen::eval::feasibility::{feasible, plan, Feasibility, HEAD_MARGIN};
use terraingen::eval::observe::{Needs, Observation};
use terraingen::eval::policy::builtin::Builtin;
use terraingen::eval::policy::{Context, Policy, PolicySource};
use terraingen::eval::robot::Command;
use terraingen::eval::{table, ObservationConfig, RobotConfig, World};
use terraingen::TileLibrary;

/// Most steps (0.02 s each) an episode of the teacher on an infeasible course may spend
/// touching the world or with its legs blocked: a touch, not pressing into the face.
const PRESS_STEPS: u32 = 10;

/// Trials per course (start offsets from `table::trial`, seed 0).
const TRIALS: usize = 3;

/// A policy that passes another's commands through and sums their magnitudes.
struct Recorder {
    inner: Box<dyn Policy>,
    /// Sum of |command| per component (vx, vy, yaw rate, roll, pitch, height), and steps.
    sums: [f32; 6],
    steps: usize,
}

impl Policy for Recorder {
    fn needs(&self) -> Needs {
        self.inner.needs()
    }

    fn act(&mut self, obs: &Observation, ctx: &Context) -> terraingen::Result<Command> {
        let c = self.inner.act(obs, ctx)?;
        let a = [c.vx, c.vy, c.yaw_rate, c.roll, c.pitch, c.height];
        for (s, x) in self.sums.iter_mut().zip(a) {
            *s += x.abs();
        }
        self.steps += 1;
        Ok(c)
    }
}

/// Mean |command| per component (vx, vy, yaw rate, roll, pitch, height) over an episode.
type Means = [f32; 6];

fn episode_with_means(c: &Course, policy: Builtin, trial: usize) -> (EpisodeResult, Means) {
    let world = World::new(&c.terrain).unwrap();
    let cfg = EpisodeConfig::default();
    let t = table::trial(c, &cfg, 0, trial);
    let mut p = Recorder {
        inner: policy.instance().unwrap(),
        sums: [0.0; 6],
        steps: 0,
    };
    let r = run_episode(
        &world,
        &RobotConfig::default(),
        &ObservationConfig::default(),
        &cfg,
        &t,
        &mut p,
    )
    .unwrap();
    let n = p.steps.max(1) as f32;
    (r, p.sums.map(|s| s / n))
}

fn episode(c: &Course, policy: Builtin, trial: usize) -> EpisodeResult {
    episode_with_means(c, policy, trial).0
}

fn built() -> Vec<(Course, Feasibility)> {
    let library = TileLibrary::default();
    let params = CourseParams::default();
    let builder = CourseBuilder::new(&library, &params).unwrap();
    let robot = RobotConfig::default();
    courses::all(&params)
        .par_iter()
        .map(|s| {
            let c = builder.build(s).unwrap();
            let f = feasible(&c, &robot);
            (c, f)
        })
        .collect()
}

#[test]
fn the_teacher_passes_every_feasible_course_and_presses_into_nothing() {
    let courses = built();
    let runs: Vec<(usize, usize, EpisodeResult, Means)> = (0..courses.len())
        .flat_map(|c| (0..TRIALS).map(move |t| (c, t)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(c, t)| {
            let (r, m) = episode_with_means(&courses[c].0, Builtin::Teacher, t);
            (c, t, r, m)
        })
        .collect();
    let mut problems = Vec::new();
    let mut summary: Vec<(CourseKind, usize, usize, usize)> = Vec::new();
    // per kind: mean |command| over the passed episodes
    let mut used: Vec<(CourseKind, Means, usize)> = Vec::new();
    for (c, t, r, m) in &runs {
        let (course, f) = &courses[*c];
        let name = course.spec.name();
        // a procedural trial starts and ends off the course's sites (the lateral start
        // offset): it is feasible when the search finds a path between the trial's own ends
        let trial_f;
        let f = if course.spec.kind == CourseKind::Procedural {
            let tr = table::trial(course, &EpisodeConfig::default(), 0, *t);
            let world = World::new(&course.terrain).unwrap();
            let p = plan(&world, &RobotConfig::default(), tr.start, tr.goal);
            trial_f = Feasibility {
                feasible: p.reaches_goal.then_some(true),
                reason: format!("the trial's own path: {:.1} m", p.length()),
            };
            &trial_f
        } else {
            f
        };
        let ok = r.outcome == Outcome::Success;
        let kind = course.spec.kind;
        if summary.last().is_none_or(|s| s.0 != kind) {
            summary.push((kind, 0, 0, 0));
        }
        let s = summary.last_mut().unwrap();
        s.1 += 1;
        s.2 += usize::from(f.feasible == Some(true));
        s.3 += usize::from(ok);
        if ok {
            if used.last().is_none_or(|u| u.0 != kind) {
                used.push((kind, [0.0; 6], 0));
            }
            let u = used.last_mut().unwrap();
            for (a, b) in u.1.iter_mut().zip(m) {
                *a += b;
            }
            u.2 += 1;
        }
        match f.feasible {
            Some(true) if !ok => problems.push(format!(
                "{name} trial {t}: feasible ({}) but {:?} at progress {:.2}, {} contact / {} \
                 blocked steps, ended at {}",
                f.reason,
                r.outcome,
                r.progress,
                r.trunk_contact_steps,
                r.blocked_steps,
                r.final_position
            )),
            Some(false) if ok => problems.push(format!(
                "{name} trial {t}: infeasible ({}) but the teacher passed: the rule is wrong",
                f.reason
            )),
            Some(false) if r.trunk_contact_steps + r.blocked_steps > PRESS_STEPS => {
                problems.push(format!(
                    "{name} trial {t}: infeasible, and the teacher pressed into it ({} contact \
                     / {} blocked steps)",
                    r.trunk_contact_steps, r.blocked_steps
                ))
            }
            _ => {}
        }
    }
    for (kind, n, feasible, passed) in &summary {
        eprintln!("{kind:>15}: {n} episodes, {feasible} feasible, {passed} passed");
    }
    for (kind, sums, n) in &mut used {
        *sums = sums.map(|s| s / *n as f32);
        eprintln!("{kind:>15}: mean |vx vy yaw roll pitch h| {sums:.3?} over {n} passes");
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // the components each grid asks for: pitch under pitched plates, roll under rolled ones,
    // sideways motion to line up with an opening
    let mean = |k: CourseKind| used.iter().find(|u| u.0 == k).map(|u| u.1).unwrap();
    let [.., roll, pitch, _] = mean(CourseKind::TiltedPitch);
    assert!(
        pitch > 0.005 && pitch > 4.0 * roll,
        "tilted pitch: pitch {pitch}, roll {roll}"
    );
    let [.., roll, pitch, _] = mean(CourseKind::TiltedRoll);
    assert!(
        roll > 0.02 && roll > 2.0 * pitch,
        "tilted roll: roll {roll}, pitch {pitch}"
    );
    let [_, vy, ..] = mean(CourseKind::NarrowOpening);
    let [_, vy0, ..] = mean(CourseKind::Obstacle);
    assert!(
        vy > 0.05 && vy > 3.0 * vy0,
        "narrow opening: vy {vy}, obstacle {vy0}"
    );
    // the feasibility rules decide every grid cell; the procedural set is searched
    for (c, f) in &courses {
        if c.spec.kind != CourseKind::Procedural {
            assert!(f.feasible.is_some(), "{}: {}", c.spec.name(), f.reason);
        }
    }
    // every new grid has feasible and infeasible cells
    for kind in [
        CourseKind::TiltedPitch,
        CourseKind::TiltedRoll,
        CourseKind::NarrowOpening,
    ] {
        let of: Vec<Option<bool>> = courses
            .iter()
            .filter(|(c, _)| c.spec.kind == kind)
            .map(|(_, f)| f.feasible)
            .collect();
        assert!(
            of.contains(&Some(true)) && of.contains(&Some(false)),
            "{kind}"
        );
    }
}

/// The rules on the paper's grid, by value: obstacles up to the step clearance at the
/// highest body height (0.39 m), clearances from the lowest trunk top plus the head margin
/// (0.36 m).
#[test]
fn the_rules_give_the_paper_grid_its_expected_split() {
    let r = RobotConfig::default();
    for (c, f) in built() {
        let v = c.spec.value as f32;
        let want = match c.spec.kind {
            CourseKind::Obstacle => v <= r.step_clearance(r.height_range.1) + 1e-6,
            CourseKind::Overhanging | CourseKind::Combined => {
                v >= r.height_range.0 + r.half_extents().z + HEAD_MARGIN - 1e-6
            }
            _ => continue,
        };
        assert_eq!(f.feasible, Some(want), "{}: {}", c.spec.name(), f.reason);
    }
}

/// The paper's pattern: `high` steps over low obstacles and hits low overhangs, `low` the
/// reverse.
#[test]
fn the_paper_pattern_still_holds() {
    let r = RobotConfig::default();
    let courses: Vec<Course> = built()
        .into_iter()
        .map(|(c, _)| c)
        .filter(|c| c.spec.kind.is_paper())
        .collect();
    let outcomes: Vec<(String, bool, bool, bool)> = courses
        .par_iter()
        .map(|c| {
            let ok = |p| episode(c, p, 0).outcome == Outcome::Success;
            (
                c.spec.name(),
                ok(Builtin::High),
                ok(Builtin::Low),
                ok(Builtin::Teacher),
            )
        })
        .collect();
    // the teacher passes whatever a baseline passes, and more on the cells that need height
    // adaptation
    let mut better = 0;
    for (name, high, low, teacher) in &outcomes {
        assert!(
            *teacher || !(*high || *low),
            "{name}: a baseline passes, the teacher not"
        );
        better += usize::from(*teacher && !*high && !*low);
    }
    assert!(
        better >= 7,
        "the teacher beats both baselines on {better} cells"
    );
    let half = r.half_extents().z;
    for ((name, high, low, _), c) in outcomes.iter().zip(&courses) {
        let v = c.spec.value as f32;
        match c.spec.kind {
            CourseKind::Obstacle => {
                assert_eq!(*high, v < r.step_clearance(r.high_height), "{name}");
                assert_eq!(*low, v < r.step_clearance(r.low_height), "{name}");
            }
            CourseKind::Overhanging => {
                assert_eq!(*high, v > r.high_height + half + 0.01, "{name}");
                assert_eq!(*low, v > r.low_height + half + 0.01, "{name}");
            }
            _ => {
                // combined: high climbs but hits the overhang unless it is high; low cannot
                // climb the 0.25 m obstacle
                assert!(!low, "{name}");
                assert_eq!(*high, v > r.high_height + half + 0.01, "{name}");
            }
        }
    }
}

/// The teacher's shared plan cache changes no plan: on one course of each kind, every
/// trial's plan (from the trial's own start, with the trial's jittered robot, planned on
/// two threads through one small cache that must evict) equals the plan made from scratch,
/// and the trials after the first of a course along an axis reuse its lattice.
#[test]
fn plans_through_the_shared_cache_equal_plans_made_from_scratch() {
    use terraingen::eval::feasibility::{plan_cached, PlanCache};
    let library = TileLibrary::default();
    let params = CourseParams::default();
    let builder = CourseBuilder::new(&library, &params).unwrap();
    let names = [
        "obstacle_0.40",
        "combined_0.45",
        "tilted_pitch0.20_0.40",
        "tilted_roll0.25_0.20",
        "narrow_opening_w0.60_h0.50",
        "procedural_1000000000",
    ];
    let specs: Vec<_> = courses::all(&params)
        .into_iter()
        .filter(|s| names.contains(&s.name().as_str()))
        .collect();
    assert_eq!(specs.len(), names.len());
    let cfg = EpisodeConfig::default();
    let robot = RobotConfig::default();
    let cache = PlanCache::new(2);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for s in &specs {
        let c = builder.build(s).unwrap();
        let world = World::new(&c.terrain).unwrap();
        let plans: Vec<_> = pool.install(|| {
            (0..4)
                .into_par_iter()
                .map(|t| {
                    let tr = table::trial(&c, &cfg, 0, t);
                    let r = cfg.variation(tr.seed).jitter.apply(&robot);
                    let fresh = plan(&world, &r, tr.start, tr.goal);
                    let cached = plan_cached(&world, &r, tr.start, tr.goal, &cache);
                    (fresh, cached)
                })
                .collect()
        });
        for (t, (fresh, cached)) in plans.iter().enumerate() {
            assert!(!fresh.path.is_empty(), "{} trial {t}", s.name());
            assert_eq!(fresh, cached, "{} trial {t}", s.name());
        }
    }
    let (hits, misses) = cache.stats();
    // five straight courses × 4 trials share one lattice each (at most one extra make per
    // course when both threads start it at once); the procedural one may miss every time
    assert!(hits >= 5 * 2, "{hits} hits, {misses} misses");
    assert_eq!(hits + misses, 4 * specs.len());
}
