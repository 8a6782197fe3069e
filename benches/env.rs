//! Benchmark table: `eval::env::VecEnv` steps per second at 64 envs on random training
//! terrains (6 × 4 tiles with overhangs, a new terrain per episode), with proprio + rays and
//! with noisy 32³ voxels + proprio, against the bare robot step (`Robot::step` alone, one
//! core) measured in the same run, in rounds interleaved with the env's steps (so that both
//! see the same machine load).
//!
//! Run with `cargo bench --bench env` (add `-- --quick` for fewer steps). Columns: env steps
//! per second of wall time on a 1-thread pool and on the current rayon pool (all cores),
//! microseconds of wall time per env step, that time × the threads over the bare robot step
//! of the same rounds (the cost of one env step in robot steps: observation, reward,
//! bookkeeping and resets included; on a loaded machine the threads share fewer cores, which
//! inflates it), and the episodes that ended (and were reset, each with a new terrain) during
//! the run. Above the table: a training reset's parts (WFC generation, the site search as
//! `find_sites` and as `first_sites`, what the env uses with one episode per terrain, and the
//! rapier world), a whole `VecEnv::reset` per env (new terrain; kept terrain) with the
//! terrains generated per reset, each in milliseconds and in bare robot steps; one ray scan by
//! each path, also from the robots' states on their way; and a bare robot step followed by a
//! scan (each world in turn, as the env steps), in bare robot steps.

use std::hint::black_box;
use std::time::Instant;

use terraingen::eval::env::{Arena, Buffers, EnvConfig, ObsKind, Source, TrainingConfig, VecEnv};
use terraingen::eval::observe::rays::{self, RayConfig};
use terraingen::eval::{Command, Robot, World};
use terraingen::sites::first_sites;
use terraingen::{find_sites, Generator, TileLibrary};

const ENVS: usize = 64;

/// Batched steps per round of [`env_rate`] (each round followed by as many bare steps).
const ROUND: usize = 50;

/// Seconds per env step of `steps` batched steps of a fresh env observing `observe` (on
/// `pool` if given), seconds per bare robot step of `bare`'s rounds interleaved with them,
/// and the episodes that ended.
fn env_rate(
    library: &TileLibrary,
    observe: Vec<ObsKind>,
    episodes_per_terrain: usize,
    steps: usize,
    pool: Option<&rayon::ThreadPool>,
    bare: &mut Bare,
) -> (f64, f64, usize) {
    let cfg = EnvConfig {
        observe,
        ..EnvConfig::default()
    };
    let source = Source::Training(TrainingConfig {
        seed: 1,
        episodes_per_terrain,
        ..TrainingConfig::default()
    });
    let mut env = VecEnv::new(library, cfg, source, ENVS).expect("env");
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).expect("reset");
    let mut actions = vec![0.0f32; 6 * ENVS];
    let mut resets = 0;
    let (mut t_env, mut t_bare) = (0.0, 0.0);
    bare.restart();
    for r in 0..steps.div_ceil(ROUND) {
        let n = ROUND.min(steps - r * ROUND);
        let mut round = || {
            let t = Instant::now();
            for s in r * ROUND..r * ROUND + n {
                for (i, a) in actions.chunks_mut(6).enumerate() {
                    a.copy_from_slice(&command(s, i).to_array());
                }
                env.step(&actions, &mut buf.outputs()).expect("step");
                resets += buf.outcome.iter().filter(|&&o| o >= 0).count();
                black_box(&buf.reward);
            }
            t.elapsed().as_secs_f64()
        };
        t_env += match pool {
            Some(p) => p.install(round),
            None => round(),
        };
        t_bare += bare.steps(r * ROUND, n);
    }
    let n = (steps * ENVS) as f64;
    (t_env / n, t_bare / n, resets)
}

/// The command env `i` gets at step `s` (the env rows and the bare robots alike).
fn command(s: usize, i: usize) -> Command {
    let w = ((s + 7 * i) as f32 * 0.05).sin();
    Command::from_array([0.8, 0.1 * w, 0.5 * w, 0.0, 0.0, 0.45 + 0.05 * w])
}

/// The env of [`ENVS`] training terrains (seed 1) after its first reset: the robots and
/// terrains the baselines and scans are measured on.
fn first_episodes(library: &TileLibrary) -> VecEnv<'_> {
    let source = Source::Training(TrainingConfig {
        seed: 1,
        ..TrainingConfig::default()
    });
    let mut env = VecEnv::new(library, EnvConfig::default(), source, ENVS).expect("env");
    let mut buf = Buffers::new(&env);
    env.reset(None, &mut buf.outputs()).expect("reset");
    env
}

/// A rapier world for each env's current terrain.
fn worlds<'a>(env: &'a VecEnv<'_>) -> Vec<World<'a>> {
    (0..ENVS)
        .map(|i| World::new(env.terrain(i).expect("terrain")).expect("world"))
        .collect()
}

/// The bare robot baseline: the 64 robots of the env's first episodes (their terrains,
/// starts and jittered parameters), stepped by `Robot::step` alone on the calling thread with
/// the commands the env rows send.
struct Bare<'a> {
    worlds: &'a [World<'a>],
    first: Vec<Robot<'a>>,
    bots: Vec<Robot<'a>>,
}

impl<'a> Bare<'a> {
    fn new(env: &'a VecEnv<'_>, worlds: &'a [World<'a>]) -> Bare<'a> {
        let first: Vec<Robot> = (0..ENVS)
            .map(|i| {
                let e = env.episode(i).expect("episode");
                let mut bot =
                    Robot::spawn(e.robot(), &worlds[i], e.trial().start, 0.0).expect("spawn");
                bot.state = e.state().clone();
                bot
            })
            .collect();
        Bare {
            worlds,
            bots: first.clone(),
            first,
        }
    }

    /// Back to the first states.
    fn restart(&mut self) {
        self.bots = self.first.clone();
    }

    /// Seconds of steps `from..from + n` of every robot.
    fn steps(&mut self, from: usize, n: usize) -> f64 {
        self.steps_scanning(from, n, None)
    }

    /// Seconds of steps `from..from + n` of every robot, each step followed by a scan of
    /// `rays` from the robot's new state when given (as the env observes).
    fn steps_scanning(&mut self, from: usize, n: usize, rays: Option<&RayConfig>) -> f64 {
        let mut out = Vec::new();
        let t = Instant::now();
        for s in from..from + n {
            for (i, (bot, w)) in self.bots.iter_mut().zip(self.worlds).enumerate() {
                black_box(bot.step(w, command(s, i), 0.02));
                if let Some(cfg) = rays {
                    rays::write(w, &bot.state, cfg, &mut out);
                    black_box(&out);
                }
            }
        }
        t.elapsed().as_secs_f64()
    }
}

/// Milliseconds (one thread) of the parts of a training reset, over `n` terrains of the
/// default training config: WFC generation, the site search ([`find_sites`], all sites, and
/// [`first_sites`], the first spawn and goal: what the env runs with one episode per
/// terrain; each checked against the other), and the rapier world (with its solid index).
/// Each part's time per terrain is the fastest of [`REPS`] interleaved repetitions (the
/// machine is shared: the minimum is the least disturbed).
fn reset_parts(library: &TileLibrary, n: u64) -> [f64; 4] {
    let tc = TrainingConfig::default();
    let config = tc.config();
    let generator = Generator::new(library, &config).expect("generator");
    let mut parts = [0.0; 4];
    for seed in 0..n {
        let mut best = [f64::INFINITY; 4];
        let mut time = |k: usize, t: Instant| best[k] = best[k].min(t.elapsed().as_secs_f64());
        for _ in 0..REPS {
            let t = Instant::now();
            let terrain = generator.generate(seed).expect("terrain");
            time(0, t);
            let t = Instant::now();
            let all = black_box(find_sites(&terrain, &config.sites).expect("sites"));
            time(1, t);
            let t = Instant::now();
            let first = black_box(first_sites(&terrain, &config.sites).expect("sites"));
            time(2, t);
            assert_eq!(
                first,
                (all.spawns.first().copied(), all.goals.first().copied())
            );
            let t = Instant::now();
            black_box(Arena::of(terrain).expect("world"));
            time(3, t);
        }
        for (p, b) in parts.iter_mut().zip(best) {
            *p += b;
        }
    }
    parts.map(|x| x * 1e3 / n as f64)
}

/// Repetitions of each reset part per terrain in [`reset_parts`].
const REPS: usize = 3;

/// Milliseconds (one thread) of a whole reset as the env makes it (`VecEnv::reset` of
/// [`ENVS`] envs observing proprio + rays, per env; each env starts its next episode), over
/// `rounds` resets: with a new terrain per episode, and with 8 episodes per terrain (rounds
/// 1 to 7 of each 8 keep the terrain: the episode start alone); and the mean number of
/// terrains a new-terrain reset generated (its attempt + 1).
fn whole_resets(library: &TileLibrary, rounds: usize) -> [f64; 3] {
    let mut attempts = (0, 0);
    let [a, b] = [1, 8].map(|k| {
        let cfg = EnvConfig {
            observe: vec![ObsKind::Proprio, ObsKind::Rays],
            ..EnvConfig::default()
        };
        let source = Source::Training(TrainingConfig {
            seed: 1,
            episodes_per_terrain: k,
            ..TrainingConfig::default()
        });
        let mut env = VecEnv::new(library, cfg, source, ENVS).expect("env");
        let mut buf = Buffers::new(&env);
        env.reset(None, &mut buf.outputs()).expect("reset");
        let (mut total, mut n) = (0.0, 0);
        for r in 1..=rounds {
            let t = Instant::now();
            env.reset(None, &mut buf.outputs()).expect("reset");
            if k == 1 || r % 8 != 0 {
                total += t.elapsed().as_secs_f64();
                n += 1;
            }
            if k == 1 {
                for i in 0..ENVS {
                    attempts.0 += env.origin(i).expect("origin").1 + 1;
                    attempts.1 += 1;
                }
            }
        }
        total * 1e3 / (n * ENVS) as f64
    });
    [a, b, attempts.0 as f64 / attempts.1 as f64]
}

/// Microseconds (one thread) of one 128-ray scan from each of the 64 robots' first states:
/// ray by ray through rapier's query pipeline ([`World::ray_rapier`], the old path), ray by
/// ray through the world's ray scene ([`World::ray`]), and as the observation makes it
/// ([`rays::write`]: the scene with cached directions); the fastest of `reps` interleaved
/// rounds.
fn scan_rates(library: &TileLibrary, reps: usize) -> [f64; 3] {
    let env = first_episodes(library);
    let worlds = worlds(&env);
    let states: Vec<_> = (0..ENVS)
        .map(|i| env.episode(i).expect("episode").state().clone())
        .collect();
    let cfg = RayConfig::default();
    let mut out = Vec::new();
    let per_ray = |w: &World, s: &terraingen::eval::RobotState, rapier: bool| {
        let heading = glam::Quat::from_rotation_z(s.yaw);
        for i in 0..cfg.count {
            let d = heading * rays::direction(i, cfg.count);
            if rapier {
                black_box(w.ray_rapier(s.position, d, cfg.max_range));
            } else {
                black_box(w.ray(s.position, d, cfg.max_range));
            }
        }
    };
    // the three interleaved in short rounds, the fastest round of each kept (the machine is
    // shared: the minimum is the least disturbed)
    let mut best = [f64::INFINITY; 3];
    for _ in 0..reps {
        for (k, b) in best.iter_mut().enumerate() {
            let t = Instant::now();
            for (w, s) in worlds.iter().zip(&states) {
                match k {
                    0 => per_ray(w, s, true),
                    1 => per_ray(w, s, false),
                    _ => {
                        rays::write(w, s, &cfg, &mut out);
                        black_box(&out);
                    }
                }
            }
            *b = b.min(t.elapsed().as_secs_f64());
        }
    }
    best.map(|x| x * 1e6 / ENVS as f64)
}

/// Bare robot steps per step of a bare robot followed by a [`rays::write`] scan (as the env
/// steps and observes, over all 64 worlds in turn), in rounds of `steps` interleaved with
/// rounds without the scan.
fn step_and_scan(bare: &mut Bare, steps: usize) -> f64 {
    let cfg = RayConfig::default();
    let (mut with, mut without) = (0.0, 0.0);
    for _ in 0..4 {
        bare.restart();
        without += bare.steps(0, steps);
        bare.restart();
        with += bare.steps_scanning(0, steps, Some(&cfg));
    }
    with / without
}

/// Microseconds (one thread) of one [`rays::write`] scan from each bare robot's state after
/// `steps` steps (on its way, not at its start), the fastest of `reps` rounds.
fn scan_on_the_way(bare: &mut Bare, steps: usize, reps: usize) -> f64 {
    bare.restart();
    bare.steps(0, steps);
    let cfg = RayConfig::default();
    let mut out = Vec::new();
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        for (bot, w) in bare.bots.iter().zip(bare.worlds) {
            rays::write(w, &bot.state, &cfg, &mut out);
            black_box(&out);
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e6 / ENVS as f64
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    // a plain argument keeps only the rows whose name contains it (`-- --quick rays`)
    let only: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let steps = if quick { 100 } else { 600 };
    let library = TileLibrary::default();
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let env0 = first_episodes(&library);
    let worlds = worlds(&env0);
    let mut bare = Bare::new(&env0, &worlds);
    let t_bare = bare.steps(0, steps) / (steps * ENVS) as f64;
    let parts = one.install(|| reset_parts(&library, if quick { 8 } else { 32 }));
    let scans = one.install(|| scan_rates(&library, if quick { 20 } else { 100 }));
    let whole = one.install(|| whole_resets(&library, if quick { 2 } else { 8 }));
    let on_way = scan_on_the_way(&mut bare, steps / 2, if quick { 20 } else { 100 });
    let stepped = step_and_scan(&mut bare, steps / 4);
    println!(
        "VecEnv, {ENVS} envs on random 6 × 4 training terrains, {steps} batched steps; \
         load average {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!();
    let steps_of = |ms: f64| ms * 1e-3 / t_bare;
    println!(
        "a training reset's parts, one thread: WFC generation {:.2} ms ({:.0} bare robot steps), \
         site search: find_sites {:.2} ms ({:.0}), first_sites {:.2} ms ({:.0}); \
         rapier world {:.2} ms ({:.0}); find_sites / first_sites {:.1}",
        parts[0],
        steps_of(parts[0]),
        parts[1],
        steps_of(parts[1]),
        parts[2],
        steps_of(parts[2]),
        parts[3],
        steps_of(parts[3]),
        parts[1] / parts[2]
    );
    println!(
        "a whole reset (VecEnv::reset per env, proprio + rays), one thread: a new terrain \
         {:.2} ms ({:.0} bare robot steps, {:.2} terrains generated per reset); the next \
         episode on a kept terrain {:.2} ms ({:.0})",
        whole[0],
        steps_of(whole[0]),
        whole[2],
        whole[1],
        steps_of(whole[1])
    );
    println!(
        "one 128-ray scan, one thread: rapier query pipeline {:.1} µs ({:.2} bare robot steps), \
         ray scene {:.1} µs ({:.2}), rays::write {:.1} µs ({:.2}); \
         rapier / rays::write {:.2}; rays::write from the bare robots' states after {} steps \
         {:.1} µs ({:.2})",
        scans[0],
        scans[0] / (t_bare * 1e6),
        scans[1],
        scans[1] / (t_bare * 1e6),
        scans[2],
        scans[2] / (t_bare * 1e6),
        scans[0] / scans[2],
        steps / 2,
        on_way,
        on_way / (t_bare * 1e6)
    );
    println!(
        "a bare robot step followed by a rays::write scan (each robot in turn, as the env \
         does): {stepped:.2} bare robot steps"
    );
    println!();
    println!(
        "| observations | threads | env steps/s | µs per env step (wall) | × bare robot step (wall × threads) | autoresets |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: |");
    println!(
        "| bare `Robot::step` | 1 | {:.0} | {:.1} | 1.00 | |",
        1.0 / t_bare,
        t_bare * 1e6
    );
    for (name, observe, k) in [
        ("proprio", vec![ObsKind::Proprio], 1),
        ("proprio + rays", vec![ObsKind::Proprio, ObsKind::Rays], 1),
        (
            "proprio + rays, 8 episodes per terrain",
            vec![ObsKind::Proprio, ObsKind::Rays],
            8,
        ),
        (
            "noisy voxels 32³ + proprio",
            vec![ObsKind::Voxels, ObsKind::Proprio],
            1,
        ),
    ] {
        if !only.is_empty() && !only.iter().any(|o| name.contains(o.as_str())) {
            continue;
        }
        for t in [1, threads] {
            let pool = (t == 1).then_some(&one);
            let (per, bare_per, resets) =
                env_rate(&library, observe.clone(), k, steps, pool, &mut bare);
            println!(
                "| {name} | {t} | {:.0} | {:.1} | {:.2} | {resets} |",
                1.0 / per,
                per * 1e6,
                per * t as f64 / bare_per
            );
        }
    }
}
