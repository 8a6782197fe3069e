//! Benchmark table: `eval::env::VecEnv` steps per second at 64 envs on random training
//! terrains (6 × 4 tiles with overhangs, a new terrain per episode), with proprio + rays and
//! with noisy 32³ voxels + proprio, against the bare robot step (`Robot::step` alone, one
//! core) measured in the same run.
//!
//! Run with `cargo bench --bench env` (add `-- --quick` for fewer steps). Columns: env steps
//! per second of wall time on a 1-thread pool and on the current rayon pool (all cores),
//! microseconds of wall time per env step, that time × the threads over the bare robot step
//! (the cost of one env step in robot steps: observation, reward, bookkeeping and resets
//! included; on a loaded machine the threads share fewer cores, which inflates it), and the
//! episodes that ended (and were reset, each with a new terrain) during the run.

use std::hint::black_box;
use std::time::Instant;

use terraingen::eval::env::{Arena, Buffers, EnvConfig, ObsKind, Source, TrainingConfig, VecEnv};
use terraingen::eval::observe::rays::{self, RayConfig};
use terraingen::eval::{Command, Robot, World};
use terraingen::{find_sites, Generator, TileLibrary};

const ENVS: usize = 64;

/// Seconds per env step of `steps` batched steps of a fresh env observing `observe`.
fn env_rate(
    library: &TileLibrary,
    observe: Vec<ObsKind>,
    episodes_per_terrain: usize,
    steps: usize,
) -> (f64, usize) {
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
    let t = Instant::now();
    for s in 0..steps {
        for (i, a) in actions.chunks_mut(6).enumerate() {
            let w = ((s + 7 * i) as f32 * 0.05).sin();
            a.copy_from_slice(&[0.8, 0.1 * w, 0.5 * w, 0.0, 0.0, 0.45 + 0.05 * w]);
        }
        env.step(&actions, &mut buf.outputs()).expect("step");
        resets += buf.outcome.iter().filter(|&&o| o >= 0).count();
        black_box(&buf.reward);
    }
    let per = t.elapsed().as_secs_f64() / (steps * ENVS) as f64;
    (per, resets)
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

/// Seconds per bare robot step: the 64 robots of the env's first episodes (their terrains,
/// starts and jittered parameters) stepped by `Robot::step` alone, on one thread, with the
/// commands [`env_rate`] sends.
fn robot_rate(library: &TileLibrary, steps: usize) -> f64 {
    let env = first_episodes(library);
    let worlds = worlds(&env);
    let episodes: Vec<_> = (0..ENVS)
        .map(|i| env.episode(i).expect("episode"))
        .collect();
    let mut bots: Vec<Robot> = episodes
        .iter()
        .zip(&worlds)
        .map(|(e, w)| {
            let mut bot = Robot::spawn(e.robot(), w, e.trial().start, 0.0).expect("spawn");
            bot.state = e.state().clone();
            bot
        })
        .collect();
    let t = Instant::now();
    for s in 0..steps {
        for (i, (bot, w)) in bots.iter_mut().zip(&worlds).enumerate() {
            let w_ = ((s + 7 * i) as f32 * 0.05).sin();
            let c = Command::from_array([0.8, 0.1 * w_, 0.5 * w_, 0.0, 0.0, 0.45 + 0.05 * w_]);
            black_box(bot.step(w, c, 0.02));
        }
    }
    t.elapsed().as_secs_f64() / (steps * ENVS) as f64
}

/// Milliseconds (one thread) of the parts of a training reset, over `n` terrains of the
/// default training config: WFC generation, site search, the rapier world (with its solid
/// index), and the whole draw as the env makes it.
fn reset_parts(library: &TileLibrary, n: u64) -> [f64; 3] {
    let tc = TrainingConfig::default();
    let config = tc.config();
    let generator = Generator::new(library, &config).expect("generator");
    let (mut g, mut s, mut w) = (0.0, 0.0, 0.0);
    for seed in 0..n {
        let t = Instant::now();
        let terrain = generator.generate(seed).expect("terrain");
        g += t.elapsed().as_secs_f64();
        let t = Instant::now();
        black_box(find_sites(&terrain, &config.sites).expect("sites"));
        s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        black_box(Arena::of(terrain).expect("world"));
        w += t.elapsed().as_secs_f64();
    }
    [g, s, w].map(|x| x * 1e3 / n as f64)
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
    let bare = robot_rate(&library, steps);
    let parts = one.install(|| reset_parts(&library, if quick { 8 } else { 32 }));
    let scans = one.install(|| scan_rates(&library, if quick { 20 } else { 100 }));
    println!(
        "VecEnv, {ENVS} envs on random 6 × 4 training terrains, {steps} batched steps; \
         load average {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!();
    println!(
        "a training reset's parts, one thread: WFC generation {:.1} ms, site search {:.1} ms, \
         rapier world {:.1} ms",
        parts[0], parts[1], parts[2]
    );
    println!(
        "one 128-ray scan, one thread: rapier query pipeline {:.1} µs ({:.2} bare robot steps), \
         ray scene {:.1} µs ({:.2}), rays::write {:.1} µs ({:.2}); \
         rapier / rays::write {:.2}",
        scans[0],
        scans[0] / (bare * 1e6),
        scans[1],
        scans[1] / (bare * 1e6),
        scans[2],
        scans[2] / (bare * 1e6),
        scans[0] / scans[2]
    );
    println!();
    println!(
        "| observations | threads | env steps/s | µs per env step (wall) | × bare robot step (wall × threads) | autoresets |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: |");
    println!(
        "| bare `Robot::step` | 1 | {:.0} | {:.1} | 1.00 | |",
        1.0 / bare,
        bare * 1e6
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
            let (per, resets) = if t == 1 {
                one.install(|| env_rate(&library, observe.clone(), k, steps))
            } else {
                env_rate(&library, observe.clone(), k, steps)
            };
            println!(
                "| {name} | {t} | {:.0} | {:.1} | {:.2} | {resets} |",
                1.0 / per,
                per * 1e6,
                per * t as f64 / bare
            );
        }
    }
}
