//! `terraingen eval`: success-rate tables of policies on the benchmark courses, whole or as
//! one shard of a job array (`--shard i/n`), and the eval half of `terraingen merge`.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use terraingen::batch::Shard;
use terraingen::courses::{self, Background, CourseBuilder, CourseSpec};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate_specs, report, shard, EvalConfig};

use crate::flags::{parse_jobs, parse_kinds, parse_seed, parse_shard, parse_trials, Kinds};
use crate::output::{count, in_new_dir, print_file, progress_bar, thread_pool};

/// Options of `terraingen eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A policy to evaluate: builtin:high, builtin:low, builtin:teacher, or an ONNX file
    /// (see README "ONNX policies"). Repeat for several; each becomes a column.
    #[arg(
        long = "policy",
        value_name = "POLICY",
        required_unless_present = "print_config"
    )]
    policies: Vec<String>,
    /// Which course grids: all, paper (overhanging, obstacle, combined), or a comma-separated
    /// list of overhanging, obstacle, combined, tilted_pitch, tilted_roll, narrow_opening,
    /// procedural.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_kinds)]
    courses: Kinds,
    /// The ground around the features: flat, or rough (trial t of every course walks a new
    /// WFC ground seeded from --seed and t).
    #[arg(long, default_value = "flat")]
    background: Background,
    /// Load the tile families of a rough background from this folder of *.ron files instead
    /// of the built-in library.
    #[arg(long, value_name = "DIR")]
    tiles: Option<PathBuf>,
    /// Episodes per course and policy, 1 to 10000 (each trial varies the start pose, sensor
    /// noise, robot lags and speed limit, and a rough ground).
    #[arg(long, default_value_t = terraingen::eval::table::DEFAULT_TRIALS, value_parser = parse_trials)]
    trials: usize,
    /// Seed of the trials (start offsets, sensor noise, rough backgrounds), an unsigned
    /// integer.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Output folder for results.md, results.csv, results.json and heatmap.png (with
    /// --shard: for shard-I-of-N.json).
    #[arg(long, short, value_name = "DIR", default_value = "out/eval")]
    out: PathBuf,
    /// Run only the episodes k (policy, course, trial in table order) with k mod n = i (e.g. a
    /// job array index: 0/4 .. 3/4) into DIR/shard-i-of-n.json; `terraingen merge DIR` then
    /// writes the reports a single run writes.
    #[arg(long, value_name = "i/n", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Worker threads, 1 to 1024 (default: one per core).
    #[arg(long, short, value_name = "J", value_parser = parse_jobs)]
    jobs: Option<usize>,
    /// Robot, observation, episode and course parameters (RON; see --print-config).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the full default evaluation config as RON and exit.
    #[arg(long)]
    print_config: bool,
}

/// Runs `terraingen eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let cfg = match &args.config {
        Some(p) => EvalConfig::load(p).with_context(|| format!("--config {}", p.display()))?,
        None => EvalConfig::default(),
    };
    if args.print_config {
        println!("{}", cfg.to_ron());
        return Ok(());
    }
    let started = Instant::now();
    let kinds = &args.courses.0;
    let policies = args
        .policies
        .iter()
        .map(|p| policy::load(p, &cfg.observations))
        .collect::<terraingen::Result<Vec<Arc<dyn PolicySource>>>>()?;
    let library = crate::load_library(args.tiles.as_deref())?;
    let builder = CourseBuilder::new(&library, &cfg.courses)?;
    let specs: Vec<CourseSpec> = courses::specs(&cfg.courses, kinds, args.background, args.seed);
    let total = terraingen::eval::table::episode_count(specs.len(), policies.len(), args.trials)?;
    let pool = thread_pool(args.jobs)?;
    if let Some(part) = args.shard {
        let share = (part.index..total).step_by(part.count).count();
        let bar = progress_bar(share, "episodes")?;
        let run = pool.install(|| {
            shard::run(
                &builder,
                &specs,
                &policies,
                &cfg,
                args.trials,
                args.seed,
                part,
                &|| bar.inc(1),
            )
        });
        bar.finish_and_clear();
        let run = run?;
        let (path, bytes) = in_new_dir(&args.out, || Ok(run.write(&args.out)?))?;
        print_file(&path, bytes);
        println!(
            "shard {}/{}: {} of {} in {:.1} s; when every shard is done: terraingen merge {}",
            part.index,
            part.count,
            count(share, "episode", "episodes"),
            total,
            started.elapsed().as_secs_f64(),
            args.out.display()
        );
        return Ok(());
    }
    let bar = progress_bar(total, "episodes")?;
    let table = pool.install(|| {
        evaluate_specs(
            &builder,
            &specs,
            &policies,
            &cfg,
            args.trials,
            args.seed,
            &|| bar.inc(1),
        )
    });
    bar.finish_and_clear();
    let table = table?;
    // a failed write leaves no new folder behind
    let files = in_new_dir(&args.out, || Ok(report::write(&table, &cfg, &args.out)?))?;
    print!("{}", report::markdown(&table, &cfg));
    println!();
    for (name, bytes) in files {
        print_file(&args.out.join(name), bytes);
    }
    println!(
        "{} ({} × {} × {}) in {:.1} s",
        count(total, "episode", "episodes"),
        count(specs.len(), "course", "courses"),
        count(policies.len(), "policy", "policies"),
        count(args.trials, "trial", "trials"),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `terraingen merge DIR` of a sharded eval: joins `DIR/shard-*-of-N.json` into the reports
/// a single run writes (byte-identical), in `DIR`; the shard files stay.
pub fn merge(dir: &std::path::Path) -> Result<()> {
    let (table, cfg) = shard::merge(dir)?;
    let files = report::write(&table, &cfg, dir)?;
    print!("{}", report::markdown(&table, &cfg));
    println!();
    for (name, bytes) in files {
        print_file(&dir.join(name), bytes);
    }
    Ok(())
}
