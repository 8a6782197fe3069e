//! The vectorised environment (`eval::env::VecEnv`): eval's episodes replayed through it
//! give eval's results, outputs do not depend on the thread count, autoreset starts fresh
//! episodes, the reward is the documented sum of its terms, and hostile input is refused.

#![cfg(feature = "eval")]

use std::sync::OnceLock;

use terraingen::courses::{Background, CourseBuilder, CourseKind, CourseSpec};
use terraingen::eval::env::{
    outcome_code, Buffers, EnvConfig, ObsKind, RewardConfig, Source, TrainingConfig, VecEnv,
    RUNNING, TERMS,
};
use terraingen::eval::episode::EpisodeResult;
use terraingen::eval::{evaluate_specs, policy, EvalConfig};
use terraingen::{Error, TileLibrary};

fn library() -> &'static TileLibrary {
    static L: OnceLock<TileLibrary> = OnceLock::new();
    L.get_or_init(TileLibrary::default)
}

/// A few courses of different kinds, one on a rough background (a new ground per trial).
fn specs() -> Vec<CourseSpec> {
    vec![
        CourseSpec::flat(CourseKind::Overhanging, 0.45),
        CourseSpec::flat(CourseKind::Obstacle, 0.2),
        CourseSpec::flat(CourseKind::Combined, 0.6),
        CourseSpec::flat(CourseKind::Obstacle, 0.1).on(Background::Rough, 5),
    ]
}

/// Drives one env per course until every env has finished `trials` episodes; `act` gives
/// the command of env `i` from the buffers. Returns the results by course and trial.
fn replay(
    cfg: EnvConfig,
    specs: &[CourseSpec],
    seed: u64,
    trials: usize,
    act: &dyn Fn(&VecEnv, &Buffers, usize) -> [f32; 6],
) -> Vec<Vec<EpisodeResult>> {
    let n = specs.len();
    let source = Source::Courses {
        specs: specs.to_vec(),
        seed,
    };
    let mut env = VecEnv::new(library(), cfg, source, n).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let mut results: Vec<Vec<EpisodeResult>> = vec![Vec::new(); n];
    let mut actions = vec![0.0f32; 6 * n];
    while results.iter().any(|r| r.len() < trials) {
        for i in 0..n {
            actions[6 * i..6 * i + 6].copy_from_slice(&act(&env, &buf, i));
        }
        env.step(&actions, &mut buf.outputs()).unwrap();
        for (i, r) in results.iter_mut().enumerate() {
            if buf.outcome[i] != RUNNING {
                let last = env.last_result(i).unwrap().clone();
                assert_eq!(buf.outcome[i], outcome_code(last.outcome));
                assert_eq!(buf.time[i], last.time);
                assert_eq!(buf.progress[i], last.progress);
                r.push(last);
            }
        }
    }
    results
}

#[test]
fn eval_cells_replayed_through_the_env_give_evals_results() {
    let specs = specs();
    let eval = EvalConfig::default();
    let (trials, seed) = (2, 11);
    let names = ["builtin:high", "builtin:low", "builtin:teacher"];
    let policies: Vec<_> = names
        .iter()
        .map(|p| policy::load(p, &eval.observations).unwrap())
        .collect();
    let builder = CourseBuilder::new(library(), &eval.courses).unwrap();
    let table = evaluate_specs(&builder, &specs, &policies, &eval, trials, seed, &|| {}).unwrap();
    let r = &eval.robot;
    for (p, name) in names.iter().enumerate() {
        let teacher = *name == "builtin:teacher";
        let cfg = EnvConfig {
            eval: eval.clone(),
            teacher,
            observe: vec![ObsKind::Proprio],
            ..EnvConfig::default()
        };
        let height = if p == 0 { r.high_height } else { r.low_height };
        let constant = [r.walk_speed, 0.0, 0.0, 0.0, 0.0, height];
        let got = replay(cfg, &specs, seed, trials, &|_, buf, i| {
            if teacher {
                buf.teacher[6 * i..6 * i + 6].try_into().unwrap()
            } else {
                constant
            }
        });
        for (c, per_course) in got.iter().enumerate() {
            let cell = table.cell(c, p);
            assert!(per_course.len() >= trials);
            for (t, got) in per_course.iter().take(trials).enumerate() {
                assert_eq!(
                    got,
                    &cell.episodes[t],
                    "{name} on {} trial {t}",
                    specs[c].name()
                );
            }
        }
    }
    // the replay is not vacuous: the cells differ between policies
    let outcomes = |p| -> Vec<usize> {
        (0..specs.len())
            .map(|c| table.cell(c, p).successes)
            .collect()
    };
    assert_ne!(outcomes(0), outcomes(1));
}

/// Every output of `steps` batched steps of a training env with noisy voxels, rays, height
/// scan and proprio, the teacher and the privileged rays, as bytes.
fn run_bytes(steps: usize) -> Vec<u8> {
    let mut eval = EvalConfig::default();
    eval.episode.time_limit = 1.0;
    let cfg = EnvConfig {
        eval,
        observe: ObsKind::ALL.to_vec(),
        teacher: true,
        privileged_rays: true,
        ..EnvConfig::default()
    };
    let source = Source::Training(TrainingConfig {
        seed: 4,
        grid: (4, 3),
        levels: 3,
        ..TrainingConfig::default()
    });
    let n = 3;
    let mut env = VecEnv::new(library(), cfg, source, n).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let mut bytes = Vec::new();
    let f = |v: &[f32], b: &mut Vec<u8>| b.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    for s in 0..steps {
        // mixed commands: the teacher's for env 0, wiggles for the others
        let mut a = vec![0.0f32; 6 * n];
        a[..6].copy_from_slice(&buf.teacher[..6]);
        for i in 1..n {
            let w = ((s * (i + 1)) as f32 * 0.1).sin();
            a[6 * i..6 * i + 6].copy_from_slice(&[0.8, 0.3 * w, w, 0.1 * w, -0.1 * w, 0.45]);
        }
        env.step(&a, &mut buf.outputs()).unwrap();
        for v in buf.obs.iter().chain(&buf.final_obs) {
            f(v, &mut bytes);
        }
        for v in [
            &buf.reward,
            &buf.terms,
            &buf.progress,
            &buf.time,
            &buf.teacher,
        ] {
            f(v, &mut bytes);
        }
        f(&buf.privileged_rays, &mut bytes);
        bytes.extend(buf.outcome.iter().map(|&o| o as u8));
        bytes.extend(
            buf.terminated
                .iter()
                .chain(&buf.truncated)
                .map(|&b| b as u8),
        );
    }
    bytes
}

#[test]
fn outputs_are_byte_identical_on_one_and_two_threads() {
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_bytes(120))
    };
    let one = on(1);
    assert!(one.len() > 1_000_000, "voxels included");
    assert!(one == on(2), "outputs differ between 1 and 2 threads");
}

#[test]
fn autoreset_starts_fresh_episodes_and_rewards_sum_their_terms() {
    let mut eval = EvalConfig::default();
    eval.episode.time_limit = 0.4; // 20 steps
    let rewards = RewardConfig {
        collision: 0.0,
        ..RewardConfig::default()
    };
    let cfg = EnvConfig {
        eval: eval.clone(),
        rewards: rewards.clone(),
        observe: vec![ObsKind::Proprio, ObsKind::Rays],
        ..EnvConfig::default()
    };
    let source = Source::Training(TrainingConfig {
        seed: 9,
        grid: (4, 3),
        ..TrainingConfig::default()
    });
    let n = 2;
    let mut env = VecEnv::new(library(), cfg, source, n).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let first: Vec<_> = (0..n).map(|i| env.terrain(i).unwrap().seed).collect();
    assert_ne!(first[0], first[1], "every env its own terrain");
    let proprio = 19;
    let time_left = |buf: &Buffers, i: usize| buf.obs[1][proprio * i + 12];
    assert_eq!(time_left(&buf, 0), 1.0);
    let mut ended = vec![false; n];
    let mut since = vec![0; n];
    for step in 0..20 {
        let a = [0.6, 0.0, 0.0, 0.0, 0.0, 0.5].repeat(n);
        env.step(&a, &mut buf.outputs()).unwrap();
        if step == 0 {
            // a command change from standing: the smoothness term is negative
            assert!(buf.terms[5] < 0.0);
        }
        for i in 0..n {
            let t = &buf.terms[6 * i..6 * i + 6];
            let sum = t.iter().fold(0.0f32, |s, &x| s + x);
            assert_eq!(buf.reward[i], sum, "reward = sum of {TERMS:?}");
            assert_eq!(t[4], 0.0, "collision weight 0 turns the term off");
            if buf.outcome[i] == RUNNING {
                assert!(!buf.terminated[i] && !buf.truncated[i]);
                assert_eq!(env.episode(i).unwrap().steps_taken(), step + 1 - since[i]);
                continue;
            }
            let last = env.last_result(i).unwrap();
            since[i] = step + 1;
            ended[i] = true;
            assert_eq!(buf.outcome[i], outcome_code(last.outcome));
            assert_eq!(buf.terminated[i], !last.outcome.timed_out());
            assert_eq!(buf.truncated[i], last.outcome.timed_out());
            assert_eq!(since[i] - 1 == 19, last.outcome.timed_out());
            // fresh episode: new terrain, time reset, the old one's last observation kept
            assert_ne!(env.terrain(i).unwrap().seed, first[i]);
            assert_eq!(env.origin(i).unwrap().0, None);
            assert_eq!(env.episode(i).unwrap().steps_taken(), 0);
            assert_eq!(time_left(&buf, i), 1.0);
            let final_time_left = buf.final_obs[1][proprio * i + 12];
            assert!((final_time_left - (1.0 - last.time / 0.4)).abs() < 1e-5);
            assert_ne!(
                buf.final_obs[2][128 * i..128 * (i + 1)],
                buf.obs[2][128 * i..128 * (i + 1)]
            );
        }
    }
    assert!(
        ended.iter().all(|&e| e),
        "every episode ends within its 20 steps"
    );
}

#[test]
fn progress_terms_add_up_to_the_distance_gained() {
    let mut eval = EvalConfig::default();
    eval.episode.time_limit = 2.0;
    let cfg = EnvConfig {
        eval,
        rewards: RewardConfig {
            progress: 2.0,
            ..RewardConfig::default()
        },
        observe: vec![ObsKind::Proprio],
        ..EnvConfig::default()
    };
    let source = Source::Courses {
        specs: vec![CourseSpec::flat(CourseKind::Obstacle, 0.3)],
        seed: 1,
    };
    let mut env = VecEnv::new(library(), cfg, source, 1).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let d0 = env.episode(0).unwrap().distance_to_goal();
    let mut sum = 0.0f64;
    let mut d_end = d0;
    for _ in 0..60 {
        env.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.52], &mut buf.outputs())
            .unwrap();
        sum += f64::from(buf.terms[0]);
        d_end = env.episode(0).unwrap().distance_to_goal();
    }
    assert!(d0 - d_end > 0.3, "walked towards the goal: {d0} -> {d_end}");
    let expected = 2.0 * f64::from(d0 - d_end);
    assert!((sum - expected).abs() < 1e-4, "{sum} vs {expected}");
}

#[test]
fn hostile_input_is_refused_with_typed_errors() {
    let source = || Source::Courses {
        specs: vec![CourseSpec::flat(CourseKind::Overhanging, 0.5)],
        seed: 0,
    };
    let cfg = EnvConfig::default();
    // env counts: 0 and huge, before allocating
    assert!(matches!(
        VecEnv::new(library(), cfg.clone(), source(), 0),
        Err(Error::Config { .. })
    ));
    assert!(matches!(
        VecEnv::new(library(), cfg.clone(), source(), usize::MAX),
        Err(Error::TooLarge { .. })
    ));
    // rewards: negative, non-finite, unknown fields
    for bad in [-1.0, f32::NAN, f32::INFINITY] {
        let c = EnvConfig {
            rewards: RewardConfig {
                fall: bad,
                ..RewardConfig::default()
            },
            ..cfg.clone()
        };
        let e = VecEnv::new(library(), c, source(), 1).unwrap_err();
        assert!(e.to_string().contains("rewards.fall"), "{e}");
    }
    assert!(ron::from_str::<RewardConfig>("(progres: 1.0)").is_err());
    assert!(ron::from_str::<EnvConfig>("(teacher: true, extra: 1)").is_err());
    // training grid out of range
    let t = Source::Training(TrainingConfig {
        grid: (1, 3),
        ..TrainingConfig::default()
    });
    assert!(VecEnv::new(library(), cfg.clone(), t, 1).is_err());
    let mut env = VecEnv::new(library(), cfg, source(), 2).unwrap();
    let mut buf = Buffers::new(&env);
    let ok = [0.5, 0.0, 0.0, 0.0, 0.0, 0.5].repeat(2);
    // stepping before a reset
    assert!(env.step(&ok, &mut buf.outputs()).is_err());
    env.reset(Some(3), &mut buf.outputs()).unwrap();
    let before = buf.obs.clone();
    // wrong action count
    let e = env.step(&ok[..6], &mut buf.outputs()).unwrap_err();
    assert!(e.to_string().contains("12 values"), "{e}");
    // non-finite actions name the env
    let mut nan = ok.clone();
    nan[9] = f32::NAN;
    let e = env.step(&nan, &mut buf.outputs()).unwrap_err();
    assert!(e.to_string().contains("env 1"), "{e}");
    // a buffer of the wrong length is named
    let mut short = vec![0.0f32; 1];
    let mut out = buf.outputs();
    out.reward = &mut short;
    let e = env.step(&ok, &mut out).unwrap_err();
    assert!(e.to_string().contains("outputs.reward"), "{e}");
    // nothing changed
    assert_eq!(buf.obs, before);
    assert_eq!(env.episode(0).unwrap().steps_taken(), 0);
    // out-of-range but finite commands are clamped, as in eval
    let huge = [100.0, -100.0, 100.0, 100.0, -100.0, 100.0].repeat(2);
    env.step(&huge, &mut buf.outputs()).unwrap();
    let c = env.episode(0).unwrap().state().command;
    let (lo, hi) = env.action_bounds();
    assert!(c.vx <= hi[0] * 1.1 + 1e-6 && c.vy >= lo[1] * 1.1 - 1e-6);
    assert_eq!(c.height, env.config().eval.robot.height_range.1);
}

/// The (terrain seed, start, goal, trial seed) of every episode each of `n` training envs
/// starts in `steps` steps (10-step episodes), with `k` episodes per terrain.
fn training_episodes(k: usize, n: usize, steps: usize) -> Vec<Vec<(u64, [f32; 4], u64)>> {
    let mut eval = EvalConfig::default();
    eval.episode.time_limit = 0.2;
    let cfg = EnvConfig {
        eval,
        ..EnvConfig::default()
    };
    let source = Source::Training(TrainingConfig {
        seed: 21,
        grid: (4, 3),
        levels: 3,
        episodes_per_terrain: k,
        ..TrainingConfig::default()
    });
    let mut env = VecEnv::new(library(), cfg, source, n).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let record = |env: &VecEnv, i: usize| {
        let t = env.episode(i).unwrap().trial();
        let key = [t.start.x, t.start.y, t.goal.x, t.goal.y];
        (env.terrain(i).unwrap().seed, key, t.seed)
    };
    let mut seen: Vec<Vec<_>> = (0..n).map(|i| vec![record(&env, i)]).collect();
    for s in 0..steps {
        let w = (s as f32 * 0.3).sin();
        let a = [0.8, 0.2 * w, w, 0.0, 0.0, 0.45].repeat(n);
        env.step(&a, &mut buf.outputs()).unwrap();
        for (i, seen) in seen.iter_mut().enumerate() {
            if buf.outcome[i] != RUNNING {
                seen.push(record(&env, i));
            }
        }
    }
    seen
}

/// With `episodes_per_terrain` K = 3, a terrain serves 3 episodes in a row, the first of each
/// block is the K = 1 episode of the block's number (same terrain, start, goal and trial
/// seed), the later ones walk the same terrain with their own trial seeds (and other sites
/// where the draw found some), blocks get new terrains, and all of it is the same on one and
/// two threads; K = 0 is refused.
#[test]
fn a_terrain_serves_episodes_per_terrain_episodes_in_a_row() {
    let on = |threads, k| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| training_episodes(k, 2, 70))
    };
    let (k1, k3) = (on(2, 1), on(1, 3));
    assert_eq!(k3, on(2, 3), "episodes differ between 1 and 2 threads");
    let mut moved = 0;
    for (one, three) in k1.iter().zip(&k3) {
        assert!(three.len() >= 6, "{} episodes", three.len());
        for (j, e) in three.iter().enumerate() {
            let first = &three[j - j % 3];
            assert_eq!(e.0, first.0, "episode {j}: the block's terrain");
            if j % 3 == 0 {
                if let Some(b) = one.get(j / 3) {
                    assert_eq!(e, b, "episode {j}: K = 1's episode {}", j / 3);
                }
                if j >= 3 {
                    assert_ne!(e.0, three[j - 3].0, "episode {j}: a new terrain");
                }
            } else {
                assert_ne!(e.2, first.2, "episode {j}: its own trial seed");
                moved += usize::from(e.1 != first.1);
            }
        }
    }
    assert!(moved > 0, "no later episode walked between other sites");
    let bad = Source::Training(TrainingConfig {
        episodes_per_terrain: 0,
        ..TrainingConfig::default()
    });
    let e = VecEnv::new(library(), EnvConfig::default(), bad, 1).unwrap_err();
    assert!(e.to_string().contains("episodes_per_terrain"), "{e}");
}

/// `terrains.overhangs` sets how the training terrains' overhangs are drawn: none at density
/// 0, many at density 30 with every clearance in the configured range (one level: the full
/// range); `Some(default)` gives the same episodes as `None`; a bad value names its full path.
#[test]
fn training_terrains_take_their_overhang_config() {
    use terraingen::overhangs::OverhangConfig;
    let run = |overhangs: Option<OverhangConfig>| {
        let overhangs = overhangs.map(Box::new);
        let source = Source::Training(TrainingConfig {
            seed: 5,
            grid: (6, 4),
            overhangs,
            ..TrainingConfig::default()
        });
        let n = 4;
        let mut env = VecEnv::new(library(), EnvConfig::default(), source, n).unwrap();
        let mut buf = Buffers::new(&env);
        env.reset(None, &mut buf.outputs()).unwrap();
        (0..n)
            .map(|i| {
                let t = env.terrain(i).unwrap();
                let c: Vec<f32> = t.overhangs().iter().map(|o| o.clearance).collect();
                (t.seed, env.episode(i).unwrap().trial().start, c)
            })
            .collect::<Vec<_>>()
    };
    let none = run(Some(OverhangConfig {
        density: 0.0,
        ..OverhangConfig::default()
    }));
    assert!(none.iter().all(|(_, _, c)| c.is_empty()), "{none:?}");
    let dense = run(Some(OverhangConfig {
        density: 30.0,
        clearance: (0.4, 0.5),
        ..OverhangConfig::default()
    }));
    let count: usize = dense.iter().map(|(_, _, c)| c.len()).sum();
    assert!(count >= 8, "only {count} overhangs on 4 dense terrains");
    for c in dense.iter().flat_map(|(_, _, c)| c) {
        assert!((0.4 - 1e-4..=0.5 + 1e-4).contains(c), "clearance {c}");
    }
    assert_eq!(run(Some(OverhangConfig::default())), run(None));
    let bad = Source::Training(TrainingConfig {
        overhangs: Some(Box::new(OverhangConfig {
            density: f64::NAN,
            ..OverhangConfig::default()
        })),
        ..TrainingConfig::default()
    });
    let e = VecEnv::new(library(), EnvConfig::default(), bad, 1).unwrap_err();
    assert!(e.to_string().contains("terrains.overhangs.density"), "{e}");
}

/// With one episode per terrain (the default) every training episode walks from the first
/// spawn site to the first goal site of its terrain as `find_sites` lists them (the env
/// searches with the lazy `first_sites`, which must agree), on every level.
#[test]
fn one_episode_per_terrain_walks_find_sites_first_spawn_to_first_goal() {
    let mut eval = EvalConfig::default();
    eval.episode.time_limit = 0.2;
    let cfg = EnvConfig {
        eval,
        ..EnvConfig::default()
    };
    let tc = TrainingConfig {
        seed: 33,
        grid: (5, 3),
        tile_size: 1.5,
        levels: 4,
        ..TrainingConfig::default()
    };
    let sites = tc.config().sites;
    let n = 3;
    let mut env = VecEnv::new(library(), cfg, Source::Training(tc), n).unwrap();
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).unwrap();
    let mut checked = 0;
    let mut check = |env: &VecEnv, i: usize| {
        let all = terraingen::find_sites(env.terrain(i).unwrap(), &sites).unwrap();
        let t = env.episode(i).unwrap().trial();
        assert_eq!(t.start, all.spawns[0].truncate(), "env {i}: start");
        assert_eq!(t.goal, all.goals[0].truncate(), "env {i}: goal");
        checked += 1;
    };
    (0..n).for_each(|i| check(&env, i));
    for s in 0..60 {
        let w = (s as f32 * 0.3).sin();
        let a = [0.8, 0.2 * w, w, 0.0, 0.0, 0.45].repeat(n);
        env.step(&a, &mut buf.outputs()).unwrap();
        for i in 0..n {
            if buf.outcome[i] != RUNNING {
                check(&env, i);
            }
        }
    }
    assert!(checked >= 4 * n, "{checked} episodes checked");
}
