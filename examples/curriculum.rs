//! A small training set the way a simulator integration would make it with the library:
//! one MuJoCo model, heightmap and metadata per difficulty level, plus a look at the
//! clearance map and the spawn points.
//!
//! Run with `cargo run --release --example curriculum -- out/curriculum`.

use terraingen::export::bundle::{ExportOptions, Exporter, Format};
use terraingen::levels::graded;
use terraingen::{Config, Generator, TileLibrary};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "out/curriculum".into());
    std::fs::create_dir_all(&dir)?;
    let library = TileLibrary::default();
    let base = Config {
        grid: (8, 8),
        ..Config::default()
    };
    let artifacts: Vec<_> = [Format::Mjcf, Format::Heightmap, Format::Meta]
        .iter()
        .flat_map(|f| f.artifacts())
        .copied()
        .collect();
    let levels = 4;
    for level in 0..levels {
        // easy ground and high overhangs at level 0, the full ranges at the top
        let config = graded(&base, &library, level, levels);
        let terrain = Generator::new(&library, &config)?.generate(level as u64)?;
        let exporter = Exporter::new(&terrain, &config, ExportOptions::default())?;
        let files = exporter.write(&artifacts, dir.as_ref(), &format!("level{level}"))?;
        let clearance = exporter.maps()?.clearance();
        let lowest = clearance.finite_range().map_or(f32::INFINITY, |r| r.0);
        let spawn = exporter.sites()?.spawns.first().copied();
        println!(
            "level {level}: {} overhangs, lowest clearance {lowest:.2} m, spawn {spawn:?}, {} files",
            terrain.overhangs().len(),
            files.len()
        );
    }
    Ok(())
}
