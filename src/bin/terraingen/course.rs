//! `terraingen course`: one benchmark course, or the whole grid with a manifest.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use rayon::prelude::*;
use terraingen::courses::{
    self, Background, CourseBuilder, CourseKind, CourseParams, CourseSpec, Manifest, ManifestEntry,
};
use terraingen::export::bundle::ExportOptions;
use terraingen::export::Staging;
use terraingen::TileLibrary;

use crate::{check_name, in_new_dir, print_files, ExportArgs, Output};

/// Options of `terraingen course`.
#[derive(Args, Debug)]
pub struct CourseArgs {
    /// Which course: overhanging, obstacle or combined (with --all: only that kind).
    #[arg(long, required_unless_present = "all")]
    kind: Option<CourseKind>,
    /// Metres: the overhang's clearance above the ground (overhanging), the obstacle's height
    /// (obstacle), or the clearance above the 0.25 m obstacle's top (combined).
    #[arg(
        long,
        value_name = "METRES",
        allow_negative_numbers = true,
        required_unless_present = "all",
        conflicts_with = "all"
    )]
    value: Option<f64>,
    /// Write every course of the grid (the three sweeps) into the --out folder, with a
    /// manifest.json.
    #[arg(long)]
    all: bool,
    /// The ground around the feature: flat, or rough (WFC ground from --seed; the feature's
    /// columns, the start and the goal tiles stay flat).
    #[arg(long, default_value = "flat")]
    background: Background,
    /// Seed of a rough background.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Course geometry and sweeps (RON); every field may be left out to keep its default.
    #[arg(long, value_name = "FILE.ron")]
    params: Option<PathBuf>,
    /// Output file, format by extension, or a folder (ending in / or existing) for --formats;
    /// with --all, the folder.
    #[arg(long, short, value_name = "FILE|DIR/")]
    out: PathBuf,
    /// File name stem inside an --out folder (default: the course's name, e.g.
    /// obstacle_0.20).
    #[arg(long, value_name = "STEM", conflicts_with = "all")]
    name: Option<String>,
    #[command(flatten)]
    export: ExportArgs,
}

/// Runs `terraingen course`.
pub fn run(args: &CourseArgs) -> Result<()> {
    let start = Instant::now();
    let params = match &args.params {
        Some(p) => CourseParams::load(p)?,
        None => CourseParams::default(),
    };
    let library = TileLibrary::default();
    let builder = CourseBuilder::new(&library, &params)?;
    let spec = |kind, value| CourseSpec {
        kind,
        value,
        background: args.background,
        seed: args.seed,
    };
    let options = args.export.options();
    match (args.kind, args.value) {
        (Some(kind), Some(value)) if !args.all => {
            let spec = spec(kind, value);
            let name = args.name.clone().unwrap_or_else(|| spec.name());
            check_name(&name)?;
            let output = Output::new(&args.out, args.export.formats.is_some())?;
            let artifacts = args.export.artifacts("all")?;
            let course = builder.build(&spec)?;
            let exporter = course.exporter(options)?;
            let files = output.write(&exporter, &artifacts, &name)?;
            let (s, g) = (course.start, course.goal);
            println!(
                "course {}: start ({}, {}, {}), goal ({}, {}, {}), {} solids, {} triangles, \
                 {:.2} s",
                spec.name(),
                s.x,
                s.y,
                s.z,
                g.x,
                g.y,
                g.z,
                course.terrain.solids.len(),
                exporter.mesh().triangle_count(),
                start.elapsed().as_secs_f64()
            );
            output.print(&files);
        }
        _ => {
            let specs: Vec<CourseSpec> = courses::grid(&params)
                .into_iter()
                .filter(|s| args.kind.is_none_or(|k| k == s.kind))
                .map(|s| spec(s.kind, s.value))
                .collect();
            let output = Output::new(&args.out, true)?;
            let artifacts = args.export.artifacts("obj,meta")?;
            let dir = output.dir();
            let manifest = in_new_dir(dir, || {
                write_all(&builder, &params, &specs, &artifacts, options, dir)
            })?;
            let files: Vec<_> = manifest
                .courses
                .iter()
                .flat_map(|c| c.files.iter().cloned())
                .collect();
            println!(
                "{} courses, {} files, {:.2} s; manifest {}",
                manifest.courses.len(),
                files.len(),
                start.elapsed().as_secs_f64(),
                dir.join(MANIFEST).display()
            );
            print_files(dir, &files);
        }
    }
    Ok(())
}

/// File name of the manifest of `--all`.
const MANIFEST: &str = "manifest.json";

/// Builds and writes every course of `specs` into `dir`, then the manifest, all or nothing.
fn write_all(
    builder: &CourseBuilder,
    params: &CourseParams,
    specs: &[CourseSpec],
    artifacts: &[terraingen::export::bundle::Artifact],
    options: ExportOptions,
    dir: &Path,
) -> Result<Manifest> {
    let built: Vec<terraingen::Result<(ManifestEntry, Staging)>> = specs
        .par_iter()
        .map(|spec| {
            let course = builder.build(spec)?;
            let exporter = course.exporter(options)?;
            let mut staging = Staging::default();
            let files = exporter.stage(artifacts, dir, &spec.name(), &mut staging)?;
            Ok((ManifestEntry::new(&course, files), staging))
        })
        .collect();
    let mut staging = Staging::default();
    let mut entries = Vec::new();
    for b in built {
        let (entry, one) = b?;
        staging.append(one);
        entries.push(entry);
    }
    let manifest = Manifest::new(params, entries);
    staging.stage(dir.join(MANIFEST), |w| {
        serde_json::to_writer_pretty(&mut *w, &manifest)?;
        w.write_all(b"\n")
    })?;
    staging.commit()?;
    Ok(manifest)
}
