//! Evaluation harness speed: simulation steps per second and per core with each kind of
//! policy, and the wall time of the full success-rate table.
//!
//! `cargo bench --bench eval` prints three tables. Per-step rows give microseconds per step
//! (median over episodes) and steps per second on one core; each row's last column relates it
//! to the robot model's step alone (no observation, no policy) measured in the same run; a
//! second robot-step row times its worst case, every step refused against an obstacle. The
//! table rows time the full default table (every grid, [`DEFAULT_TRIALS`] trials per cell) on
//! the current rayon pool: each built-in alone, then high, low and teacher together, then with
//! the example-size ONNX student (untrained: it never arrives, and its episodes end at the
//! time limit, stuck or in a fall), and with `-- --large` also with the larger encoder
//! (about 1.2 ms in tract) whose head sends High's command, a stand-in for the cost of a
//! trained student; each with its policy steps and the wall time per step and thread as a
//! multiple of the robot step. A third table times the teacher's path search, from scratch
//! and with the course's lattice cached.
//!
//! `-- --large-only` runs only the per-step row of the large student and the table row with
//! it (for timing that row alone); the table rows also give the process's CPU seconds.
//!
//! `-- --batch-check` only checks whether tract runs the large student on a batch of N
//! episodes' inputs with the same bits per episode as one at a time (it does not: the
//! commands differ in the last bits from a batch of 2 on, so batching episodes would change
//! the reports), and prints the time per sample at each batch size.

#[path = "support/cpu.rs"]
mod cpu;
#[path = "../tests/support/onnx_models.rs"]
mod onnx_models;

use std::sync::Arc;
use std::time::Instant;

use terraingen::courses::{self, CourseBuilder, CourseKind, CourseSpec};
use terraingen::eval::episode::{run_episode, Trial};
use terraingen::eval::feasibility::{plan, plan_cached, PlanCache};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::table::DEFAULT_TRIALS;
use terraingen::eval::{evaluate, Command, EvalConfig, Robot, World};
use terraingen::TileLibrary;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    xs[xs.len() / 2]
}

/// Microseconds per step of `policy` over full 30 s episodes on `course` (median of `reps`).
fn per_step(
    world: &World,
    cfg: &EvalConfig,
    trial: &Trial,
    policy: &dyn PolicySource,
    reps: usize,
) -> f64 {
    let steps = cfg.episode.max_steps() as f64;
    let times = (0..reps)
        .map(|_| {
            let mut p = policy.instance().unwrap();
            let t = Instant::now();
            let r = run_episode(
                world,
                &cfg.robot,
                &cfg.observations,
                &cfg.episode,
                trial,
                p.as_mut(),
            )
            .unwrap();
            let n = (r.time * cfg.episode.policy_rate) as f64;
            t.elapsed().as_secs_f64() * 1e6 / n.max(1.0).min(steps)
        })
        .collect();
    median(times)
}

/// Microseconds per robot step alone (median of 5 full episodes) walking at 0.8 m/s from
/// `start`: at 0.52 m, or at 0.60 m with the yaw rate switching between ±1 rad/s every 0.4 s.
fn robot_step(world: &World, cfg: &EvalConfig, start: glam::Vec2, wiggle: bool) -> f64 {
    let times = (0..5)
        .map(|_| {
            let mut robot = Robot::spawn(&cfg.robot, world, start, 0.0).unwrap();
            let n = cfg.episode.max_steps();
            let t = Instant::now();
            for k in 0..n {
                let cmd = Command {
                    vx: 0.8,
                    yaw_rate: match (wiggle, (k / 20) % 2) {
                        (false, _) => 0.0,
                        (true, 0) => 1.0,
                        (true, _) => -1.0,
                    },
                    height: if wiggle { 0.60 } else { 0.52 },
                    ..Command::default()
                };
                robot.step(world, cmd, 1.0 / cfg.episode.policy_rate);
            }
            t.elapsed().as_secs_f64() * 1e6 / n as f64
        })
        .collect();
    median(times)
}

/// `--batch-check`: whether tract's plan for a batch of N gives each sample the bits the
/// batch-1 plan gives it, and the time per sample, for the large student.
fn batch_check() {
    use tract_onnx::prelude::*;
    let bytes = onnx_models::encode(&onnx_models::student_sized(2, 64, 128, 256));
    let plan = |b: usize| {
        tract_onnx::onnx()
            .model_for_read(&mut bytes.as_slice())
            .unwrap()
            .with_input_fact(0, f32::fact([b, 1, 32, 32, 32]).into())
            .unwrap()
            .with_input_fact(1, f32::fact([b, 19]).into())
            .unwrap()
            .with_input_fact(2, f32::fact([b, 256]).into())
            .unwrap()
            .into_optimized()
            .unwrap()
            .into_runnable()
            .unwrap()
    };
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let n = 16;
    let vox: Vec<Vec<f32>> = (0..n)
        .map(|_| {
            (0..32768)
                .map(|_| if rnd() < 0.2 { 1.0 } else { 0.0 })
                .collect()
        })
        .collect();
    let pro: Vec<Vec<f32>> = (0..n).map(|_| (0..19).map(|_| rnd()).collect()).collect();
    let hid: Vec<Vec<f32>> = (0..n)
        .map(|_| (0..256).map(|_| rnd() - 0.5).collect())
        .collect();
    let run = |p: &Arc<TypedSimplePlan>, idx: &[usize]| {
        let b = idx.len();
        let cat = |v: &Vec<Vec<f32>>| idx.iter().flat_map(|&i| v[i].clone()).collect::<Vec<f32>>();
        let inputs = tvec![
            Tensor::from_shape(&[b, 1, 32, 32, 32], &cat(&vox))
                .unwrap()
                .into(),
            Tensor::from_shape(&[b, 19], &cat(&pro)).unwrap().into(),
            Tensor::from_shape(&[b, 256], &cat(&hid)).unwrap().into(),
        ];
        let out = p.spawn().unwrap().run(inputs).unwrap();
        (
            out[0]
                .try_as_plain_ram()
                .unwrap()
                .as_slice::<f32>()
                .unwrap()
                .to_vec(),
            out[1]
                .try_as_plain_ram()
                .unwrap()
                .as_slice::<f32>()
                .unwrap()
                .to_vec(),
        )
    };
    let one = plan(1);
    let single: Vec<(Vec<f32>, Vec<f32>)> = (0..n).map(|i| run(&one, &[i])).collect();
    for b in [1usize, 2, 4, 8, 16] {
        let p = plan(b);
        let idx: Vec<usize> = (0..b).collect();
        let (c, h) = run(&p, &idx);
        let same = (0..b).all(|i| {
            c[i * 6..i * 6 + 6] == single[i].0[..] && h[i * 256..i * 256 + 256] == single[i].1[..]
        });
        let diff = (0..b)
            .flat_map(|i| (0..6).map(move |j| (i, j)))
            .map(|(i, j)| (c[i * 6 + j] - single[i].0[j]).abs())
            .fold(0f32, f32::max);
        let reps = 20;
        let t = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(run(&p, &idx));
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / (reps * b) as f64;
        println!(
            "batch {b}: bit-identical {same}, max |command diff| {diff:e}, {ms:.3} ms per sample"
        );
    }
}

fn main() {
    if std::env::args().any(|a| a == "--batch-check") {
        batch_check();
        return;
    }
    let library = TileLibrary::default();
    let cfg = EvalConfig::default();
    let builder = CourseBuilder::new(&library, &cfg.courses).unwrap();
    // a course every built-in policy fails, so every episode runs its full 30 s
    let course = builder
        .build(&CourseSpec::flat(CourseKind::Overhanging, 0.30))
        .unwrap();
    let world = World::new(&course.terrain).unwrap();
    let trial = Trial {
        start: course.start.truncate(),
        goal: course.goal.truncate(),
        seed: 1,
    };

    // baseline: the robot model's step alone
    let baseline = robot_step(&world, &cfg, trial.start, false);
    // the worst case: at full height, wiggling the yaw pressed against a 0.40 m obstacle its
    // legs cannot clear (every step refused and retreated by bisection)
    let obstacle = builder
        .build(&CourseSpec::flat(CourseKind::Obstacle, 0.40))
        .unwrap();
    let blocked = robot_step(
        &World::new(&obstacle.terrain).unwrap(),
        &cfg,
        obstacle.start.truncate(),
        true,
    );

    let dir = tempfile::tempdir().unwrap();
    let student = dir.path().join("student.onnx");
    std::fs::write(&student, onnx_models::encode(&onnx_models::student(1))).unwrap();
    let student = student.display().to_string();
    // a larger encoder (64 and 128 channels, GRU 256: about 14 M multiply-adds), for the cost
    // of a paper-sized student
    let large = dir.path().join("large.onnx");
    let model = onnx_models::student_sized(2, 64, 128, 256);
    std::fs::write(&large, onnx_models::encode(&model)).unwrap();
    let large = large.display().to_string();
    let only_large = std::env::args().any(|a| a == "--large-only");
    let mut rows: Vec<(String, f64)> = vec![
        ("robot step alone (baseline)".into(), baseline),
        (
            "robot step alone, yaw wiggle at 0.60 m against a 0.40 m obstacle".into(),
            blocked,
        ),
    ];
    for (name, spec, reps) in [
        ("builtin:high", "builtin:high", 7),
        ("builtin:low", "builtin:low", 7),
        ("builtin:teacher", "builtin:teacher", 5),
        (
            "ONNX conv3d + GRU student (noisy voxels + proprio)",
            student.as_str(),
            3,
        ),
        (
            "ONNX large conv3d + GRU student (64/128 channels, GRU 256)",
            large.as_str(),
            3,
        ),
    ] {
        if only_large && spec != large.as_str() {
            continue;
        }
        let p = policy::load(spec, &cfg.observations).unwrap();
        rows.push((
            name.into(),
            per_step(&world, &cfg, &trial, p.as_ref(), reps),
        ));
    }
    println!("| per step (one core) | µs / step | steps / s | × robot step |");
    println!("| --- | --- | --- | --- |");
    for (name, us) in &rows {
        println!(
            "| {name} | {us:.1} | {:.0} | {:.1} |",
            1e6 / us,
            us / baseline
        );
    }

    if !only_large {
        // the teacher's path search: from scratch, and through a cache that holds the
        // course's lattice already (every trial after the first of a straight course)
        let fresh = median(
            (0..3)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(plan(&world, &cfg.robot, trial.start, trial.goal));
                    t.elapsed().as_secs_f64() * 1e6
                })
                .collect(),
        );
        let cache = PlanCache::new(1);
        plan_cached(&world, &cfg.robot, trial.start, trial.goal, &cache);
        let shifted = (
            trial.start + glam::Vec2::Y * 0.3,
            trial.goal + glam::Vec2::Y * 0.3,
        );
        let cached = median(
            (0..5)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(plan_cached(
                        &world, &cfg.robot, shifted.0, shifted.1, &cache,
                    ));
                    t.elapsed().as_secs_f64() * 1e6
                })
                .collect(),
        );
        println!();
        println!("| teacher's plan (one core) | µs / plan | × robot step |");
        println!("| --- | --- | --- |");
        for (name, us) in [
            ("from scratch (first trial of a course)", fresh),
            ("lattice cached (the other trials)", cached),
        ] {
            println!("| {name} | {us:.0} | {:.0} |", us / baseline);
        }
    }

    // the full default table: every grid × high, low, teacher + a student × default trials,
    // each policy alone, then together
    let all = courses::all(&cfg.courses);
    let courses: Vec<_> = all.iter().map(|s| builder.build(s).unwrap()).collect();
    let paper = courses.iter().filter(|c| c.spec.kind.is_paper()).count();
    let trials = DEFAULT_TRIALS;
    let threads = rayon::current_num_threads();
    // the stand-in for a trained student's cost: the large encoder driving like High
    let high = Command {
        vx: cfg.robot.walk_speed,
        height: cfg.robot.high_height,
        ..Command::default()
    };
    let driving = dir.path().join("driving.onnx");
    let model = onnx_models::student_sending(2, 64, 128, 256, high.to_array());
    std::fs::write(&driving, onnx_models::encode(&model)).unwrap();
    let driving = driving.display().to_string();
    let large_too = only_large || std::env::args().any(|a| a == "--large");
    let mut cases: Vec<(&str, Vec<&str>)> = vec![
        ("builtin:high alone", vec!["builtin:high"]),
        ("builtin:low alone", vec!["builtin:low"]),
        ("builtin:teacher alone", vec!["builtin:teacher"]),
    ];
    let builtins = ["builtin:high", "builtin:low", "builtin:teacher"];
    cases.push(("high, low, teacher", builtins.to_vec()));
    cases.push((
        "high, low, teacher + conv3d + GRU student",
        builtins.iter().copied().chain([student.as_str()]).collect(),
    ));
    if only_large {
        cases.clear();
    }
    if large_too {
        cases.push((
            "high, low, teacher + large student driving like High",
            builtins.iter().copied().chain([driving.as_str()]).collect(),
        ));
    }
    println!();
    println!(
        "| full table, {} courses ({paper} the paper's), {trials} trials, stuck rule {} s | \
         episodes | policy steps | threads | wall s | CPU s | µs / step × threads | × robot step |",
        courses.len(),
        cfg.episode.stuck_time
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for (name, specs) in cases {
        let policies: Vec<Arc<dyn PolicySource>> = specs
            .iter()
            .map(|p| policy::load(p, &cfg.observations).unwrap())
            .collect();
        let (t, cpu) = (Instant::now(), cpu::process_cpu_s());
        let table = evaluate(&courses, &policies, &cfg, trials, 0, &|| {}).unwrap();
        let wall = t.elapsed().as_secs_f64();
        let cpu = cpu::process_cpu_s()
            .zip(cpu)
            .map_or("?".into(), |(b, a)| format!("{:.1}", b - a));
        let episodes = table.cells.len() * table.trials;
        let steps: f64 = table
            .cells
            .iter()
            .flat_map(|c| &c.episodes)
            .map(|e| (e.time * cfg.episode.policy_rate).round() as f64)
            .sum();
        let per = wall * threads as f64 * 1e6 / steps.max(1.0);
        println!(
            "| {name} | {episodes} | {steps:.0} | {threads} | {wall:.1} | {cpu} | {per:.1} | {:.1} |",
            per / baseline
        );
    }
}
