//! Generates one terrain with the library API and writes it as OBJ.
//!
//! Run with `cargo run --release --example generate -- 7 out/example.obj`.

use terraingen::export::obj::{save_obj, ObjOptions};
use terraingen::{generate, Config, TileLibrary};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(7);
    let out = args.next().unwrap_or_else(|| "out/example.obj".into());

    // The built-in 1570-tile library and the default config, on a smaller 10 x 10 grid.
    let library = TileLibrary::default();
    let config = Config {
        grid: (10, 10),
        ..Config::default()
    };
    let terrain = generate(&library, &config, seed)?;

    for o in terrain.overhangs().iter().take(3) {
        println!(
            "{:?} at ({:.2}, {:.2}, {:.2}), size {:.2} x {:.2} x {:.2}, clearance {:.2} m",
            o.kind, o.center.x, o.center.y, o.center.z, o.size.x, o.size.y, o.size.z, o.clearance
        );
    }
    let mesh = terrain.to_mesh();
    save_obj(
        &out,
        &mesh,
        ObjOptions::default(),
        &[format!("seed {seed}")],
    )?;
    println!(
        "{out}: {} solids, {} overhangs, {} triangles",
        terrain.solids().len(),
        terrain.overhangs().len(),
        mesh.triangle_count()
    );
    Ok(())
}
