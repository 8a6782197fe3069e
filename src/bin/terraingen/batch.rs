//! `terraingen batch`: many terrains in parallel into a folder, with a resumable manifest.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use terraingen::batch::{Batch, BatchSpec, Shard};

use crate::flags::{flag_error, parse_jobs, parse_seed, parse_shard, ExportArgs, GenOptions};
use crate::output::{count, progress_bar, thread_pool};

/// Options of `terraingen batch`.
#[derive(Args, Debug)]
pub(crate) struct BatchArgs {
    /// Number of terrains.
    #[arg(long)]
    count: usize,
    /// Batch seed (an unsigned integer); terrain k gets a seed derived from (seed, k).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Output folder (default formats: obj,meta).
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
    /// Make only terrains k with k mod n = i (e.g. a job array index: 0/4 .. 3/4).
    #[arg(long, value_name = "i/n", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Threads, 1 to 1024 (default: all cores).
    #[arg(long, short, value_name = "J", value_parser = parse_jobs)]
    jobs: Option<usize>,
    /// Difficulty levels: terrain k is level k mod L, from easy (0) to the full ranges (L-1).
    #[arg(long, value_name = "L", default_value_t = 1)]
    levels: usize,
    #[command(flatten)]
    gen: GenOptions,
    #[command(flatten)]
    export: ExportArgs,
}

/// The spec fields of a batch that flags set.
const BATCH_FLAGS: [(&str, &str); 2] = [("count", "--count"), ("levels", "--levels")];

/// Runs `terraingen batch`.
pub(crate) fn run(args: &BatchArgs) -> Result<()> {
    let start = Instant::now();
    let shard = args.shard.unwrap_or(Shard::ALL);
    let config = args.gen.config()?;
    let artifacts = args.export.artifacts()?;
    let options = args.export.checked_options(&artifacts, &config)?;
    let library = crate::load_library(args.gen.tiles.as_deref())?;
    let spec = BatchSpec {
        count: args.count,
        seed: args.seed,
        levels: args.levels,
        artifacts,
        options,
        config,
    };
    let pool = thread_pool(args.jobs)?;
    // count and levels are checked before the folder is touched
    let batch =
        Batch::new(&library, spec, shard, &args.out).map_err(|e| flag_error(e, &BATCH_FLAGS))?;
    let total = batch.indices().len();
    let done_before = batch.completed()?.len();
    let bar = progress_bar(total, "terrains")?;
    bar.set_position(done_before as u64);
    bar.reset_eta();
    let entries = pool.install(|| batch.run(|_| bar.inc(1)))?;
    bar.finish_and_clear();
    let bare: Vec<usize> = entries
        .iter()
        .filter(|e| e.stats.spawns == 0 || e.stats.goals == 0)
        .map(|e| e.index)
        .collect();
    if !bare.is_empty() {
        eprintln!(
            "warning: {} no spawn or no goal point (manifest stats spawns/goals = 0), e.g. \
             index {}; loosen the config's `sites` or lower the overhang density",
            count(bare.len(), "terrain has", "terrains have"),
            bare[0]
        );
    }
    println!(
        "{}: {} ({} made now, {} already there), {:.1} s; manifest {}",
        args.out.display(),
        count(entries.len(), "terrain", "terrains"),
        total - done_before,
        done_before,
        start.elapsed().as_secs_f64(),
        batch.manifest_path().display()
    );
    Ok(())
}
