//! `terraingen eval`: success-rate tables of policies on the benchmark courses.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use terraingen::courses::{self, Background, CourseBuilder, CourseKind, CourseSpec};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate, report, EvalConfig};
use terraingen::TileLibrary;

use crate::{in_new_dir, progress_bar, thread_pool};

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
    /// Which course sweeps: all, or a comma-separated list of overhanging, obstacle, combined.
    #[arg(long, value_name = "LIST", default_value = "all")]
    courses: String,
    /// The ground around the features: flat, or rough (WFC ground from --seed, the same for
    /// every course).
    #[arg(long, default_value = "flat")]
    background: Background,
    /// Episodes per course and policy.
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the trials (start offsets, sensor noise, rough backgrounds).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder for results.md, results.csv, results.json and heatmap.png.
    #[arg(long, value_name = "DIR", default_value = "out/eval")]
    out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Robot, observation, episode and course parameters (RON; see --print-config).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the full default evaluation config as RON and exit.
    #[arg(long)]
    print_config: bool,
}

/// The course kinds named by `--courses`.
fn parse_kinds(list: &str) -> Result<Vec<CourseKind>> {
    if list.trim() == "all" {
        return Ok(CourseKind::ALL.to_vec());
    }
    let mut kinds = Vec::new();
    for name in list.split(',').map(str::trim) {
        let kind: CourseKind = name
            .parse()
            .with_context(|| format!("--courses {list}: give all, or a comma-separated list"))?;
        if !kinds.contains(&kind) {
            kinds.push(kind);
        }
    }
    Ok(kinds)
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
    if args.trials == 0 {
        bail!("--trials 0: give at least 1 episode per cell");
    }
    let started = Instant::now();
    let kinds = parse_kinds(&args.courses)?;
    let policies = args
        .policies
        .iter()
        .map(|p| policy::load(p, &cfg.observations))
        .collect::<terraingen::Result<Vec<Arc<dyn PolicySource>>>>()?;
    let library = TileLibrary::default();
    let builder = CourseBuilder::new(&library, &cfg.courses)?;
    let specs: Vec<CourseSpec> = courses::grid(&cfg.courses)
        .into_iter()
        .filter(|s| kinds.contains(&s.kind))
        .map(|s| CourseSpec {
            background: args.background,
            seed: args.seed,
            ..s
        })
        .collect();
    let pool = thread_pool(args.jobs)?;
    let courses = pool.install(|| {
        use rayon::prelude::*;
        specs
            .par_iter()
            .map(|s| builder.build(s))
            .collect::<terraingen::Result<Vec<_>>>()
    })?;
    let total = courses.len() * policies.len() * args.trials;
    let bar = progress_bar(total, "episodes")?;
    let table = pool.install(|| {
        evaluate(&courses, &policies, &cfg, args.trials, args.seed, &|| {
            bar.inc(1)
        })
    });
    bar.finish_and_clear();
    let table = table?;
    // a failed write leaves no new folder behind
    let files = in_new_dir(&args.out, || Ok(report::write(&table, &cfg, &args.out)?))?;
    print!("{}", report::markdown(&table, &cfg));
    println!();
    for (name, bytes) in files {
        println!("{}  {bytes} bytes", args.out.join(name).display());
    }
    println!(
        "{total} episodes ({} courses × {} policies × {} trials) in {:.1} s",
        courses.len(),
        policies.len(),
        args.trials,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
