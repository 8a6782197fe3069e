//! Benchmark table for the exports and batch generation.
//!
//! - Each format alone, and all of them together ([`Exporter::write`], which writes them in
//!   parallel), for one 20 × 20 terrain with heightmaps at 0.05 m and voxels at 0.1 m, written
//!   to files in a temporary folder; median over seeds. The baseline is generating the terrain
//!   itself, measured in the same run.
//! - A batch of 64 terrains (20 × 20, OBJ + metadata, the batch default) on a pool of 1 and of
//!   2 threads; the speed-up is their ratio.
//!
//! Run with `cargo bench --bench exports` (add `-- --quick` for fewer seeds and a batch of 16).

use std::time::Instant;

use terraingen::batch::{Batch, BatchSpec, Shard};
use terraingen::export::bundle::{Artifact, ExportOptions, Exporter, Format};
use terraingen::{Config, Generator, TileLibrary};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let seeds: u64 = if quick { 3 } else { 7 };
    let library = TileLibrary::default();
    let config = Config::default();
    let generator = Generator::new(&library, &config).expect("valid config");
    let dir = tempfile::tempdir().expect("temp folder");

    let mut gen_times = Vec::new();
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    let all: Vec<Artifact> = Format::ALL
        .iter()
        .flat_map(|f| f.artifacts())
        .copied()
        .collect();
    let mut total_bytes = 0;
    for seed in 0..seeds {
        let t = Instant::now();
        let terrain = generator.generate(seed).expect("20x20 solves");
        gen_times.push(t.elapsed().as_secs_f64());
        // each artifact alone, from a fresh exporter (so it pays for what it derives)
        for (k, &a) in all.iter().enumerate() {
            let ex = Exporter::new(&terrain, &config, ExportOptions::default()).expect("options");
            let t = Instant::now();
            ex.write(&[a], dir.path(), "t").expect("write");
            if rows.len() <= k {
                rows.push((format!("{a:?}"), Vec::new()));
            }
            rows[k].1.push(t.elapsed().as_secs_f64());
        }
        let ex = Exporter::new(&terrain, &config, ExportOptions::default()).expect("options");
        let t = Instant::now();
        let files = ex.write(&all, dir.path(), "t").expect("write");
        if rows.len() == all.len() {
            rows.push(("all formats together".into(), Vec::new()));
        }
        rows[all.len()].1.push(t.elapsed().as_secs_f64());
        total_bytes += files.iter().map(|f| f.bytes).sum::<u64>();
    }
    let base = median(&mut gen_times);
    println!(
        "20x20 terrain generation median {:.1} ms (baseline)",
        base * 1e3
    );
    println!();
    println!(
        "| {:<24} | {:>9} | {:>9} | {:>10} |",
        "export (20x20)", "median s", "max s", "x baseline"
    );
    println!("|{}|", [26, 11, 11, 12].map(|n| "-".repeat(n)).join("|"));
    for (name, mut t) in rows {
        let max = t.iter().copied().fold(0.0, f64::max);
        let med = median(&mut t);
        println!(
            "| {name:<24} | {med:>9.3} | {max:>9.3} | {:>10.1} |",
            med / base
        );
    }
    println!();
    println!(
        "all formats: {:.1} MB per terrain",
        total_bytes as f64 / seeds as f64 / 1e6
    );
    println!();

    let count = if quick { 16 } else { 64 };
    let mut times = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("batch{threads}"));
        let spec = BatchSpec {
            count,
            seed: 1,
            levels: 1,
            artifacts: vec![Artifact::Obj, Artifact::Meta],
            options: ExportOptions::default(),
            config: config.clone(),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let batch = Batch::new(&library, spec, Shard::ALL, &out).expect("batch");
        let t = Instant::now();
        pool.install(|| batch.run(|_| {})).expect("batch runs");
        times.push(t.elapsed().as_secs_f64());
    }
    println!(
        "| {:<24} | {:>9} | {:>12} |",
        "batch (20x20, obj+meta)", "wall s", "terrains/s"
    );
    println!("|{}|", [26, 11, 14].map(|n| "-".repeat(n)).join("|"));
    for (threads, t) in [1, 2].iter().zip(&times) {
        println!(
            "| {:<24} | {t:>9.2} | {:>12.1} |",
            format!("{count} terrains, {threads} thread(s)"),
            count as f64 / t
        );
    }
    println!();
    println!("speed-up 2 threads vs 1: {:.2}x", times[0] / times[1]);
}
