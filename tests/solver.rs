//! WFC on the default library: solved grids are compatible everywhere, constraints hold, large
//! grids always solve, and contradictory constraints fail fast with a clear error.

use proptest::prelude::*;
use terraingen::config::FixedCell;
use terraingen::wfc::WfcError;
use terraingen::{Config, Error, Generator, TileLibrary};

fn library() -> &'static TileLibrary {
    static LIB: std::sync::OnceLock<TileLibrary> = std::sync::OnceLock::new();
    LIB.get_or_init(TileLibrary::default)
}

/// Checks every neighbour pair of a solved grid from the tiles' geometry, independently of the
/// solver's rules: along every shared edge, the ground on both sides has the same height at
/// every 0.1 m sample (within the 1 cm quantum).
fn assert_seams_match(lib: &TileLibrary, w: usize, h: usize, tiles: &[usize]) {
    let m = 20;
    for y in 0..h {
        for x in 0..w {
            let a = &lib.tiles()[tiles[y * w + x]].shape;
            // the +x and the +y neighbour; `at(s, t)` is the point s across, t along the seam
            let right =
                (x + 1 < w).then(|| (x + 1, y, (|s, t| (s, t)) as fn(f64, f64) -> (f64, f64)));
            let up = (y + 1 < h).then(|| (x, y + 1, (|s, t| (t, s)) as fn(f64, f64) -> (f64, f64)));
            for (nx, ny, at) in [right, up].into_iter().flatten() {
                let b = &lib.tiles()[tiles[ny * w + nx]].shape;
                for k in 0..m {
                    let t = (k as f64 + 0.5) / m as f64;
                    let (ua, va) = at(1.0 - 1e-7, t);
                    let (ub, vb) = at(1e-7, t);
                    let (ha, hb) = (a.top(ua, va), b.top(ub, vb));
                    assert!(
                        (ha - hb).abs() <= 0.01,
                        "seam between ({x},{y}) and ({nx},{ny}) at {t}: {ha} vs {hb}"
                    );
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn solved_grids_are_compatible_everywhere(seed in any::<u64>(), w in 1usize..14, h in 1usize..14) {
        let lib = library();
        let config = Config { grid: (w, h), overhangs: None, ..Config::default() };
        let g = Generator::new(lib, &config).unwrap();
        let s = g.solve_grid(seed).unwrap();
        prop_assert_eq!(s.tiles.len(), w * h);
        assert_seams_match(lib, w, h, &s.tiles);
        // the spawn tile stands at the middle of the west column
        prop_assert_eq!(lib.tiles()[s.tiles[(h / 2) * w]].name.as_str(), "flat_h0");
    }
}

#[test]
fn twenty_seeds_at_50x50_all_solve() {
    let lib = library();
    let config = Config {
        grid: (50, 50),
        overhangs: None,
        ..Config::default()
    };
    let g = Generator::new(lib, &config).unwrap();
    let mut distinct = std::collections::HashSet::new();
    for seed in 0..20 {
        let s = g
            .solve_grid(seed)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_seams_match(lib, 50, 50, &s.tiles);
        distinct.insert(s.tiles);
    }
    assert_eq!(distinct.len(), 20, "different seeds give different grids");
}

#[test]
fn fixed_cells_border_and_weights_are_honoured() {
    let lib = library();
    let config = Config {
        grid: (8, 6),
        overhangs: None,
        border: Some(0.5),
        spawn: None,
        fixed: vec![FixedCell {
            x: 4,
            y: 3,
            tile: "stairs_n3_r0.15_h0.20_rot0".into(),
        }],
        family_weights: [("rough".to_string(), 0.0)].into_iter().collect(),
        ..Config::default()
    };
    let g = Generator::new(lib, &config).unwrap();
    for seed in 0..5 {
        let s = g.solve_grid(seed).unwrap();
        assert_seams_match(lib, 8, 6, &s.tiles);
        assert_eq!(
            lib.tile(s.tiles[3 * 8 + 4]).name,
            "stairs_n3_r0.15_h0.20_rot0"
        );
        for (k, &t) in s.tiles.iter().enumerate() {
            let (x, y) = (k % 8, k / 8);
            let shape = &lib.tiles()[t].shape;
            let fam = &lib.families()[lib.tiles()[t].family].name;
            assert_ne!(fam, "rough", "weight 0 families are never chosen");
            let outer: Vec<(f64, f64)> = (0..10)
                .flat_map(|i| {
                    let q = (i as f64 + 0.5) / 10.0;
                    let mut v = Vec::new();
                    if x == 0 {
                        v.push((1e-7, q));
                    }
                    if x == 7 {
                        v.push((1.0 - 1e-7, q));
                    }
                    if y == 0 {
                        v.push((q, 1e-7));
                    }
                    if y == 5 {
                        v.push((q, 1.0 - 1e-7));
                    }
                    v
                })
                .collect();
            for (u, v) in outer {
                assert!(
                    (shape.top(u, v) - 0.5).abs() < 0.005,
                    "border cell ({x},{y})"
                );
            }
        }
    }
}

#[test]
fn incompatible_fixed_neighbours_are_reported_not_hung() {
    let lib = library();
    let config = Config {
        grid: (20, 20),
        overhangs: None,
        fixed: vec![
            FixedCell {
                x: 5,
                y: 5,
                tile: "flat_h0".into(),
            },
            FixedCell {
                x: 6,
                y: 5,
                tile: "flat_h1".into(),
            },
        ],
        ..Config::default()
    };
    let err = terraingen::generate(lib, &config, 1).unwrap_err();
    match &err {
        Error::Wfc(WfcError::Unsatisfiable(msg)) => assert!(msg.contains("cell ("), "{msg}"),
        other => panic!("expected an unsatisfiable error, got {other}"),
    }
}

#[test]
fn unknown_tile_names_are_reported() {
    let lib = library();
    let config = Config {
        fixed: vec![FixedCell {
            x: 0,
            y: 0,
            tile: "stairs_up_banana".into(),
        }],
        ..Config::default()
    };
    let err = terraingen::generate(lib, &config, 1).unwrap_err();
    assert!(
        err.to_string().contains("unknown tile `stairs_up_banana`"),
        "{err}"
    );
}
