//! The evaluation harness end to end: the built-in policies on the benchmark courses behave
//! as the robot model's numbers say they must, tables are deterministic, and the reports
//! hold what the table holds.

#![cfg(feature = "eval")]

use std::sync::{Arc, OnceLock};

use glam::Vec2;
use terraingen::courses::{self, Course, CourseBuilder, CourseKind, CourseSpec};
use terraingen::eval::episode::{run_episode, Outcome, Trial, STOP_AHEAD};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::table::{trial, trial_spec};
use terraingen::eval::{evaluate, evaluate_specs, report, EvalConfig, Table, World};
use terraingen::TileLibrary;

fn library() -> &'static TileLibrary {
    static L: OnceLock<TileLibrary> = OnceLock::new();
    L.get_or_init(TileLibrary::default)
}

fn builder(cfg: &EvalConfig) -> CourseBuilder<'static> {
    CourseBuilder::new(library(), &cfg.courses).unwrap()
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
        let specs = courses::grid(&cfg.courses);
        let t = evaluate_specs(
            &builder(&cfg),
            &specs,
            &sources(&POLICIES, &cfg),
            &cfg,
            3,
            7,
            &|| {},
        )
        .unwrap();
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
        #[allow(unreachable_patterns)] // kinds beyond the paper's are not in its grid
        k => unreachable!("{k:?} is not in the paper's grid"),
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
            // every failure is a block: at a step on an obstacle, at a ceiling under an
            // overhang, never a plain timeout
            assert_ne!(e.outcome, Outcome::Timeout, "{e:?}");
            let course = &t.courses[cell.course];
            match (course.kind, e.outcome) {
                (CourseKind::Obstacle, o) => {
                    assert!(
                        matches!(o, Outcome::Success | Outcome::BlockedByStep),
                        "{o:?} {} {} {e:?}",
                        t.policies[cell.policy],
                        course.name()
                    )
                }
                (CourseKind::Overhanging, o) => {
                    assert!(
                        matches!(o, Outcome::Success | Outcome::BlockedByCeiling),
                        "{o:?}"
                    )
                }
                _ => {}
            }
            if e.outcome.timed_out() {
                // stopped with the trunk's front at the feature's near face, pressing into
                // it; or, touching nothing, at most STOP_AHEAD before it (the teacher stops
                // in front of what it cannot pass)
                let faces = feature_starts(course, cfg);
                let front = e.final_position.x + cfg.robot.half_extents().x;
                let touched = e.blocked_steps > 0 || e.trunk_contact_steps > 0;
                // a trunk turned by the start yaw touches with a corner first
                let corner = cfg.robot.half_extents().y * cfg.episode.start_yaw.sin();
                let touch = 0.01 + corner + cfg.robot.skin;
                let gap = if touched { touch } else { STOP_AHEAD + touch };
                assert!(
                    faces.iter().any(|f| front < f + 0.01 && front > f - gap),
                    "{} {}: stopped with its front at {front}, the features start at {faces:?}",
                    t.policies[cell.policy],
                    course.name()
                );
                assert!(e.progress < 1.0 && e.final_position.x > start);
                // only the teacher stops of its own accord, and only where it cannot pass
                if !touched {
                    assert_eq!(t.policies[cell.policy], "builtin:teacher");
                    assert_eq!(cell.feasible, Some(false), "{}", course.name());
                }
            }
        }
    }
}

/// The course of `spec`.
fn builder_course(spec: &CourseSpec, cfg: &EvalConfig) -> Course {
    courses::build(library(), &cfg.courses, spec).unwrap()
}

/// Where the features start along x (the obstacle's and the overhang's near faces).
fn feature_starts(spec: &CourseSpec, cfg: &EvalConfig) -> Vec<f32> {
    let c = builder_course(spec, cfg);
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
    let policies = sources(&POLICIES, &cfg);
    let run = |threads: usize, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = pool.install(|| {
            evaluate_specs(&builder, &specs, &policies, &cfg, 4, seed, &|| {}).unwrap()
        });
        report::json(&t, &cfg)
    };
    let one = run(1, 3);
    // built courses walk the same trials as specs on flat ground
    let courses: Vec<Course> = specs.iter().map(|s| builder.build(s).unwrap()).collect();
    let built = evaluate(&courses, &policies, &cfg, 4, 3, &|| {}).unwrap();
    assert_eq!(one, report::json(&built, &cfg));
    assert_eq!(one, run(2, 3));
    assert_eq!(one, run(3, 3));
    assert_ne!(one, run(2, 4), "another seed moves the starts");
    // rough courses, a new ground per trial built on whichever thread: the same too
    let rough: Vec<CourseSpec> = specs[1..]
        .iter()
        .map(|s| CourseSpec {
            background: courses::Background::Rough,
            seed: 5,
            ..*s
        })
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = pool
            .install(|| evaluate_specs(&builder, &rough, &policies, &cfg, 3, 3, &|| {}).unwrap());
        report::json(&t, &cfg)
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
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
        assert_eq!(f[5], t.policies[cell.policy]);
        assert_eq!(f[8].parse::<f64>().unwrap(), cell.success_rate);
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
    // two trials: 2 of 2 is 100 % with the interval [34, 100] %, 0 of 2 is [0, 66] %
    assert!(
        stdout.contains("| 0.25 | 100 [34–100] | 0 [0–66] |"),
        "{stdout}"
    );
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
    let specs = courses::grid(&cfg.courses);
    let policies = sources(&["builtin:low", path.to_str().unwrap()], &cfg);
    let b = builder(&cfg);
    let courses: Vec<Course> = specs.iter().map(|s| b.build(s).unwrap()).collect();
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
    let builder = builder(&cfg);
    let specs = &courses::grid(&cfg.courses)[..2];
    let policies = sources(&POLICIES[..2], &cfg);
    let limit = terraingen::eval::table::MAX_EPISODES;
    for trials in [usize::MAX, limit / 4 + 1] {
        let e = evaluate_specs(&builder, specs, &policies, &cfg, trials, 1, &|| {})
            .expect_err("refused");
        let text = e.to_string();
        assert!(
            matches!(e, terraingen::Error::TooLarge { .. })
                && text.contains(&format!("trials = {trials}"))
                && text.contains("2 courses × 2 policies")
                && text.contains(&limit.to_string()),
            "{text}"
        );
    }
    let e = evaluate_specs(&builder, specs, &policies, &cfg, 0, 1, &|| {})
        .err()
        .unwrap();
    assert!(e.to_string().contains("trials"), "{e}");
}

#[test]
fn trials_vary_from_their_documented_distributions() {
    let cfg = EvalConfig::default();
    let builder = builder(&cfg);
    let course = builder
        .build(&CourseSpec::flat(CourseKind::Obstacle, 0.2))
        .unwrap();
    let e = &cfg.episode;
    let trials: Vec<Trial> = (0..40).map(|t| trial(&course, e, 3, t)).collect();
    let nominal = course.start.truncate();
    for t in &trials {
        let offset = (t.start - nominal).y;
        assert!(offset.abs() <= e.start_jitter && (t.start - nominal).x.abs() < 1e-6);
        assert_eq!(t.goal - t.start, course.goal.truncate() - nominal);
        let v = e.variation(t.seed);
        assert!(v.yaw.abs() <= e.start_yaw);
        for f in [
            v.jitter.velocity_lag,
            v.jitter.attitude_lag,
            v.jitter.height_lag,
        ] {
            assert!((f - 1.0).abs() <= e.lag_jitter + 1e-6, "{f}");
        }
        assert!((v.jitter.max_speed - 1.0).abs() <= e.speed_jitter + 1e-6);
    }
    // the draws spread over their ranges and differ between trials
    let lags: Vec<f32> = trials
        .iter()
        .map(|t| e.variation(t.seed).jitter.height_lag)
        .collect();
    let (lo, hi) = lags
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo < 0.9 && hi > 1.1, "{lo} {hi}");
    let offsets: std::collections::BTreeSet<u32> =
        trials.iter().map(|t| t.start.y.to_bits()).collect();
    assert!(offsets.len() > 30);
    let seeds: std::collections::BTreeSet<u64> = trials.iter().map(|t| t.seed).collect();
    assert_eq!(seeds.len(), trials.len());
    // a rough course walks a new ground every trial, a flat one the same
    let flat = CourseSpec::flat(CourseKind::Obstacle, 0.2);
    assert_eq!(trial_spec(&flat, 0), trial_spec(&flat, 9));
    let rough = CourseSpec {
        background: courses::Background::Rough,
        seed: 4,
        ..flat
    };
    let grounds: std::collections::BTreeSet<u64> =
        (0..10).map(|t| trial_spec(&rough, t).seed).collect();
    assert_eq!(grounds.len(), 10);
    let a = builder.build(&trial_spec(&rough, 0)).unwrap();
    let b = builder.build(&trial_spec(&rough, 1)).unwrap();
    assert_ne!(a.terrain, b.terrain, "two trials, two grounds");
}

#[test]
fn cells_carry_intervals_outcomes_and_the_commands_used() {
    let (t, cfg) = full_table();
    for cell in &t.cells {
        assert_eq!(
            cell.outcomes.success + cell.outcomes.failures(),
            t.trials,
            "every episode counted once"
        );
        assert_eq!(cell.outcomes.success, cell.successes);
        let (lo, hi) = terraingen::eval::stats::wilson(cell.successes, t.trials, 1.96);
        assert_eq!((cell.ci_low, cell.ci_high), (lo, hi));
        assert!(lo <= cell.success_rate && cell.success_rate <= hi && hi - lo > 0.3);
        // the cell carries the feasibility rule's verdict on its course
        let course = builder_course(&t.courses[cell.course], cfg);
        assert_eq!(
            cell.feasible,
            terraingen::eval::feasibility::feasible(&course, &cfg.robot).feasible
        );
        assert!(
            cell.feasible.is_some(),
            "the paper's kinds have closed rules"
        );
        // High and Low command their one height throughout
        let h = cell.commands.height;
        match cell.policy {
            0 => assert!((h - cfg.robot.high_height).abs() < 1e-4, "{h}"),
            1 => assert!((h - cfg.robot.low_height).abs() < 1e-4, "{h}"),
            _ => assert!(h >= cfg.robot.height_range.0 && h <= cfg.robot.height_range.1),
        }
        if cell.policy < 2 {
            assert!(cell.commands.vx > 0.1);
            // the baselines send one command and never turn
            assert_eq!(cell.commands.yaw_rate, 0.0);
            assert_eq!(cell.commands.vy, 0.0);
        }
        for e in &cell.episodes {
            if e.outcome == Outcome::Success {
                assert!(e.time < cfg.episode.time_limit);
            }
        }
        if cell.successes > 0 {
            assert!(cell.mean_success_time.is_some());
        }
    }
    let json: serde_json::Value = serde_json::from_str(&report::json(t, cfg)).unwrap();
    assert_eq!(json["schema"], "terraingen.eval/2");
    // the commands per grid: a kind × policy entry each; the teacher crouches under the
    // overhangs, so its mean height there is below High's
    let by_kind = json["commands_by_kind"].as_array().unwrap();
    assert_eq!(by_kind.len(), 3 * POLICIES.len());
    let height = |kind: &str, policy: &str| {
        by_kind
            .iter()
            .find(|k| k["kind"] == kind && k["policy"] == policy)
            .unwrap()["commands"]["height"]
            .as_f64()
            .unwrap()
    };
    assert!(height("overhanging", "builtin:teacher") < height("overhanging", "builtin:high"));
    let summary = json["policy_summary"].as_array().unwrap();
    assert_eq!(summary.len(), POLICIES.len());
    // the baselines fail feasible cells their one height cannot pass; the teacher none
    for (p, s) in summary.iter().enumerate() {
        let failed = (0..t.courses.len())
            .map(|c| t.cell(c, p))
            .filter(|c| c.feasible == Some(true) && c.successes < t.trials)
            .count();
        assert_eq!(s["feasible_but_failed"].as_u64(), Some(failed as u64));
    }
    assert!(summary[0]["feasible_but_failed"].as_u64() > Some(0));
    assert_eq!(summary[2]["feasible_but_failed"].as_u64(), Some(0));
    let failures: u64 = ["fell", "blocked_by_step", "blocked_by_ceiling", "timeout"]
        .iter()
        .map(|k| summary[1]["outcomes"][k].as_u64().unwrap())
        .sum();
    let low_failed: usize = (0..t.courses.len())
        .map(|c| t.trials - t.cell(c, 1).successes)
        .sum();
    assert_eq!(failures as usize, low_failed);
}

/// On rough ground the decisive cells are graded (a trial's ground may lift or lower the
/// feature relative to the robot), but the paper's pattern holds by clear margins: High fails
/// under the 0.50 m overhang that Low passes, Low fails the 0.25 m obstacle that High climbs,
/// and only the teacher passes the combined course at 0.50 m.
#[test]
fn the_papers_pattern_holds_on_rough_ground_by_thresholds() {
    let cfg = EvalConfig::default();
    let specs: Vec<CourseSpec> = [
        (CourseKind::Overhanging, 0.5),
        (CourseKind::Obstacle, 0.25),
        (CourseKind::Combined, 0.5),
    ]
    .into_iter()
    .map(|(kind, value)| CourseSpec {
        background: courses::Background::Rough,
        seed: 11,
        ..CourseSpec::flat(kind, value)
    })
    .collect();
    let trials = 6;
    let t = evaluate_specs(
        &builder(&cfg),
        &specs,
        &sources(&POLICIES, &cfg),
        &cfg,
        trials,
        2,
        &|| {},
    )
    .unwrap();
    let rates: Vec<[f64; 3]> = (0..3)
        .map(|c| [0, 1, 2].map(|p| t.cell(c, p).success_rate))
        .collect();
    let [over, obstacle, combined] = [rates[0], rates[1], rates[2]];
    let msg = format!("rates (high, low, teacher) per course: {rates:?}");
    const PASS: f64 = 0.65;
    const FAIL: f64 = 0.35;
    assert!(over[0] <= FAIL && over[1] >= PASS, "{msg}");
    assert!(obstacle[0] >= PASS && obstacle[1] <= FAIL, "{msg}");
    assert!(
        combined[0] <= FAIL && combined[1] <= FAIL && combined[2] >= PASS,
        "{msg}"
    );
    for r in &rates {
        assert!(r[2] >= r[0].max(r[1]) - 1.0 / trials as f64, "{msg}");
    }
    // every failure is explained by a block, none is a fall or a plain timeout; what stops
    // High under the overhang is the ceiling, what stops Low at the obstacle a step
    for cell in &t.cells {
        let o = &cell.outcomes;
        assert_eq!(
            o.fell + o.timeout,
            0,
            "{}: {o:?}",
            t.courses[cell.course].name()
        );
    }
    assert_eq!(
        t.cell(0, 0).outcomes.blocked_by_ceiling,
        t.cell(0, 0).outcomes.failures()
    );
    assert_eq!(
        t.cell(1, 1).outcomes.blocked_by_step,
        t.cell(1, 1).outcomes.failures()
    );
}
