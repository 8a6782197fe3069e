//! Benchmark table: the cost of each observation, per call, on a generated 10 × 10 WFC terrain
//! with overhangs, with the robot standing at several places and headings.
//!
//! Run with `cargo bench --bench observe` (add `-- --quick` for fewer iterations). Figures are
//! medians of wall time on one core of this machine; the last column relates each row to a
//! baseline measured in the same run — the same 32 × 32 × 32 grid made naively, one rapier
//! `intersect_point` query per cell centre — so rows stay comparable on a noisy shared machine.

use std::hint::black_box;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::QueryFilter;
use terraingen::eval::observe::{
    noise, voxels, Needs, NoiseConfig, ObservationConfig, Observer, OccupancyGrid, Visibility,
};
use terraingen::eval::{Robot, RobotConfig, RobotState, World};
use terraingen::{generate, Config, TileLibrary};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median milliseconds of `f` over `rounds` rounds, one call per robot state each round.
fn time(states: &[RobotState], rounds: usize, mut f: impl FnMut(&RobotState)) -> f64 {
    let mut times = Vec::with_capacity(rounds * states.len());
    for _ in 0..rounds {
        for s in states {
            let t = Instant::now();
            f(s);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    median(&mut times)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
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
    let mut states = Vec::new();
    while states.len() < 16 {
        let p = Vec2::new(
            rng.random_range(1.5..ext.x - 1.5),
            rng.random_range(1.5..ext.y - 1.5),
        );
        let yaw = rng.random_range(-3.1..3.1);
        if let Ok(bot) = Robot::spawn(&robot, &world, p, yaw) {
            states.push(bot.state);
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

    // baseline: one rapier point query per cell centre
    let vcfg = exact_cfg.voxels.clone();
    let queries = world.queries(QueryFilter::new());
    let mut naive = vec![0f32; 32 * 32 * 32];
    let base = time(&states, rounds / 10 + 1, |s| {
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
    });

    let mut rows: Vec<(&str, f64)> = Vec::new();
    let mut grid = OccupancyGrid::default();
    rows.push((
        "voxel grid, exact (bit set)",
        time(&states, rounds, |s| {
            voxels::sample(world.index(), s, &vcfg, Vec3::ZERO, &mut grid);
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
        rows.push((
            name,
            time(&states, rounds, |s| {
                black_box(obs.observe(&world, s, goal, 10.0, 20.0, needs));
            }),
        ));
    }
    // occlusion alone, on the exact grid of each state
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
    let mut seen = OccupancyGrid::default();
    let mut k = 0;
    rows.push((
        "occlusion only (DDA)",
        time(&states, rounds, |_| {
            noise::occlude(
                &grids[k % grids.len()],
                sensor,
                Visibility::Faces,
                &mut seen,
            );
            k += 1;
            black_box(&seen);
        }),
    ));
    let occupied: usize = grids.iter().map(OccupancyGrid::count).sum::<usize>() / grids.len();

    println!("mean occupied cells per exact grid: {occupied} of 32768");
    println!();
    println!(
        "| {:<32} | {:>9} | {:>10} |",
        "observation", "median ms", "x baseline"
    );
    println!("|{}|{}|{}|", "-".repeat(34), "-".repeat(11), "-".repeat(12));
    println!(
        "| {:<32} | {:>9.4} | {:>10.3} |",
        "baseline: naive intersect_point", base, 1.0
    );
    for (name, ms) in rows {
        println!("| {name:<32} | {ms:>9.4} | {:>10.4} |", ms / base);
    }
}
