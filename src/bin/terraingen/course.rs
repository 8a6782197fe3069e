//! `terraingen course`: one benchmark course, or the whole grid with a manifest.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use terraingen::courses::{
    self, Background, CourseBuilder, CourseKind, CourseParams, CourseSpec, MANIFEST_FILE,
};
use terraingen::Config;

use crate::flags::{flag_error, parse_name, parse_seed, ExportArgs};
use crate::output::{count, in_new_dir, print_files, Output};

/// Options of `terraingen course`.
#[derive(Args, Debug)]
pub struct CourseArgs {
    /// Which course: overhanging, obstacle, combined, tilted_pitch, tilted_roll,
    /// narrow_opening or procedural (with --all: only that kind).
    #[arg(long, required_unless_present = "all")]
    kind: Option<CourseKind>,
    /// Metres: the overhang's clearance above the ground (overhanging), the obstacle's height
    /// (obstacle), the clearance above the 0.25 m obstacle's top (combined), the clearance at
    /// the tilted plate's low edge (tilted_pitch, tilted_roll), the opening's width
    /// (narrow_opening); for procedural the index k of the held-out terrain (seed
    /// 1000000000 + k).
    #[arg(
        long,
        value_name = "METRES",
        allow_negative_numbers = true,
        required_unless_present = "all",
        conflicts_with = "all"
    )]
    value: Option<f64>,
    /// The second parameter of tilted_pitch and tilted_roll (the plate's angle, radians) and
    /// of narrow_opening (the opening's height, metres).
    #[arg(
        long,
        value_name = "NUMBER",
        allow_negative_numbers = true,
        conflicts_with = "all"
    )]
    second: Option<f64>,
    /// Write every course of every grid (the paper's three sweeps, the tilted ceilings, the
    /// narrow openings and the procedural set) into the --out folder, with a manifest.json.
    #[arg(long)]
    all: bool,
    /// The ground around the feature: flat, or rough (WFC ground from --seed; the feature's
    /// columns, the start and the goal tiles stay flat).
    #[arg(long, default_value = "flat")]
    background: Background,
    /// Seed of a rough background (an unsigned integer).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Course geometry and sweeps (RON); every field may be left out to keep its default.
    #[arg(long, value_name = "FILE.ron")]
    params: Option<PathBuf>,
    /// Load the tile families of a rough background from this folder of *.ron files instead
    /// of the built-in library.
    #[arg(long, value_name = "DIR")]
    tiles: Option<PathBuf>,
    /// Output file, format by extension, or a folder (ending in / or existing) for --formats
    /// (default obj,meta); default out/ (one course) or out/courses/ (--all, always a folder).
    #[arg(long, short, value_name = "FILE|DIR/")]
    out: Option<PathBuf>,
    /// File name stem inside an --out folder (default: the course's name, e.g.
    /// obstacle_0.20).
    #[arg(long, value_name = "STEM", conflicts_with = "all", value_parser = parse_name)]
    name: Option<String>,
    #[command(flatten)]
    export: ExportArgs,
}

/// `--out` of one course when not given.
const DEFAULT_OUT: &str = "out/";

/// `--out` of `--all` when not given.
const DEFAULT_OUT_ALL: &str = "out/courses/";

/// Runs `terraingen course`.
pub fn run(args: &CourseArgs) -> Result<()> {
    let start = Instant::now();
    let params = match &args.params {
        Some(p) => CourseParams::load(p)?,
        None => CourseParams::default(),
    };
    let spec = |kind, value| {
        let spec = CourseSpec {
            kind,
            value,
            background: args.background,
            seed: args.seed,
            second: args.second,
        };
        if kind == CourseKind::Procedural {
            // its seed is its terrain's; a fractional index is refused by check_spec
            CourseSpec {
                value,
                ..CourseSpec::procedural(value.max(0.0) as usize)
            }
        } else {
            spec
        }
    };
    // the export budgets depend only on the courses' extent
    let extent = Config {
        grid: params.grid,
        tile_size: params.tile_size,
        ..Config::default()
    };
    match (args.kind, args.value) {
        (Some(kind), Some(value)) if !args.all => {
            let field = format!("{kind} value");
            let second = format!("{kind} second value");
            let spec = spec(kind, value);
            params.check_spec(&spec).map_err(|e| {
                flag_error(
                    e,
                    &[(field.as_str(), "--value"), (second.as_str(), "--second")],
                )
            })?;
            let name = args.name.clone().unwrap_or_else(|| spec.name());
            let out = args.out.as_deref().unwrap_or(Path::new(DEFAULT_OUT));
            let output = Output::new(out, &args.export)?;
            let options = args.export.checked_options(output.artifacts(), &extent)?;
            let library = crate::load_library(args.tiles.as_deref())?;
            let builder = CourseBuilder::new(&library, &params)?;
            let course = builder.build(&spec)?;
            let exporter = course.exporter(options)?;
            let files = output.write(&exporter, &name)?;
            let (s, g) = (course.start, course.goal);
            println!(
                "course {}: start ({}, {}, {}), goal ({}, {}, {}), {}, {}, {:.2} s",
                spec.name(),
                s.x,
                s.y,
                s.z,
                g.x,
                g.y,
                g.z,
                count(course.terrain.solids().len(), "solid", "solids"),
                count(exporter.mesh().triangle_count(), "triangle", "triangles"),
                start.elapsed().as_secs_f64()
            );
            output.print(&files);
        }
        _ => {
            let kinds = args.kind.map_or(CourseKind::ALL.to_vec(), |k| vec![k]);
            let specs = courses::specs(&params, &kinds, args.background, args.seed);
            let out = args.out.as_deref().unwrap_or(Path::new(DEFAULT_OUT_ALL));
            let output = Output::folder(out, &args.export)?;
            let options = args.export.checked_options(output.artifacts(), &extent)?;
            let library = crate::load_library(args.tiles.as_deref())?;
            let builder = CourseBuilder::new(&library, &params)?;
            let dir = output.dir();
            let manifest = in_new_dir(dir, || {
                Ok(builder.write_all(&specs, output.artifacts(), options, dir)?)
            })?;
            let files: Vec<_> = manifest
                .courses
                .iter()
                .flat_map(|c| c.files.iter().cloned())
                .collect();
            println!(
                "{}, {}, {:.2} s; manifest {}",
                count(manifest.courses.len(), "course", "courses"),
                count(files.len(), "file", "files"),
                start.elapsed().as_secs_f64(),
                dir.join(MANIFEST_FILE).display()
            );
            print_files(dir, &files);
        }
    }
    Ok(())
}
