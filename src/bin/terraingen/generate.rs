//! The default command: one terrain into one file or a folder, with an optional picture.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use terraingen::export::bundle::{Artifact, Exporter};
use terraingen::export::Staging;
use terraingen::Generator;

use crate::flags::{parse_name, parse_seed, usage, ExportArgs, GenOptions};
use crate::output::{count, in_new_dir, print_file, Output};

/// Options of the default command, which generates one terrain.
#[derive(Args, Debug)]
pub(crate) struct GenerateArgs {
    /// Seed, an unsigned integer 0..=18446744073709551615; the same seed and config always
    /// give the same files.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Output file, format by extension (.obj .stl .ply .glb .usda .xml/.mjcf .urdf .npy
    /// .png .json), or a folder (ending in / or existing) for --formats (default obj,meta).
    #[arg(
        long,
        short,
        default_value = "out/terrain.obj",
        value_name = "FILE|DIR/"
    )]
    out: PathBuf,
    /// File name stem inside an --out folder (a single --out FILE names itself).
    #[arg(long, default_value = "terrain", value_name = "STEM", value_parser = parse_name)]
    name: String,
    /// Also write a top-down picture (PNG): relief, overhangs by clearance, spawn and goals.
    #[arg(long, value_name = "FILE.png")]
    preview: Option<PathBuf>,
    #[command(flatten)]
    gen: GenOptions,
    #[command(flatten)]
    export: ExportArgs,
}

/// Runs the default command.
pub(crate) fn run(args: &GenerateArgs) -> Result<()> {
    let start = Instant::now();
    let output = Output::new(&args.out, &args.export)?;
    if let Some(p) = &args.preview {
        if p.extension().map(|e| e.to_string_lossy().to_lowercase()) != Some("png".into()) {
            return Err(usage(format!(
                "--preview {} must name a .png file",
                p.display()
            )));
        }
        // the preview must not replace one of the other files
        output.check_clash(p, &args.name)?;
    }
    let config = args.gen.config()?;
    let options = args.export.checked_options(output.artifacts(), &config)?;
    let library = crate::load_library(args.gen.tiles.as_deref())?;
    let generator = Generator::new(&library, &config)?;
    let terrain = generator.generate(args.seed)?;
    let exporter = Exporter::new(&terrain, &config, options)?;
    // the preview is staged first and moved into place only once every other file is written
    let preview_dir = args
        .preview
        .as_ref()
        .map(|p| p.parent().unwrap_or(Path::new("")));
    let (files, preview) = in_new_dir(preview_dir.unwrap_or(Path::new("")), || {
        let mut staged = Staging::default();
        let preview = match &args.preview {
            Some(p) => {
                Some(staged.stage(p, |w| exporter.write_one(Artifact::Preview, &args.name, w))?)
            }
            None => None,
        };
        let files = output.write(&exporter, &args.name)?;
        staged.commit()?;
        Ok((files, preview))
    })?;
    let sites = exporter.sites()?;
    if sites.spawns.is_empty() || sites.goals.is_empty() {
        eprintln!(
            "warning: {} and {}: no place {} passes the `sites` test \
             (radius {} m, flatness {} m, standing clearance {} m); loosen it in the config",
            count(sites.spawns.len(), "spawn point", "spawn points"),
            count(sites.goals.len(), "goal point", "goal points"),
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
        "grid {}x{}, {}, {}, {}, {:.2} s",
        terrain.grid.width,
        terrain.grid.height,
        count(terrain.grid.distinct(), "distinct tile", "distinct tiles"),
        count(terrain.overhangs().len(), "overhang", "overhangs"),
        count(exporter.mesh().triangle_count(), "triangle", "triangles"),
        start.elapsed().as_secs_f64()
    );
    output.print(&files);
    if let (Some(p), Some(bytes)) = (&args.preview, preview) {
        print_file(p, bytes);
    }
    Ok(())
}
