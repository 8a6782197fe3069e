//! The privileged teacher against the feasibility rules: it passes every course the robot
//! model can pass (0 feasible-but-failed), passes none that the rules call infeasible, and
//! never presses into what it cannot pass; the paper's High/Low pattern still holds.

use rayon::prelude::*;
use terraingen::courses::{self, Course, CourseBuilder, CourseKind, CourseParams};
use terraingen::eval::episode::{run_episode, EpisodeConfig, EpisodeResult, Outcome};
use terraingen::eval::feasibility::{feasible, Feasibility};
use terraingen::eval::policy::builtin::Builtin;
use terraingen::eval::policy::PolicySource;
use terraingen::eval::{table, ObservationConfig, RobotConfig, World};
use terraingen::TileLibrary;

/// Trials per course (start offsets from `table::trial`, seed 0).
const TRIALS: usize = 3;

fn episode(c: &Course, policy: Builtin, trial: usize) -> EpisodeResult {
    let world = World::new(&c.terrain).unwrap();
    let cfg = EpisodeConfig::default();
    let t = table::trial(c, &cfg, 0, trial);
    let mut p = policy.instance().unwrap();
    run_episode(
        &world,
        &RobotConfig::default(),
        &ObservationConfig::default(),
        &cfg,
        &t,
        p.as_mut(),
    )
    .unwrap()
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
    let runs: Vec<(usize, usize, EpisodeResult)> = (0..courses.len())
        .flat_map(|c| (0..TRIALS).map(move |t| (c, t)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(c, t)| (c, t, episode(&courses[c].0, Builtin::Teacher, t)))
        .collect();
    let mut problems = Vec::new();
    let mut summary: Vec<(CourseKind, usize, usize, usize)> = Vec::new();
    for (c, t, r) in &runs {
        let (course, f) = &courses[*c];
        let name = course.spec.name();
        let ok = r.outcome == Outcome::Success;
        let kind = course.spec.kind;
        if summary.last().is_none_or(|s| s.0 != kind) {
            summary.push((kind, 0, 0, 0));
        }
        let s = summary.last_mut().unwrap();
        s.1 += 1;
        s.2 += usize::from(f.feasible == Some(true));
        s.3 += usize::from(ok);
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
            Some(false) if r.trunk_contact_steps + r.blocked_steps > 0 => problems.push(format!(
                "{name} trial {t}: infeasible, and the teacher pressed into it ({} contact \
                     / {} blocked steps)",
                r.trunk_contact_steps, r.blocked_steps
            )),
            _ => {}
        }
    }
    for (kind, n, feasible, passed) in &summary {
        eprintln!("{kind:>15}: {n} episodes, {feasible} feasible, {passed} passed");
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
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
/// highest body height (0.39 m), clearances from the lowest trunk top plus skin (0.352 m).
#[test]
fn the_rules_give_the_paper_grid_its_expected_split() {
    let r = RobotConfig::default();
    for (c, f) in built() {
        let v = c.spec.value as f32;
        let want = match c.spec.kind {
            CourseKind::Obstacle => v <= r.step_clearance(r.height_range.1) + 1e-6,
            CourseKind::Overhanging | CourseKind::Combined => v >= 0.352 - 1e-6,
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
    let outcomes: Vec<(String, bool, bool)> = courses
        .par_iter()
        .map(|c| {
            let ok = |p| episode(c, p, 0).outcome == Outcome::Success;
            (c.spec.name(), ok(Builtin::High), ok(Builtin::Low))
        })
        .collect();
    let half = r.half_extents().z;
    for ((name, high, low), c) in outcomes.iter().zip(&courses) {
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
