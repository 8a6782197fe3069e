//! The default tile library: its size, distinctness, names, dead tiles, and user families.

use std::collections::HashSet;

use terraingen::connectivity::{Connectivity, ConnectivityConfig};
use terraingen::wfc::{solve, Problem, SolveOptions};
use terraingen::TileLibrary;

#[test]
fn default_library_has_exactly_1570_distinct_tile_types() {
    let lib = TileLibrary::default();
    assert_eq!(lib.len(), 1570);
    let total: usize = lib.families.iter().map(|f| f.count).sum();
    assert_eq!(total, 1570);
    // distinct geometry, checked independently of the library's own fingerprint: the top
    // surfaces differ somewhere on a 61 x 61 grid of points offset from every cell centre
    let n = 61;
    let surfaces: HashSet<Vec<i64>> = lib
        .tiles
        .iter()
        .map(|t| {
            (0..n * n)
                .map(|k| {
                    let (u, v) = (
                        (k % n) as f64 / (n - 1) as f64,
                        (k / n) as f64 / (n - 1) as f64,
                    );
                    (t.shape.top(u * 0.998 + 0.001, v * 0.998 + 0.001) * 1e4).round() as i64
                })
                .collect()
        })
        .collect();
    assert_eq!(surfaces.len(), 1570, "two tile types have the same surface");
    let names: HashSet<&str> = lib.tiles.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names.len(), 1570);
    assert!(
        lib.families.len() >= 15,
        "steps, stairs, ramps, rough, pits, gaps, ..."
    );
}

#[test]
fn tile_names_say_what_a_tile_is() {
    let lib = TileLibrary::default();
    for name in [
        "flat_h0",
        "flat_h0.25",
        "stairs_n4_r0.15_h0.20_rot90",
        "step_r0.10_h0_rot270",
        "ramp_rise0.60_h0.40_rot180",
        "rough_a0.04_f6_h0.30",
        "gap_w0.10_d0.45_h0.60_rot90",
    ] {
        assert!(lib.index_of(name).is_some(), "{name} missing");
    }
    let t = &lib.tiles[lib.index_of("stairs_n4_r0.15_h0.20_rot90").unwrap()];
    assert_eq!(t.rotation, 90);
    assert_eq!(lib.families[t.family].name, "stairs");
    // rotated 90 degrees counter-clockwise, the flight rises toward +y: 4 treads of 0.15 m
    assert!((t.shape.top(0.5, 0.1) - 0.20).abs() < 1e-9);
    assert!((t.shape.top(0.5, 0.9) - (0.20 + 3.0 * 0.15)).abs() < 1e-9);
}

#[test]
fn tile_heights_are_plausible_for_a_quadruped() {
    let lib = TileLibrary::default();
    let (lo, hi) = lib.height_range();
    assert!(lo >= -0.45 && hi <= 1.5, "{lo} {hi}");
    for t in &lib.tiles {
        // no riser inside a tile taller than 0.3 m except pits/gaps, which are meant as obstacles
        let fam = lib.families[t.family].name.as_str();
        if ["pit", "gap", "gap_end", "narrow_path"].contains(&fam) {
            continue;
        }
        let n = 40;
        for j in 0..n {
            for i in 0..n - 1 {
                let (u0, u1, v) = (
                    i as f64 / n as f64,
                    (i + 1) as f64 / n as f64,
                    j as f64 / n as f64,
                );
                let (a, b) = (t.shape.top(u0, v), t.shape.top(u1, v));
                assert!((a - b).abs() <= 0.3 + 1e-9, "{}: jump {a} -> {b}", t.name);
            }
        }
    }
}

/// Every default tile can stand at the centre of some valid 3x3 patch.
#[test]
fn no_dead_tiles() {
    let lib = TileLibrary::default();
    let conn = Connectivity::new(&lib, &ConnectivityConfig::default(), 2.0).unwrap();
    let weights = vec![1.0; lib.len()];
    let mut dead = Vec::new();
    for t in 0..lib.len() {
        let problem = Problem {
            rules: &conn.rules,
            width: 3,
            height: 3,
            weights: weights.clone(),
            restrictions: vec![(4, vec![t])],
            excluded: vec![],
        };
        match solve(&problem, t as u64, &SolveOptions::default()) {
            Ok(s) => {
                assert_eq!(s.tiles[4], t);
                for y in 0..3 {
                    for x in 0..3 {
                        let a = s.tiles[y * 3 + x];
                        if x < 2 {
                            assert!(conn.rules.compatible(a, 0, s.tiles[y * 3 + x + 1]));
                        }
                        if y < 2 {
                            assert!(conn.rules.compatible(a, 1, s.tiles[(y + 1) * 3 + x]));
                        }
                    }
                }
            }
            Err(_) => dead.push(lib.tiles[t].name.clone()),
        }
    }
    assert!(dead.is_empty(), "dead tiles: {dead:?}");
}

#[test]
fn user_families_load_from_a_folder_without_rust_code() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("flat.ron"),
        r#"Family(name: "flat", params: {"h": [0.0, 0.1]}, label: "h{h}", ground: Raster(cells: 1, height: "h"))"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("kerb.ron"),
        r#"// a new family: a 0.1 m kerb along one edge
        Family(
            name: "kerb",
            description: "flat at 0 with a raised strip at +x",
            rotations: [0, 90, 180, 270],
            ground: Raster(cells: 10, height: "0.1 * (u > 0.9)"),
        )"#,
    )
    .unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a family").unwrap();
    let lib = TileLibrary::load(dir.path()).unwrap();
    assert_eq!(lib.families.len(), 2);
    assert_eq!(lib.len(), 2 + 4);
    assert!(lib.index_of("kerb_rot180").is_some());
}
