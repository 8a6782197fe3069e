//! WFC on the default library: solved grids are compatible everywhere, constraints hold, large
//! grids always solve, and contradictory constraints fail fast with a clear error.

use proptest::prelude::*;
use terraingen::config::FixedCell;
use terraingen::generate::World;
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

/// A config solved by the chunked solver at any size: chunks of `chunk` cells.
fn chunked(w: usize, h: usize, chunk: usize) -> Config {
    let mut c = Config {
        grid: (w, h),
        overhangs: None,
        ..Config::default()
    };
    c.wfc.chunk = chunk;
    c.wfc.chunked_above = 0;
    c
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn chunked_grids_are_compatible_everywhere(seed in any::<u64>(), w in 9usize..44, h in 9usize..44) {
        let lib = library();
        let g = Generator::new(lib, &chunked(w, h, 8)).unwrap();
        let s = g.solve_grid(seed).unwrap();
        prop_assert_eq!((s.width, s.height, s.tiles.len()), (w, h, w * h));
        assert_seams_match(lib, w, h, &s.tiles);
        prop_assert_eq!(lib.tiles()[s.tiles[(h / 2) * w]].name.as_str(), "flat_h0");
    }
}

#[test]
fn chunked_grids_of_several_sizes_are_compatible_across_seams() {
    let lib = library();
    // multiples and non-multiples of the chunk, one chunk wide, a last chunk of 1 to 3 cells
    for (w, h, chunk) in [
        (64, 64, 16),
        (65, 33, 16),
        (50, 17, 8),
        (34, 90, 32),
        (17, 9, 8),
    ] {
        let g = Generator::new(lib, &chunked(w, h, chunk)).unwrap();
        let s = g.solve_grid(w as u64).unwrap();
        assert_seams_match(lib, w, h, &s.tiles);
    }
}

#[test]
fn chunked_grids_honour_fixed_cells_border_weights_and_exclusions() {
    let lib = library();
    let (w, h) = (37, 29);
    let mut config = Config {
        border: Some(0.5),
        spawn: None,
        fixed: vec![
            FixedCell {
                x: 16,
                y: 8,
                tile: "stairs_n3_r0.15_h0.20_rot0".into(),
            },
            FixedCell {
                x: 30,
                y: 20,
                tile: "flat_h0.60".into(),
            },
        ],
        family_weights: [("rough".to_string(), 0.0)].into_iter().collect(),
        max_riser: Some(0.15),
        ..chunked(w, h, 8)
    };
    config.overhangs = None;
    let g = Generator::new(lib, &config).unwrap();
    for seed in 0..3 {
        let s = g.solve_grid(seed).unwrap();
        assert_seams_match(lib, w, h, &s.tiles);
        assert_eq!(
            lib.tile(s.tiles[8 * w + 16]).name,
            "stairs_n3_r0.15_h0.20_rot0"
        );
        assert_eq!(lib.tile(s.tiles[20 * w + 30]).name, "flat_h0.60");
        for (k, &t) in s.tiles.iter().enumerate() {
            let (x, y) = (k % w, k / w);
            let tile = &lib.tiles()[t];
            assert_ne!(
                lib.families()[tile.family].name,
                "rough",
                "weight 0 family at ({x},{y})"
            );
            assert!(lib.risers()[t] <= 0.15 + 1e-6, "excluded tile at ({x},{y})");
            let mut outer = Vec::new();
            for i in 0..10 {
                let q = (i as f64 + 0.5) / 10.0;
                if x == 0 {
                    outer.push((1e-7, q));
                }
                if x == w - 1 {
                    outer.push((1.0 - 1e-7, q));
                }
                if y == 0 {
                    outer.push((q, 1e-7));
                }
                if y == h - 1 {
                    outer.push((q, 1.0 - 1e-7));
                }
            }
            for (u, v) in outer {
                assert!(
                    (tile.shape.top(u, v) - 0.5).abs() < 0.005,
                    "border cell ({x},{y})"
                );
            }
        }
    }
}

#[test]
fn chunked_solve_is_the_same_on_one_and_two_threads() {
    let lib = library();
    let g = Generator::new(lib, &chunked(70, 45, 16)).unwrap();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| g.solve_grid(11).unwrap())
    };
    let one = on(1);
    assert_eq!(one, on(2));
    assert_ne!(
        one.tiles,
        g.solve_grid(12).unwrap().tiles,
        "the seed matters"
    );
}

#[test]
fn grids_up_to_the_threshold_are_solved_in_one_piece_as_before() {
    // the default threshold is 128 x 128 cells: below it the grid is the monolithic solver's
    let lib = library();
    let config = Config {
        grid: (30, 24),
        overhangs: None,
        ..Config::default()
    };
    assert!(30 * 24 <= config.wfc.chunked_above);
    let g = Generator::new(lib, &config).unwrap();
    let mono = Config {
        wfc: terraingen::wfc::SolveOptions {
            chunked_above: 1_000_000,
            ..config.wfc
        },
        ..config.clone()
    };
    let m = Generator::new(lib, &mono).unwrap();
    let forced = Generator::new(lib, &chunked(30, 24, 8)).unwrap();
    assert_eq!(g.solve_grid(5).unwrap(), m.solve_grid(5).unwrap());
    assert_ne!(
        g.solve_grid(5).unwrap().tiles,
        forced.solve_grid(5).unwrap().tiles
    );
}

#[test]
fn chunked_contradictions_are_reported_with_the_grid_cell() {
    let lib = library();
    let config = Config {
        fixed: vec![
            FixedCell {
                x: 21,
                y: 13,
                tile: "flat_h0".into(),
            },
            FixedCell {
                x: 22,
                y: 13,
                tile: "flat_h1".into(),
            },
        ],
        ..chunked(40, 30, 8)
    };
    let err = terraingen::generate(lib, &config, 1).unwrap_err();
    match &err {
        Error::Wfc(WfcError::Unsatisfiable(msg)) => {
            assert!(
                msg.contains("cell (21, 13)") || msg.contains("cell (22, 13)"),
                "{msg}"
            )
        }
        other => panic!("expected an unsatisfiable error, got {other}"),
    }
}

#[test]
fn chunk_sizes_out_of_range_are_refused() {
    for (chunk, above) in [(7, 0), (1001, 0), (32, 1_000_001)] {
        let mut c = Config::default();
        c.wfc.chunk = chunk;
        c.wfc.chunked_above = above;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("wfc.chunk"), "{e}");
    }
}

/// A world's chunks stitched into one tile grid.
fn stitch(world: &World, seed: u64, order: &[(usize, usize)], w: usize, h: usize) -> Vec<usize> {
    let mut tiles = vec![usize::MAX; w * h];
    for &ij in order {
        let c = world.chunk(seed, ij).unwrap();
        let g = &c.terrain.grid;
        for y in 0..g.height {
            for x in 0..g.width {
                tiles[(c.cell.1 + y) * w + c.cell.0 + x] = g.tiles[y * g.width + x];
            }
        }
    }
    tiles
}

#[test]
fn world_chunks_are_seamless_and_independent_of_generation_order() {
    let lib = library();
    let (w, h) = (41, 30);
    let config = Config {
        grid: (w, h),
        overhangs: None,
        ..Config::default()
    };
    let world = World::new(lib, &config, 16).unwrap();
    assert_eq!(world.chunks(), (3, 2));
    let order: Vec<(usize, usize)> = (0..2).flat_map(|j| (0..3).map(move |i| (i, j))).collect();
    let mut reversed = order.clone();
    reversed.reverse();
    let a = stitch(&world, 7, &order, w, h);
    // a fresh world, chunks in the opposite order, one chunk made twice
    let again = World::new(lib, &config, 16).unwrap();
    again.chunk(7, (1, 1)).unwrap();
    assert_eq!(a, stitch(&again, 7, &reversed, w, h));
    assert!(a.iter().all(|&t| t != usize::MAX));
    assert_seams_match(lib, w, h, &a);
    assert_ne!(a, stitch(&world, 8, &order, w, h), "the seed matters");
    // the spawn tile lands in the chunk holding the world's spawn cell
    assert_eq!(lib.tile(a[(h / 2) * w]).name, "flat_h0");
    // the ground solids of neighbouring chunks meet: the same height on both sides of a seam
    let c00 = world.chunk(7, (0, 0)).unwrap();
    let c10 = world.chunk(7, (1, 0)).unwrap();
    let c01 = world.chunk(7, (0, 1)).unwrap();
    assert_eq!(c10.origin, (32.0, 0.0));
    for k in 0..40 {
        let t = k as f32 * 0.8 + 0.1;
        let east = c00.terrain.ground_height(lib, 32.0 - 1e-3, t).unwrap();
        let west = c10.terrain.ground_height(lib, 1e-3, t).unwrap();
        assert!(
            (east - west).abs() <= 0.01,
            "x seam at y = {t}: {east} vs {west}"
        );
        let north = c00.terrain.ground_height(lib, t, 32.0 - 1e-3).unwrap();
        let south = c01.terrain.ground_height(lib, t, 1e-3).unwrap();
        assert!(
            (north - south).abs() <= 0.01,
            "y seam at x = {t}: {north} vs {south}"
        );
    }
    assert!(world.chunk(7, (3, 0)).is_err());
}
