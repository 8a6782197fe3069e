//! `terraingen world`: a large world written chunk by chunk ([`terraingen::generate::World`]),
//! each chunk a terrain of its own, with an index `world.json`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use rayon::prelude::*;
use terraingen::atomic::write_atomic;
use terraingen::export::bundle::Exporter;
use terraingen::generate::World;

use crate::flags::{flag_error, parse_jobs, parse_seed, ExportArgs, GenOptions};
use crate::output::{in_new_dir, progress_bar, thread_pool};

/// Options of `terraingen world`.
#[derive(Args, Debug)]
pub(crate) struct WorldArgs {
    /// Chunk edge in tiles (8 to 1000); the world's size is --grid.
    #[arg(long, default_value_t = 50)]
    chunk: usize,
    /// World seed (an unsigned integer); chunk (i, j) gets a seed derived from (seed, i, j).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Output folder: chunk_IIII_JJJJ.* per chunk and world.json (default formats: obj,meta).
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
    /// Threads, 1 to 1024 (default: all cores).
    #[arg(long, short, value_name = "J", value_parser = parse_jobs)]
    jobs: Option<usize>,
    #[command(flatten)]
    gen: GenOptions,
    #[command(flatten)]
    export: ExportArgs,
}

/// One chunk's line of `world.json`.
#[derive(serde::Serialize)]
struct Entry {
    index: (usize, usize),
    cell: (usize, usize),
    origin: (f64, f64),
    grid: (usize, usize),
    files: Vec<(String, u64)>,
}

/// Runs `terraingen world`.
pub(crate) fn run(args: &WorldArgs) -> Result<()> {
    let start = Instant::now();
    // the overhangs' size budgets apply per chunk, so the world's config is checked without
    // them here and each chunk's with them (World::new)
    let config = args.gen.world_config()?;
    let artifacts = args.export.artifacts()?;
    let library = crate::load_library(args.gen.tiles.as_deref())?;
    let world = World::new(&library, &config, args.chunk)
        .map_err(|e| flag_error(e, &[("chunk", "--chunk")]))?;
    // the export options are checked for the largest chunk, chunk (0, 0)
    let options = args
        .export
        .checked_options(&artifacts, &world.chunk_config((0, 0))?)?;
    let pool = thread_pool(args.jobs)?;
    let (nx, ny) = world.chunks();
    let all: Vec<(usize, usize)> = (0..ny).flat_map(|j| (0..nx).map(move |i| (i, j))).collect();
    let bar = progress_bar(all.len(), "chunks")?;
    let entries = in_new_dir(&args.out, || {
        let entries = pool.install(|| {
            all.par_iter()
                .map(|&ij| -> Result<Entry> {
                    let c = world.chunk(args.seed, ij)?;
                    let stem = format!("chunk_{:04}_{:04}", ij.0, ij.1);
                    let files = Exporter::new(&c.terrain, &c.config, options)?
                        .write(&artifacts, &args.out, &stem)?;
                    bar.inc(1);
                    Ok(Entry {
                        index: c.index,
                        cell: c.cell,
                        origin: c.origin,
                        grid: (c.terrain.grid.width, c.terrain.grid.height),
                        files: files.into_iter().map(|f| (f.path, f.bytes)).collect(),
                    })
                })
                .collect::<Result<Vec<Entry>>>()
        })?;
        let index = serde_json::json!({
            "grid": config.grid,
            "tile_size": config.tile_size,
            "chunk": args.chunk,
            "chunks": (nx, ny),
            "seed": args.seed,
            "seam_height": config.border.unwrap_or(0.0),
            "config": config,
            "entries": entries,
        });
        let text = serde_json::to_string_pretty(&index)? + "\n";
        write_atomic(args.out.join("world.json"), |w| {
            w.write_all(text.as_bytes())
        })?;
        Ok(entries)
    })?;
    bar.finish_and_clear();
    println!(
        "{}: {}x{} chunks of {} tiles ({}x{} tiles), {:.1} s; index {}",
        args.out.display(),
        nx,
        ny,
        args.chunk,
        config.grid.0,
        config.grid.1,
        start.elapsed().as_secs_f64(),
        args.out.join("world.json").display()
    );
    let _ = entries;
    Ok(())
}
