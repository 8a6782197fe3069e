//! Benchmark table: the cost of each observation, per call, on a generated 10 × 10 WFC terrain
//! with overhangs, with the robot standing at several places and headings.
//!
//! Run with `cargo bench --bench observe` (add `-- --quick` for fewer rounds). Figures are
//! medians of wall time on one core of this machine. The rows are measured *interleaved*:
//! every round times each row once per robot state, so a change of the machine's load during
//! the run moves all rows alike. Two baselines are measured in the same rounds and every row
//! is given as a ratio to both: the robot model's step (walking at 0.8 m/s, the eval
//! harness's unit of cost) and the same 32 × 32 × 32 grid made naively, one rapier
//! `intersect_point` query per cell centre. The goals (noisy and exact 32³ grids ≤ 0.1 ms)
//! are checked on an idle core; on a loaded machine compare the ratios.
//!
//! `-- --profile ROW` (a row's number in the table) runs only that row, 16 000 calls, for
//! `perf stat` / `perf record` (cycles per call compare better than wall time under load).

use std::hint::black_box;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::QueryFilter;
use terraingen::eval::observe::{
    noise, voxels, Needs, NoiseConfig, ObservationConfig, Observer, OccupancyGrid, Visibility,
};
use terraingen::eval::{Command, Robot, RobotConfig, RobotState, World};
use terraingen::{generate, Config, TileLibrary};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU time this thread has run, ns (Linux `/proc/thread-self/schedstat`): unlike wall time
/// it leaves out the time the thread waited for a core on a loaded machine.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// One row: a name and the work of one call for one robot state (index into the states).
type Row<'a> = (String, Box<dyn FnMut(usize) + 'a>);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let profile: Option<usize> = args
        .iter()
        .position(|a| a == "--profile")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok());
    let rounds = if quick { 20 } else { 200 };
    let config = Config {
        grid: (10, 10),
        ..Config::default()
    };
    let terrain = generate(&TileLibrary::default(), &config, 3).expect("terrain");
    let world = World::new(&terrain).expect("world");
    let robot = RobotConfig::default();

    // robot states spread over the terrain (where the robot can stand), heading anywhere
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let ext = terrain.extent();
    let mut states: Vec<RobotState> = Vec::new();
    let mut bots: Vec<Robot> = Vec::new();
    while states.len() < 16 {
        let p = Vec2::new(
            rng.random_range(1.5..ext.x - 1.5),
            rng.random_range(1.5..ext.y - 1.5),
        );
        let yaw = rng.random_range(-3.1..3.1);
        if let Ok(bot) = Robot::spawn(&robot, &world, p, yaw) {
            states.push(bot.state.clone());
            bots.push(bot);
        }
    }
    println!(
        "terrain: 10 × 10 tiles, {} solids ({} overhangs); {} robot states × {rounds} rounds",
        terrain.solids().len(),
        terrain.overhangs().len(),
        states.len()
    );

    let exact_cfg = ObservationConfig {
        noise: NoiseConfig::none(),
        ..ObservationConfig::default()
    };
    let noisy_cfg = ObservationConfig::default();
    let goal = Vec3::new(ext.x * 0.5, ext.y, 0.0);
    let only = |voxels: bool, height_scan: bool, rays: bool| Needs {
        voxels,
        height_scan,
        rays,
    };
    let vcfg = exact_cfg.voxels.clone();
    let half = robot.half_extents();
    let sensor = (noisy_cfg.noise.sensor_point(half) - vcfg.origin) / vcfg.size;
    let grids: Vec<OccupancyGrid> = states
        .iter()
        .map(|s| {
            let mut g = OccupancyGrid::default();
            voxels::sample(world.index(), s, &vcfg, Vec3::ZERO, &mut g);
            g
        })
        .collect();
    let occupied: usize = grids.iter().map(OccupancyGrid::count).sum::<usize>() / grids.len();

    // the robot step baseline: 50 steps walking from each state (one step is too short to
    // time alone), per step
    const ROBOT_STEPS: usize = 50;
    let walk = Command {
        vx: 0.8,
        height: 0.52,
        ..Command::default()
    };
    let queries = world.queries(QueryFilter::new());
    let mut naive = vec![0f32; 32 * 32 * 32];
    let mut grid = OccupancyGrid::default();
    let mut seen = OccupancyGrid::default();
    let mut rows: Vec<Row> = Vec::new();
    rows.push((
        "baseline: robot model step".into(),
        Box::new(|k| {
            let mut bot = bots[k].clone();
            for _ in 0..ROBOT_STEPS {
                black_box(bot.step(&world, walk, 0.02));
            }
        }),
    ));
    // the naive baseline: one rapier point query per cell centre
    rows.push((
        "baseline: naive intersect_point".into(),
        Box::new(|k| {
            let s = &states[k];
            let [nx, ny, nz] = vcfg.dims;
            for ix in 0..nx {
                for iy in 0..ny {
                    for iz in 0..nz {
                        let p = s.from_yaw_frame(vcfg.cell_center(ix, iy, iz));
                        naive[(ix * ny + iy) * nz + iz] =
                            f32::from(u8::from(queries.intersect_point(p).next().is_some()));
                    }
                }
            }
            black_box(&naive);
        }),
    ));
    rows.push((
        "voxel grid, exact (bit set)".into(),
        Box::new(|k| {
            voxels::sample(world.index(), &states[k], &vcfg, Vec3::ZERO, &mut grid);
            black_box(&grid);
        }),
    ));
    for (name, cfg, needs) in [
        (
            "voxel grid, exact (Observer)",
            &exact_cfg,
            only(true, false, false),
        ),
        (
            "voxel grid, full noise",
            &noisy_cfg,
            only(true, false, false),
        ),
        (
            "height scan (208 points)",
            &noisy_cfg,
            only(false, true, false),
        ),
        ("ray scan (128 rays)", &noisy_cfg, only(false, false, true)),
        ("proprio only", &noisy_cfg, Needs::default()),
        ("everything, full noise", &noisy_cfg, only(true, true, true)),
    ] {
        let mut obs = Observer::new(cfg, &robot, 9);
        let (world, states) = (&world, &states);
        rows.push((
            name.into(),
            Box::new(move |k| {
                black_box(obs.observe(world, &states[k], goal, 10.0, 20.0, needs));
            }),
        ));
    }
    // occlusion alone, on the exact grid of each state
    rows.push((
        "occlusion only".into(),
        Box::new(|k| {
            noise::occlude(&grids[k], sensor, Visibility::Faces, &mut seen);
            black_box(&seen);
        }),
    ));

    if let Some(r) = profile {
        let (name, f) = &mut rows[r];
        let calls = 16 * 1000;
        println!("profiling row {r}: {name}, {calls} calls");
        let (t, cpu) = (Instant::now(), thread_cpu_ns());
        for c in 0..calls {
            f(c % states.len());
        }
        let cpu = thread_cpu_ns().zip(cpu).map(|(b, a)| (b - a) as f64 * 1e-6);
        println!(
            "{:.4} ms per call (wall), {} ms per call (this thread's CPU time)",
            t.elapsed().as_secs_f64() * 1e3 / calls as f64,
            cpu.map_or("?".into(), |c| format!("{:.4}", c / calls as f64))
        );
        return;
    }

    // interleaved: each round times every row once per state; the naive baseline (about
    // 40 times the others) every tenth round
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); rows.len()];
    for round in 0..rounds {
        for k in 0..states.len() {
            for (r, (_, f)) in rows.iter_mut().enumerate() {
                if r == 1 && round % 10 != 0 {
                    continue;
                }
                let t = Instant::now();
                f(k);
                times[r].push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let ms: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    let step = ms[0] / ROBOT_STEPS as f64;
    let naive = ms[1];

    println!("mean occupied cells per exact grid: {occupied} of 32768");
    println!(
        "load: {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!();
    println!(
        "| {:<3} | {:<32} | {:>9} | {:>12} | {:>10} |",
        "row", "observation", "median ms", "robot steps", "x naive"
    );
    println!(
        "|{}|{}|{}|{}|{}|",
        "-".repeat(5),
        "-".repeat(34),
        "-".repeat(11),
        "-".repeat(14),
        "-".repeat(12)
    );
    for (r, ((name, _), &t)) in rows.iter().zip(&ms).enumerate() {
        let t = if r == 0 { step } else { t };
        println!(
            "| {r:<3} | {name:<32} | {t:>9.4} | {:>12.1} | {:>10.4} |",
            t / step,
            t / naive
        );
    }
}
