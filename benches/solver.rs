//! `cargo bench --bench solver`: the WFC solver from 20 × 20 to 500 × 500 cells, chunked and in
//! one piece (up to 200 × 200), on the default library without overhangs.
//!
//! Prints one row per solver and size: seeds solved, median wall seconds, CPU microseconds per
//! cell (user + system time of the process over all seeds, per cell solved), that cost as a
//! ratio to the same solver's 20 × 20 row (the goal for the chunked solver: within 2× at every
//! size), peak heap bytes per cell (a counting allocator), attempts beyond the first and
//! backtracks per seed, decisions per cell, and CPU time over wall time (how many of the
//! threads were kept busy; the chunked solver's scheduler aims at the thread count). Then the
//! whole ground pipeline (`Generator::generate`, no overhangs) at 300 × 300 and 500 × 500, wall
//! seconds.
//!
//! `--chunk N` sets the chunk edge (default: the config's), `--quick` stops at 300 × 300.

#[path = "support/cpu.rs"]
mod cpu;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use terraingen::{Config, Generator, TileLibrary};

/// The system allocator, counting the bytes in use and their peak.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged to the system allocator
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = IN_USE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator
        unsafe { System.dealloc(ptr, layout) };
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// User + system CPU seconds of this process so far (0 where it cannot be read).
fn cpu_seconds() -> f64 {
    cpu::process_cpu_s().unwrap_or(0.0)
}

struct Row {
    solver: &'static str,
    n: usize,
    solved: usize,
    seeds: usize,
    median_wall: f64,
    cpu_per_cell_us: f64,
    peak_per_cell: f64,
    extra_attempts: f64,
    backtracks: f64,
    decisions_per_cell: f64,
    /// CPU seconds over wall seconds: the threads kept busy
    busy: f64,
}

fn measure(lib: &TileLibrary, solver: &'static str, n: usize, seeds: usize, chunk: usize) -> Row {
    let mut config = Config {
        grid: (n, n),
        overhangs: None,
        ..Config::default()
    };
    config.wfc.chunk = chunk;
    config.wfc.chunked_above = if solver == "chunked" { 0 } else { 1_000_000 };
    let g = Generator::new(lib, &config).expect("valid config");
    let mut walls = Vec::new();
    let (mut solved, mut attempts, mut backtracks, mut decisions) = (0, 0u64, 0u64, 0u64);
    let base = IN_USE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let cpu0 = cpu_seconds();
    for seed in 0..seeds as u64 {
        let t = Instant::now();
        let r = g.solve_grid(seed);
        walls.push(t.elapsed().as_secs_f64());
        if let Ok(s) = r {
            solved += 1;
            attempts += s.stats.attempts as u64 - 1;
            backtracks += s.stats.backtracks;
            decisions += s.stats.decisions;
        }
    }
    let cpu = cpu_seconds() - cpu0;
    let wall: f64 = walls.iter().sum();
    walls.sort_by(f64::total_cmp);
    let cells = (n * n * seeds) as f64;
    Row {
        solver,
        n,
        solved,
        seeds,
        median_wall: walls[walls.len() / 2],
        cpu_per_cell_us: cpu / cells * 1e6,
        peak_per_cell: (PEAK.load(Ordering::Relaxed) - base) as f64 / (n * n) as f64,
        extra_attempts: attempts as f64 / seeds as f64,
        backtracks: backtracks as f64 / seeds as f64,
        decisions_per_cell: decisions as f64 / cells,
        busy: cpu / wall.max(1e-9),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let chunk = args
        .iter()
        .position(|a| a == "--chunk")
        .and_then(|k| args.get(k + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(Config::default().wfc.chunk);
    let quick = args.iter().any(|a| a == "--quick");
    let lib = TileLibrary::default();
    let sizes: &[(usize, usize)] = if quick {
        &[(20, 20), (50, 8), (100, 3), (200, 2), (300, 1)]
    } else {
        &[(20, 20), (50, 8), (100, 4), (200, 2), (300, 2), (500, 1)]
    };
    println!(
        "WFC without overhangs, default library, chunk {chunk}, {} threads",
        rayon::current_num_threads()
    );
    println!(
        "| solver | grid | solved | median wall s | CPU µs / cell | × 20² | peak heap B / cell | \
         restarts / seed | backtracks / seed | decisions / cell | CPU / wall |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for solver in ["chunked", "monolithic"] {
        let mut first = None;
        for &(n, seeds) in sizes {
            if solver == "monolithic" && n > 200 {
                continue;
            }
            let r = measure(&lib, solver, n, seeds, chunk);
            let base = *first.get_or_insert(r.cpu_per_cell_us);
            println!(
                "| {} | {n} × {n} | {}/{} | {:.3} | {:.1} | {:.2} | {:.0} | {:.2} | {:.0} | {:.2} | {:.2} |",
                r.solver,
                r.solved,
                r.seeds,
                r.median_wall,
                r.cpu_per_cell_us,
                r.cpu_per_cell_us / base,
                r.peak_per_cell,
                r.extra_attempts,
                r.backtracks,
                r.decisions_per_cell,
                r.busy,
            );
            let _ = r.n;
        }
    }
    println!();
    println!("| ground pipeline (generate, no overhangs) | wall s | CPU s |");
    println!("| --- | --- | --- |");
    for n in if quick { &[300][..] } else { &[300, 500][..] } {
        let config = Config {
            grid: (*n, *n),
            overhangs: None,
            ..Config::default()
        };
        let g = Generator::new(&lib, &config).expect("valid config");
        let (t, c) = (Instant::now(), cpu_seconds());
        let ok = g.generate(1).is_ok();
        println!(
            "| {n} × {n}{} | {:.2} | {:.2} |",
            if ok { "" } else { " (failed)" },
            t.elapsed().as_secs_f64(),
            cpu_seconds() - c
        );
    }
}
