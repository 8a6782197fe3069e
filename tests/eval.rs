//! The evaluation harness end to end: the built-in policies on the benchmark courses behave
//! as the robot model's numbers say they must, tables are deterministic, and the reports
//! hold what the table holds.

#![cfg(feature = "eval")]

use std::sync::{Arc, OnceLock};

use glam::Vec2;
use terraingen::courses::{self, Course, CourseBuilder, CourseKind, CourseSpec};
use terraingen::eval::episode::{run_episode, Outcome, Trial};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate, report, EvalConfig, Table, World};
use terraingen::TileLibrary;

fn library() -> &'static TileLibrary {
    static L: OnceLock<TileLibrary> = OnceLock::new();
    L.get_or_init(TileLibrary::default)
}

fn grid_courses(cfg: &EvalConfig) -> Vec<Course> {
    let builder = CourseBuilder::new(library(), &cfg.courses).unwrap();
    courses::grid(&cfg.courses)
        .iter()
        .map(|s| builder.build(s).unwrap())
        .collect()
}

fn sources(names: &[&str], cfg: &EvalConfig) -> Vec<Arc<dyn PolicySource>> {
    names
        .iter()
        .map(|p| policy::load(p, &cfg.observations).unwrap())
        .collect()
}

const POLICIES: [&str; 3] = ["builtin:high", "builtin:low", "builtin:teacher"];

/// The whole default grid, 3 trials per cell (shared by the tests below).
fn full_table() -> &'static (Table, EvalConfig) {
    static T: OnceLock<(Table, EvalConfig)> = OnceLock::new();
    T.get_or_init(|| {
        let cfg = EvalConfig::default();
        let courses = grid_courses(&cfg);
        let t = evaluate(&courses, &sources(&POLICIES, &cfg), &cfg, 3, 7, &|| {}).unwrap();
        (t, cfg)
    })
}

/// Whether a robot always walking at body height `h` can pass a course, from the model's
/// numbers alone: its step clearance must exceed the obstacle, and its trunk top must stay
/// below the overhang.
fn passable_at(h: f32, spec: &CourseSpec, cfg: &EvalConfig) -> bool {
    let r = &cfg.robot;
    let top = h + r.half_extents().z;
    let step = r.step_clearance(h);
    let v = spec.value as f32;
    match spec.kind {
        CourseKind::Overhanging => top < v,
        CourseKind::Obstacle => step > v,
        CourseKind::Combined => step > cfg.courses.combined_obstacle_height as f32 && top < v,
    }
}

#[test]
fn high_and_low_pass_exactly_what_their_height_allows() {
    let (t, cfg) = full_table();
    for (p, h) in [(0, cfg.robot.high_height), (1, cfg.robot.low_height)] {
        let mut outcomes = [0usize; 2];
        for (c, spec) in t.courses.iter().enumerate() {
            let expect = passable_at(h, spec, cfg);
            let rate = t.cell(c, p).success_rate;
            assert_eq!(
                rate,
                if expect { 1.0 } else { 0.0 },
                "{} on {}: success rate {rate}, expected {}",
                t.policies[p],
                spec.name(),
                if expect { "to pass" } else { "to fail" }
            );
            outcomes[expect as usize] += 1;
        }
        assert!(outcomes[0] > 0 && outcomes[1] > 0, "{outcomes:?}");
    }
    // the paper's finding: High fails under overhangs lower than itself, Low on obstacles it
    // cannot step over, and only adapting the height passes the combined course's middle
    let rate = |name: &str, p: usize| {
        let c = t.courses.iter().position(|s| s.name() == name).unwrap();
        t.cell(c, p).success_rate
    };
    assert_eq!(
        (rate("overhanging_0.50", 0), rate("overhanging_0.50", 1)),
        (0.0, 1.0)
    );
    assert_eq!(
        (rate("obstacle_0.25", 0), rate("obstacle_0.25", 1)),
        (1.0, 0.0)
    );
    assert_eq!([0, 1, 2].map(|p| rate("combined_0.50", p)), [0.0, 0.0, 1.0]);
}

#[test]
fn the_teacher_is_at_least_as_good_as_both_baselines_everywhere() {
    let (t, _) = full_table();
    let mut better = 0;
    for c in 0..t.courses.len() {
        let [high, low, teacher] = [0, 1, 2].map(|p| t.cell(c, p).success_rate);
        assert!(
            teacher >= high && teacher >= low,
            "{}: teacher {teacher}, high {high}, low {low}",
            t.courses[c].name()
        );
        better += usize::from(teacher > high.max(low));
    }
    assert!(
        better >= 6,
        "the teacher beats both baselines on {better} cells"
    );
}

#[test]
fn failures_are_blocks_in_front_of_the_feature_not_falls() {
    let (t, cfg) = full_table();
    let start = cfg.courses.start().0 as f32;
    for cell in &t.cells {
        for e in &cell.episodes {
            assert_ne!(
                e.outcome,
                Outcome::Fell,
                "{}",
                t.courses[cell.course].name()
            );
            if e.outcome == Outcome::Timeout {
                // stopped with the trunk's front at the feature's near face
                let course = &t.courses[cell.course];
                let faces = feature_starts(course, cfg);
                let front = e.final_position.x + cfg.robot.half_extents().x;
                assert!(
                    faces.iter().any(|f| (front - f).abs() < 0.01),
                    "{} {}: stopped with its front at {front}, the features start at {faces:?}",
                    t.policies[cell.policy],
                    course.name()
                );
                assert!(e.progress < 1.0 && e.final_position.x > start);
                assert!(e.blocked_steps > 0 || e.trunk_contact_steps > 0);
            }
        }
    }
}

/// Where the features start along x (the obstacle's and the overhang's near faces).
fn feature_starts(spec: &CourseSpec, cfg: &EvalConfig) -> Vec<f32> {
    let c = courses::build(library(), &cfg.courses, spec).unwrap();
    [c.feature.obstacle, c.feature.overhang]
        .into_iter()
        .flatten()
        .map(|[min, _]| min.x)
        .collect()
}

#[test]
fn tables_are_identical_for_any_thread_count_and_change_with_the_seed() {
    let cfg = EvalConfig::default();
    let specs: Vec<CourseSpec> = ["overhanging", "obstacle", "combined"]
        .iter()
        .map(|k| CourseSpec::flat(k.parse().unwrap(), 0.45))
        .collect();
    let builder = CourseBuilder::new(library(), &cfg.courses).unwrap();
    let courses: Vec<Course> = specs.iter().map(|s| builder.build(s).unwrap()).collect();
    let policies = sources(&POLICIES, &cfg);
    let run = |threads: usize, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = pool.install(|| evaluate(&courses, &policies, &cfg, 4, seed, &|| {}).unwrap());
        report::json(&t, &cfg)
    };
    let one = run(1, 3);
    assert_eq!(one, run(2, 3));
    assert_eq!(one, run(3, 3));
    assert_ne!(one, run(2, 4), "another seed moves the starts");
}

#[test]
fn reports_hold_the_table() {
    let (t, cfg) = full_table();
    let dir = tempfile::tempdir().unwrap();
    let files = report::write(t, cfg, dir.path()).unwrap();
    assert_eq!(
        files.iter().map(|f| f.0.as_str()).collect::<Vec<_>>(),
        report::FILES
    );
    for (name, bytes) in &files {
        assert_eq!(
            std::fs::metadata(dir.path().join(name)).unwrap().len(),
            *bytes
        );
    }
    // markdown: one table per kind, a row per value, a column per policy
    let md = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
    for kind in ["## Overhanging", "## Obstacle", "## Combined"] {
        assert!(md.contains(kind), "{kind}");
    }
    let header = format!("| value | {} |", POLICIES.join(" | "));
    assert_eq!(md.matches(&header).count(), 3);
    let rows = md.lines().filter(|l| l.starts_with("| 0.")).count();
    assert_eq!(rows, t.courses.len());
    // csv: a line per cell whose success rate is the table's
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(lines.len(), t.cells.len());
    for (line, cell) in lines.iter().zip(&t.cells) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[4], t.policies[cell.policy]);
        assert_eq!(f[7].parse::<f64>().unwrap(), cell.success_rate);
    }
    // json: every episode
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("results.json")).unwrap())
            .unwrap();
    assert_eq!(json["cells"].as_array().unwrap().len(), t.cells.len());
    assert_eq!(json["cells"][0]["episodes"].as_array().unwrap().len(), 3);
    assert_eq!(json["config"]["robot"]["high_height"].as_f64(), Some(0.52));
    // heatmap: a panel per kind with one coloured cell per course and policy
    let img = image::open(dir.path().join("heatmap.png"))
        .unwrap()
        .to_rgb8();
    let (red, green) = img.pixels().fold((0, 0), |(r, g), p| {
        (
            r + usize::from(p.0 == [200, 40, 40]),
            g + usize::from(p.0 == [50, 160, 80]),
        )
    });
    let successes = t.cells.iter().filter(|c| c.success_rate == 1.0).count();
    let failures = t.cells.iter().filter(|c| c.success_rate == 0.0).count();
    assert!(green > 0 && red > 0);
    let ratio = green as f64 / red as f64;
    let expect = successes as f64 / failures as f64;
    assert!((ratio / expect - 1.0).abs() < 0.1, "{ratio} vs {expect}");
}

#[test]
fn walking_off_the_end_of_a_course_is_a_fall() {
    let cfg = EvalConfig::default();
    let course = courses::build(
        library(),
        &cfg.courses,
        &CourseSpec::flat(CourseKind::Obstacle, 0.05),
    )
    .unwrap();
    let world = World::new(&course.terrain).unwrap();
    let start = course.start.truncate();
    let trial = Trial {
        start,
        goal: start + Vec2::new(20.0, 0.0),
        seed: 1,
    };
    let high = policy::load("builtin:high", &cfg.observations).unwrap();
    let r = run_episode(
        &world,
        &cfg.robot,
        &cfg.observations,
        &cfg.episode,
        &trial,
        high.instance().unwrap().as_mut(),
    )
    .unwrap();
    assert_eq!(r.outcome, Outcome::Fell);
    let edge = course.terrain.extent().x;
    assert!((r.final_position.x - edge).abs() < 0.5, "{r:?}");
}

#[test]
fn unknown_policies_are_refused_with_the_accepted_names() {
    let cfg = EvalConfig::default();
    for spec in ["builtin:medium", "no/such/file.onnx"] {
        let e = policy::load(spec, &cfg.observations)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(spec) && e.contains("builtin:high"), "{e}");
    }
}

mod common;

#[test]
fn cli_eval_writes_the_reports_and_refuses_bad_input_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::run(
        &[
            "eval",
            "--policy",
            "builtin:high",
            "--policy",
            "builtin:low",
            "--courses",
            "obstacle",
            "--trials",
            "2",
            "--out",
            "res",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("| 0.25 | 100 % | 0 % |"), "{stdout}");
    for f in report::FILES {
        assert!(dir.path().join("res").join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(dir.path().join("res/results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 2);
    // the default config prints as RON that loads back
    let o = common::run(&["eval", "--print-config"], dir.path());
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        EvalConfig::from_ron(&text, "printed").unwrap(),
        EvalConfig::default()
    );
    std::fs::write(dir.path().join("bad.ron"), "(robot: (walk_speed: -1.0))").unwrap();
    std::fs::write(
        dir.path().join("corrupt.onnx"),
        b"\x08\x07garbage, not protobuf",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("bad2.ron"),
        text.replace("walk_speed: 0.8", "walk_speed: -1.0"),
    )
    .unwrap();
    for (args, says) in [
        (&["--policy", "builtin:medium"][..], "builtin:medium"),
        (&["--policy", "missing.onnx"][..], "missing.onnx"),
        (&["--policy", "corrupt.onnx"][..], "not a valid ONNX model"),
        (
            &["--policy", "builtin:high", "--courses", "stairs"][..],
            "stairs",
        ),
        (
            &["--policy", "builtin:high", "--trials", "0"][..],
            "--trials",
        ),
        (
            &["--policy", "builtin:high", "--config", "bad.ron"][..],
            "bad.ron",
        ),
        (
            &["--policy", "builtin:high", "--config", "bad2.ron"][..],
            "walk_speed",
        ),
        (&["--courses", "all"][..], "--policy"),
    ] {
        let mut a = vec!["eval"];
        a.extend(args);
        a.extend(["--out", "none"]);
        let o = common::run(&a, dir.path());
        assert!(!o.status.success(), "{a:?}");
        let e = common::stderr(&o);
        assert!(e.contains(says), "{a:?}: {e}");
        assert!(!dir.path().join("none").exists(), "{a:?}");
    }
}

#[path = "support/onnx_models.rs"]
mod onnx_models;

#[test]
fn an_onnx_model_sending_lows_command_gives_lows_table() {
    let cfg = EvalConfig::default();
    let r = &cfg.robot;
    let dir = tempfile::tempdir().unwrap();
    let command = [r.walk_speed, 0.0, 0.0, 0.0, 0.0, r.low_height];
    let path = onnx_models::write(
        dir.path(),
        "low.onnx",
        &onnx_models::constant(command, None),
    );
    let courses = grid_courses(&cfg);
    let policies = sources(&["builtin:low", path.to_str().unwrap()], &cfg);
    let t = evaluate(&courses, &policies, &cfg, 2, 5, &|| {}).unwrap();
    assert_eq!(t.policies[1], path.display().to_string());
    let mut passed = 0;
    for c in 0..t.courses.len() {
        let (low, onnx) = (t.cell(c, 0), t.cell(c, 1));
        assert_eq!(low.episodes, onnx.episodes, "{}", t.courses[c].name());
        assert_eq!(low.success_rate, onnx.success_rate);
        passed += low.successes;
    }
    assert!(passed > 0);
    // and the markdown columns agree
    let md = report::markdown(&t, &cfg);
    for line in md.lines().filter(|l| l.starts_with("| 0.")) {
        let f: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(f[2], f[3], "{line}");
    }
}

/// `eval --trials 18446744073709551615` used to panic with "capacity overflow": the episode
/// count (trials × courses × policies) is checked against its limit before any allocation.
#[test]
fn huge_trial_counts_are_refused_before_allocating() {
    let cfg = EvalConfig::default();
    let builder = CourseBuilder::new(library(), &cfg.courses).unwrap();
    let courses: Vec<Course> = courses::grid(&cfg.courses)[..2]
        .iter()
        .map(|s| builder.build(s).unwrap())
        .collect();
    let policies = sources(&POLICIES[..2], &cfg);
    let limit = terraingen::eval::table::MAX_EPISODES;
    for trials in [usize::MAX, limit / 4 + 1] {
        let e = evaluate(&courses, &policies, &cfg, trials, 1, &|| {}).expect_err("refused");
        let text = e.to_string();
        assert!(
            matches!(e, terraingen::Error::TooLarge { .. })
                && text.contains(&format!("trials = {trials}"))
                && text.contains("2 courses × 2 policies")
                && text.contains(&limit.to_string()),
            "{text}"
        );
    }
    let e = evaluate(&courses, &policies, &cfg, 0, 1, &|| {})
        .err()
        .unwrap();
    assert!(e.to_string().contains("trials"), "{e}");
}
