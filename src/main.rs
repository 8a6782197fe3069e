//! The `terraingen` command-line tool: generate a terrain, list the tile library, print the
//! default config.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use terraingen::export::obj::{save_obj, ObjOptions};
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
    },
    /// Print the full default config as RON, ready to edit and pass to --config.
    Config,
}

/// Options of the default command, which generates one terrain.
#[derive(Args, Debug)]
struct GenerateArgs {
    /// Seed; the same seed and config always give the same file.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file; the format follows the extension (.obj).
    #[arg(long, short, default_value = "out/terrain.obj", value_name = "FILE")]
    out: PathBuf,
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
    /// Write Y-up coordinates (x, z, -y) instead of Z-up.
    #[arg(long)]
    y_up: bool,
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
        Some(Command::Tiles { json, tiles }) => print_tiles(json, tiles.as_deref()),
        Some(Command::Config) => {
            println!("{}", Config::default().to_ron());
            Ok(())
        }
        None => run_generate(&cli.generate),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn print_tiles(json: bool, dir: Option<&Path>) -> Result<()> {
    let lib = load_library(dir)?;
    if json {
        let families: serde_json::Map<String, serde_json::Value> = lib
            .families
            .iter()
            .map(|f| (f.name.clone(), f.count.into()))
            .collect();
        let out = serde_json::json!({ "total": lib.len(), "families": families });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    let width = lib
        .families
        .iter()
        .map(|f| f.name.len())
        .max()
        .unwrap_or(6)
        .max(6);
    println!(
        "{:<width$}  {:>5}  {:>6}  {:>7}  description",
        "family", "tiles", "weight", "dropped"
    );
    for f in &lib.families {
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

fn run_generate(args: &GenerateArgs) -> Result<()> {
    let start = Instant::now();
    let ext = args
        .out
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase());
    if ext.as_deref() != Some("obj") {
        bail!(
            "cannot write {}: unknown output format `{}` (supported: .obj)",
            args.out.display(),
            ext.map(|e| format!(".{e}"))
                .unwrap_or_else(|| "no extension".into())
        );
    }
    let mut config = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    if let Some(g) = args.grid {
        config.grid = g;
    }
    if let Some(s) = args.tile_size {
        config.tile_size = s;
    }
    if args.no_overhangs {
        config.overhangs = None;
    }
    let library = load_library(args.tiles.as_deref())?;
    let generator = Generator::new(&library, &config)?;
    let terrain = generator.generate(args.seed)?;
    let mesh = terrain.to_mesh();
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    let header = vec![
        format!("terraingen {}", env!("CARGO_PKG_VERSION")),
        format!(
            "seed {} grid {}x{} tile_size {}",
            args.seed, config.grid.0, config.grid.1, config.tile_size
        ),
    ];
    save_obj(&args.out, &mesh, ObjOptions { y_up: args.y_up }, &header)?;
    println!(
        "{}: grid {}x{}, {} distinct tiles, {} overhangs, {} triangles, {:.2} s",
        args.out.display(),
        terrain.grid.width,
        terrain.grid.height,
        terrain.grid.distinct(),
        terrain.overhangs.len(),
        mesh.triangle_count(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
