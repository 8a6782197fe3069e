//! Benchmark table: WFC on 50 × 50 and 100 × 100 grids over 10 seeds, and the full 20 × 20
//! pipeline (solve, ground, overhangs, mesh, OBJ into memory).
//!
//! Run with `cargo bench --bench pipeline` (add `-- --quick` for 3 seeds). Figures are wall
//! time on this machine; the last column relates each row to the library expansion measured in
//! the same run, a baseline that is independent of the solver, so rows stay comparable on a
//! noisy shared machine.

use std::time::Instant;

use terraingen::export::obj::{write_obj, ObjOptions};
use terraingen::{Config, Generator, TileLibrary};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let seeds: u64 = if quick { 3 } else { 10 };

    let mut base_times = Vec::new();
    let mut library = TileLibrary::default();
    for _ in 0..5 {
        let t = Instant::now();
        library = TileLibrary::default();
        base_times.push(t.elapsed().as_secs_f64());
    }
    let base = median(&mut base_times);
    println!(
        "tile library: {} tiles, expansion median {:.1} ms (baseline)",
        library.len(),
        base * 1e3
    );
    println!();
    println!(
        "| {:<28} | {:>6} | {:>10} | {:>10} | {:>10} | {:>8} | {:>9} |",
        "case", "solved", "median s", "max s", "backtracks", "restarts", "x baseline"
    );
    println!(
        "|{}|",
        [30, 8, 12, 12, 12, 10, 11].map(|n| "-".repeat(n)).join("|")
    );

    for (w, h) in [(50, 50), (100, 100)] {
        let config = Config {
            grid: (w, h),
            overhangs: None,
            ..Config::default()
        };
        let generator = Generator::new(&library, &config).expect("valid config");
        let (mut times, mut backtracks, mut restarts, mut solved) = (Vec::new(), 0, 0, 0);
        for seed in 0..seeds {
            let t = Instant::now();
            let result = generator.solve_grid(seed);
            times.push(t.elapsed().as_secs_f64());
            if let Ok(s) = result {
                solved += 1;
                backtracks += s.stats.backtracks;
                restarts += s.stats.attempts - 1;
            }
        }
        let max = times.iter().copied().fold(0.0, f64::max);
        let med = median(&mut times);
        println!(
            "| {:<28} | {:>6} | {:>10.3} | {:>10.3} | {:>10} | {:>8} | {:>9.1} |",
            format!("WFC {w}x{h} (1570 tiles)"),
            format!("{solved}/{seeds}"),
            med,
            max,
            backtracks,
            restarts,
            med / base
        );
    }

    let config = Config::default();
    let generator = Generator::new(&library, &config).expect("valid config");
    let mut times = Vec::new();
    let mut bytes = 0;
    for seed in 0..seeds {
        let t = Instant::now();
        let terrain = generator.generate(seed).expect("20x20 solves");
        let mesh = terrain.to_mesh();
        let mut obj = Vec::with_capacity(4 << 20);
        write_obj(&mut obj, &mesh, ObjOptions::default(), &[]).expect("in-memory write");
        times.push(t.elapsed().as_secs_f64());
        bytes += obj.len();
    }
    let max = times.iter().copied().fold(0.0, f64::max);
    let med = median(&mut times);
    println!(
        "| {:<28} | {:>6} | {:>10.3} | {:>10.3} | {:>10} | {:>8} | {:>9.1} |",
        "20x20 + overhangs -> OBJ",
        format!("{seeds}/{seeds}"),
        med,
        max,
        "-",
        "-",
        med / base
    );
    println!();
    println!("mean OBJ size {:.1} MB", bytes as f64 / seeds as f64 / 1e6);
}
