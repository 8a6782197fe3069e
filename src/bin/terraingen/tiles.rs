//! `terraingen tiles`: the tile families with their tile counts, as a table or JSON, and
//! optionally one picture per family.

use std::path::Path;

use anyhow::Result;
use terraingen::preview::save_tile_sheets;

use crate::load_library;
use crate::output::count;

/// Runs `terraingen tiles`.
pub(crate) fn run(json: bool, dir: Option<&Path>, preview: Option<&Path>) -> Result<()> {
    let lib = load_library(dir)?;
    if let Some(out) = preview {
        let paths = save_tile_sheets(&lib, out)?;
        eprintln!(
            "wrote {} to {}",
            count(paths.len(), "tile sheet", "tile sheets"),
            out.display()
        );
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
