//! The `terraingen` command-line tool: generate a terrain in any export format (or several at
//! once), batches of terrains, benchmark courses, evaluations, previews, the tile library
//! listing and the default config.
//!
//! This file parses the command line and dispatches; each command lives in its own module,
//! flag parsing in [`flags`] and output handling in [`output`].
//!
//! Exit codes: 0 success; 1 an input file, config, tile library, policy or a write failed;
//! 2 the command line is wrong (clap's usage errors and flag values out of range, all found
//! before any work); 130 / 143 interrupted by SIGINT / SIGTERM (temporary files removed).

mod batch;
mod course;
#[cfg(feature = "eval")]
mod eval;
mod flags;
mod generate;
mod output;
mod signals;
mod tiles;
mod world;

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Parser, Subcommand};
use terraingen::batch::merge_manifests;
use terraingen::{Config, TileLibrary};

/// Procedural terrains with overhangs for legged robots in confined spaces.
///
/// Exit codes: 0 done; 1 an input (config, tile library, policy file) was refused or a write
/// failed; 2 the command line is wrong (found before any work, named by its flag); 130/143
/// stopped by SIGINT/SIGTERM (temporary files removed).
#[derive(Parser, Debug)]
#[command(name = "terraingen", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    generate: generate::GenerateArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the tile families with their tile counts and the total.
    Tiles {
        /// Print JSON: {"total": N, "families": {"name": count, ...}}.
        #[arg(long)]
        json: bool,
        /// Load the families from this folder of *.ron files instead of the built-in library.
        #[arg(long, value_name = "DIR")]
        tiles: Option<PathBuf>,
        /// Also render one picture per family, `DIR/<family>.png`, with all its tiles.
        #[arg(long, value_name = "DIR")]
        preview: Option<PathBuf>,
    },
    /// Print the full default config as RON, ready to edit and pass to --config.
    Config,
    /// Generate many terrains in parallel into a folder, with a resumable manifest.
    Batch(batch::BatchArgs),
    /// Generate a large world chunk by chunk: one terrain per chunk, joining seamlessly.
    World(world::WorldArgs),
    /// Build a benchmark course (Overhanging, Obstacle, Combined), or the whole grid.
    Course(course::CourseArgs),
    /// Run policies on the benchmark courses and write success-rate tables.
    #[cfg(feature = "eval")]
    Eval(eval::EvalArgs),
    /// Join the shard manifests of a finished sharded batch into manifest.jsonl, or the
    /// shard files of a sharded eval (shard-I-of-N.json) into its reports.
    Merge {
        /// The batch or eval folder (eval shard files there make it an eval merge).
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

/// The tile library of `--tiles DIR`, or the built-in one.
pub(crate) fn load_library(dir: Option<&Path>) -> Result<TileLibrary> {
    Ok(match dir {
        Some(d) => TileLibrary::load(d)?,
        None => TileLibrary::default(),
    })
}

/// `terraingen merge DIR`: an eval's shard files if there are any, else a batch's manifests.
fn merge(dir: &Path) -> Result<()> {
    #[cfg(feature = "eval")]
    if !terraingen::eval::shard::shard_files(dir).is_empty() {
        return eval::merge(dir);
    }
    merge_manifests(dir)
        .map(|p| println!("{}", p.display()))
        .map_err(Into::into)
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = signals::install() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
    let result = match cli.command {
        Some(Command::Tiles {
            json,
            tiles,
            preview,
        }) => tiles::run(json, tiles.as_deref(), preview.as_deref()),
        Some(Command::Config) => {
            println!("{}", Config::default().to_ron());
            Ok(())
        }
        Some(Command::Batch(args)) => batch::run(&args),
        Some(Command::World(args)) => world::run(&args),
        Some(Command::Course(args)) => course::run(&args),
        #[cfg(feature = "eval")]
        Some(Command::Eval(args)) => eval::run(&args),
        Some(Command::Merge { dir }) => merge(&dir),
        None => generate::run(&cli.generate),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        let usage = e.downcast_ref::<flags::UsageError>().is_some();
        std::process::exit(if usage { flags::USAGE } else { 1 });
    }
}
