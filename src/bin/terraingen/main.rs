//! The `terraingen` command-line tool: generate a terrain in any export format (or several at
//! once), batches of terrains, previews, the tile library listing and the default config.

mod course;
#[cfg(feature = "eval")]
mod eval;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use terraingen::batch::{merge_manifests, Batch, BatchSpec, Shard};
use terraingen::export::bundle::{save, Artifact, ExportOptions, Exporter, Format, WrittenFile};
use terraingen::export::Staging;
use terraingen::preview::save_tile_sheets;
use terraingen::{Config, Generator, TileLibrary};

/// Procedural terrains with overhangs for legged robots in confined spaces.
#[derive(Parser, Debug)]
#[command(name = "terraingen", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    generate: GenerateArgs,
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
        /// Also render one picture per family, DIR/<family>.png, with all its tiles.
        #[arg(long, value_name = "DIR")]
        preview: Option<PathBuf>,
    },
    /// Print the full default config as RON, ready to edit and pass to --config.
    Config,
    /// Generate many terrains in parallel into a folder, with a resumable manifest.
    Batch(BatchArgs),
    /// Build a benchmark course (Overhanging, Obstacle, Combined), or the whole grid.
    Course(course::CourseArgs),
    /// Run policies on the benchmark courses and write success-rate tables.
    #[cfg(feature = "eval")]
    Eval(eval::EvalArgs),
    /// Join the shard manifests of a finished sharded batch into manifest.jsonl.
    Merge {
        /// The batch folder.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

/// How terrains are generated (shared by the single-terrain command and batch).
#[derive(Args, Debug)]
struct GenOptions {
    /// Grid size in tiles, WIDTHxHEIGHT (default 20x20).
    #[arg(long, value_name = "WxH", value_parser = parse_grid)]
    grid: Option<(usize, usize)>,
    /// Tile edge length in metres (default 2).
    #[arg(long, value_name = "METRES", allow_negative_numbers = true)]
    tile_size: Option<f64>,
    /// Config file (RON); `terraingen config` prints the defaults. Flags override it.
    #[arg(long, value_name = "FILE.ron")]
    config: Option<PathBuf>,
    /// Ground only, no overhangs.
    #[arg(long)]
    no_overhangs: bool,
    /// Load the tile families from this folder of *.ron files instead of the built-in library.
    #[arg(long, value_name = "DIR")]
    tiles: Option<PathBuf>,
}

/// How files are written (shared by the single-terrain command, batch and course).
#[derive(Args, Debug)]
pub(crate) struct ExportArgs {
    /// Formats to write into the --out folder, comma-separated: obj, stl, ply, glb, usda,
    /// mjcf, urdf, heightmap, clearance, voxels, preview, meta, or all.
    #[arg(long, value_name = "LIST")]
    pub(crate) formats: Option<String>,
    /// Heightmap and clearance map cell size, metres.
    #[arg(
        long,
        value_name = "METRES",
        default_value_t = 0.05,
        allow_negative_numbers = true
    )]
    resolution: f32,
    /// Voxel edge length, metres.
    #[arg(
        long,
        value_name = "METRES",
        default_value_t = 0.1,
        allow_negative_numbers = true
    )]
    voxel_size: f32,
    /// Write the OBJ with Y up (x, z, -y) instead of Z up.
    #[arg(long)]
    y_up: bool,
}

/// Options of the default command, which generates one terrain.
#[derive(Args, Debug)]
struct GenerateArgs {
    /// Seed; the same seed and config always give the same files.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file, format by extension (.obj .stl .ply .glb .usda .xml/.mjcf .urdf .npy
    /// .png .json), or a folder (ending in / or existing) for --formats.
    #[arg(
        long,
        short,
        default_value = "out/terrain.obj",
        value_name = "FILE|DIR/"
    )]
    out: PathBuf,
    /// File name stem inside an --out folder (a single --out FILE names itself).
    #[arg(long, default_value = "terrain", value_name = "STEM")]
    name: String,
    /// Also write a top-down picture (PNG): relief, overhangs by clearance, spawn and goals.
    #[arg(long, value_name = "FILE.png")]
    preview: Option<PathBuf>,
    #[command(flatten)]
    gen: GenOptions,
    #[command(flatten)]
    export: ExportArgs,
}

/// Options of `terraingen batch`.
#[derive(Args, Debug)]
struct BatchArgs {
    /// Number of terrains.
    #[arg(long)]
    count: usize,
    /// Batch seed; terrain k gets a seed derived from (seed, k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
    /// Make only terrains k with k mod n = i (e.g. a job array index: 0/4 .. 3/4).
    #[arg(long, value_name = "i/n")]
    shard: Option<String>,
    /// Threads (default: all cores).
    #[arg(long, short, value_name = "J")]
    jobs: Option<usize>,
    /// Difficulty levels: terrain k is level k mod L, from easy (0) to the full ranges (L-1).
    #[arg(long, value_name = "L", default_value_t = 1)]
    levels: usize,
    #[command(flatten)]
    gen: GenOptions,
    #[command(flatten)]
    export: ExportArgs,
}

fn parse_grid(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("`{s}` is not a grid size; expected WIDTHxHEIGHT such as 20x20");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(format!(
            "grid {w}x{h} has no cells; both sides must be at least 1"
        ));
    }
    Ok((w, h))
}

fn load_library(dir: Option<&Path>) -> Result<TileLibrary> {
    Ok(match dir {
        Some(d) => TileLibrary::load(d)?,
        None => TileLibrary::default(),
    })
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Tiles {
            json,
            tiles,
            preview,
        }) => print_tiles(json, tiles.as_deref(), preview.as_deref()),
        Some(Command::Config) => {
            println!("{}", Config::default().to_ron());
            Ok(())
        }
        Some(Command::Batch(args)) => run_batch(&args),
        Some(Command::Course(args)) => course::run(&args),
        #[cfg(feature = "eval")]
        Some(Command::Eval(args)) => eval::run(&args),
        Some(Command::Merge { dir }) => merge_manifests(&dir)
            .map(|p| {
                println!("{}", p.display());
            })
            .map_err(Into::into),
        None => run_generate(&cli.generate),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn print_tiles(json: bool, dir: Option<&Path>, preview: Option<&Path>) -> Result<()> {
    let lib = load_library(dir)?;
    if let Some(out) = preview {
        let paths = save_tile_sheets(&lib, out)?;
        eprintln!("wrote {} tile sheets to {}", paths.len(), out.display());
    }
    if json {
        let families: serde_json::Map<String, serde_json::Value> = lib
            .families()
            .iter()
            .map(|f| (f.name.clone(), f.count.into()))
            .collect();
        let out = serde_json::json!({ "total": lib.len(), "families": families });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    let width = lib
        .families()
        .iter()
        .map(|f| f.name.len())
        .max()
        .unwrap_or(6)
        .max(6);
    println!(
        "{:<width$}  {:>5}  {:>6}  {:>7}  description",
        "family", "tiles", "weight", "dropped"
    );
    for f in lib.families() {
        println!(
            "{:<width$}  {:>5}  {:>6}  {:>7}  {}",
            f.name, f.count, f.weight, f.duplicates, f.description
        );
    }
    println!("{:<width$}  {:>5}", "total", lib.len());
    println!(
        "(dropped: expanded variants whose geometry repeats an earlier tile, e.g. rotations of a \
         symmetric tile)"
    );
    Ok(())
}

impl GenOptions {
    fn config(&self) -> Result<Config> {
        let mut config = match &self.config {
            Some(p) => Config::load(p)?,
            None => Config::default(),
        };
        if let Some(g) = self.grid {
            config.grid = g;
        }
        if let Some(s) = self.tile_size {
            config.tile_size = s;
        }
        if self.no_overhangs {
            config.overhangs = None;
        }
        config.validate()?;
        Ok(config)
    }
}

impl ExportArgs {
    pub(crate) fn options(&self) -> ExportOptions {
        ExportOptions {
            resolution: self.resolution,
            voxel_size: self.voxel_size,
            y_up: self.y_up,
        }
    }

    pub(crate) fn artifacts(&self, default: &str) -> Result<Vec<Artifact>> {
        let formats = Format::parse_list(self.formats.as_deref().unwrap_or(default))?;
        Ok(formats
            .iter()
            .flat_map(|f| f.artifacts())
            .copied()
            .collect())
    }
}

fn create_dir(dir: &Path) -> Result<()> {
    if !dir.as_os_str().is_empty() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    Ok(())
}

/// Runs `write` after creating `dir` (and any missing parents) if needed; if it fails, the
/// folders it created are removed again (they are empty: writes are all-or-nothing).
pub(crate) fn in_new_dir<T>(dir: &Path, write: impl FnOnce() -> Result<T>) -> Result<T> {
    let created: Vec<&Path> = dir
        .ancestors()
        .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
        .collect();
    create_dir(dir)?;
    let result = write();
    if result.is_err() {
        for d in created {
            let _ = std::fs::remove_dir(d);
        }
    }
    result
}

/// Fails unless `name` is a plain file name stem (for `--name`).
pub(crate) fn check_name(name: &str) -> Result<()> {
    if name.trim().is_empty()
        || name.trim() != name
        || name.starts_with('.')
        || name.contains(['/', '\\', std::path::MAIN_SEPARATOR])
    {
        bail!(
            "--name `{name}` must be a plain file name stem (no folders, not empty, not starting \
             with a dot), e.g. terrain"
        );
    }
    Ok(())
}

/// Where `--out` puts one terrain's files: one file whose format follows its extension, or a
/// folder (with `--formats`, a trailing slash, or an existing folder).
pub(crate) struct Output {
    /// The `--out` path.
    pub(crate) path: PathBuf,
    /// Whether it is a folder.
    pub(crate) as_dir: bool,
}

impl Output {
    /// Checks `--out` before any work is done (`formats`: whether `--formats` was given).
    pub(crate) fn new(path: &Path, formats: bool) -> Result<Output> {
        let trailing_slash = path
            .as_os_str()
            .to_string_lossy()
            .ends_with(['/', std::path::MAIN_SEPARATOR]);
        let as_dir = formats || path.is_dir() || trailing_slash;
        if !as_dir {
            // fail on an unknown extension before doing any work
            Artifact::from_path(path)?;
        } else if !trailing_slash && path.extension().is_some() && !path.is_dir() {
            bail!(
                "--formats writes several files into a folder, but --out {} looks like a file; \
                 give a folder such as out/",
                path.display()
            );
        }
        Ok(Output {
            path: path.to_path_buf(),
            as_dir,
        })
    }

    /// The folder the files go into.
    pub(crate) fn dir(&self) -> &Path {
        if self.as_dir {
            &self.path
        } else {
            self.path.parent().unwrap_or(Path::new(""))
        }
    }

    /// Writes `artifacts` named after `name` into the folder, or the one file, creating the
    /// folder if needed (and removing it again if writing fails).
    pub(crate) fn write(
        &self,
        exporter: &Exporter,
        artifacts: &[Artifact],
        name: &str,
    ) -> Result<Vec<WrittenFile>> {
        in_new_dir(self.dir(), || {
            Ok(if self.as_dir {
                exporter.write(artifacts, &self.path, name)?
            } else {
                save(exporter, &self.path)?
            })
        })
    }

    /// Prints every file written, with its size.
    pub(crate) fn print(&self, files: &[WrittenFile]) {
        print_files(self.dir(), files);
    }
}

/// Prints `files`, written into `dir`, one a line with its size.
pub(crate) fn print_files(dir: &Path, files: &[WrittenFile]) {
    for f in files {
        println!("  {} ({} bytes)", dir.join(&f.path).display(), f.bytes);
    }
}

fn run_generate(args: &GenerateArgs) -> Result<()> {
    let start = Instant::now();
    check_name(&args.name)?;
    let output = Output::new(&args.out, args.export.formats.is_some())?;
    let as_dir = output.as_dir;
    let artifacts = args.export.artifacts("all")?;
    if let Some(p) = &args.preview {
        if p.extension().map(|e| e.to_string_lossy().to_lowercase()) != Some("png".into()) {
            bail!("--preview {} must name a .png file", p.display());
        }
        // the preview must not replace one of the other files
        let mut outputs: Vec<PathBuf> = if as_dir {
            let mut names: Vec<Artifact> = artifacts.clone();
            if names.contains(&Artifact::Urdf) {
                names.push(Artifact::Obj);
            }
            names
                .iter()
                .map(|a| args.out.join(a.file_name(&args.name)))
                .collect()
        } else {
            vec![args.out.clone()]
        };
        if !as_dir && Artifact::from_path(&args.out)? == Artifact::Urdf {
            let stem = args.out.file_stem().unwrap_or_default().to_string_lossy();
            outputs.push(args.out.with_file_name(Artifact::Obj.file_name(&stem)));
        }
        fn parts(p: &Path) -> Vec<std::path::Component<'_>> {
            p.components()
                .filter(|c| *c != std::path::Component::CurDir)
                .collect()
        }
        let same = |a: &Path, b: &Path| parts(a) == parts(b);
        if let Some(clash) = outputs.iter().find(|o| same(o, p)) {
            bail!(
                "--preview {} would overwrite an output file ({}); give the picture another name",
                p.display(),
                clash.display()
            );
        }
    }
    let config = args.gen.config()?;
    let library = load_library(args.gen.tiles.as_deref())?;
    let generator = Generator::new(&library, &config)?;
    let terrain = generator.generate(args.seed)?;
    let exporter = Exporter::new(&terrain, &config, args.export.options())?;
    // the preview is staged first and moved into place only once every other file is written
    let preview_dir = args
        .preview
        .as_ref()
        .map(|p| p.parent().unwrap_or(Path::new("")));
    let files = in_new_dir(preview_dir.unwrap_or(Path::new("")), || {
        let mut staged = Staging::default();
        if let Some(p) = &args.preview {
            staged.stage(p, |w| exporter.write_one(Artifact::Preview, &args.name, w))?;
        }
        let files = output.write(&exporter, &artifacts, &args.name)?;
        staged.commit()?;
        Ok(files)
    })?;
    let sites = exporter.sites()?;
    if sites.spawns.is_empty() || sites.goals.is_empty() {
        eprintln!(
            "warning: {} spawn and {} goal points: no place {} passes the `sites` test \
             (radius {} m, flatness {} m, standing clearance {} m); loosen it in the config",
            sites.spawns.len(),
            sites.goals.len(),
            if sites.spawns.is_empty() {
                "in the spawn area"
            } else {
                "on the whole terrain"
            },
            config.sites.radius,
            config.sites.flatness,
            config.sites.standing_clearance
        );
    }
    println!(
        "grid {}x{}, {} distinct tiles, {} overhangs, {} triangles, {:.2} s",
        terrain.grid.width,
        terrain.grid.height,
        terrain.grid.distinct(),
        terrain.overhangs.len(),
        exporter.mesh().triangle_count(),
        start.elapsed().as_secs_f64()
    );
    output.print(&files);
    if let Some(p) = &args.preview {
        println!("  {} (preview)", p.display());
    }
    Ok(())
}

/// A rayon pool of `jobs` threads (default: one per core).
pub(crate) fn thread_pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        if j == 0 {
            bail!("--jobs 0: give at least 1 thread");
        }
        pool = pool.num_threads(j);
    }
    pool.build().context("cannot start the worker threads")
}

/// A progress bar over `total` items called `unit`, with rate, elapsed time and ETA.
pub(crate) fn progress_bar(total: usize, unit: &str) -> Result<ProgressBar> {
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  elapsed {{elapsed}}  ETA {{eta}}"
        ))
        .context("progress bar template")?,
    );
    Ok(bar)
}

fn run_batch(args: &BatchArgs) -> Result<()> {
    let start = Instant::now();
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let config = args.gen.config()?;
    let library = load_library(args.gen.tiles.as_deref())?;
    let spec = BatchSpec {
        count: args.count,
        seed: args.seed,
        levels: args.levels,
        artifacts: args.export.artifacts("obj,meta")?,
        options: args.export.options(),
        config,
    };
    let pool = thread_pool(args.jobs)?;
    let batch = Batch::new(&library, spec, shard, &args.out)?;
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
            "warning: {} terrains have no spawn or no goal point (manifest stats spawns/goals = 0), \
             e.g. index {}; loosen the config's `sites` or lower the overhang density",
            bare.len(),
            bare[0]
        );
    }
    println!(
        "{}: {} terrains ({} made now, {} already there), {:.1} s; manifest {}",
        args.out.display(),
        entries.len(),
        total - done_before,
        done_before,
        start.elapsed().as_secs_f64(),
        batch.manifest_path().display()
    );
    Ok(())
}
