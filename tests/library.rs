//! The default tile library: its size, distinctness, names, dead tiles, and user families.

use std::collections::HashSet;

use terraingen::connectivity::{Connectivity, ConnectivityConfig};
use terraingen::wfc::{solve, Problem, Side, SolveOptions};
use terraingen::TileLibrary;

#[test]
fn default_library_has_exactly_1570_distinct_tile_types() {
    let lib = TileLibrary::default();
    assert_eq!(lib.len(), 1570);
    let total: usize = lib.families().iter().map(|f| f.count).sum();
    assert_eq!(total, 1570);
    // distinct geometry, checked independently of the library's own fingerprint: the top
    // surfaces differ somewhere on a 61 x 61 grid of points offset from every cell centre
    let n = 61;
    let surfaces: HashSet<Vec<i64>> = lib
        .tiles()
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
    let names: HashSet<&str> = lib.tiles().iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names.len(), 1570);
    assert!(
        lib.families().len() >= 15,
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
    let t = &lib.tiles()[lib.index_of("stairs_n4_r0.15_h0.20_rot90").unwrap()];
    assert_eq!(t.rotation, terraingen::tiles::Rotation::R90);
    assert_eq!(lib.families()[t.family].name, "stairs");
    // rotated 90 degrees counter-clockwise, the flight rises toward +y: 4 treads of 0.15 m
    assert!((t.shape.top(0.5, 0.1) - 0.20).abs() < 1e-9);
    assert!((t.shape.top(0.5, 0.9) - (0.20 + 3.0 * 0.15)).abs() < 1e-9);
}

#[test]
fn tile_heights_are_plausible_for_a_quadruped() {
    let lib = TileLibrary::default();
    let (lo, hi) = lib.height_range();
    assert!(lo >= -0.45 && hi <= 1.5, "{lo} {hi}");
    for t in lib.tiles() {
        // no riser inside a tile taller than 0.3 m except pits/gaps, which are meant as obstacles
        let fam = lib.families()[t.family].name.as_str();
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
                            assert!(conn.rules.compatible(a, Side::PosX, s.tiles[y * 3 + x + 1]));
                        }
                        if y < 2 {
                            assert!(conn
                                .rules
                                .compatible(a, Side::PosY, s.tiles[(y + 1) * 3 + x]));
                        }
                    }
                }
            }
            Err(_) => dead.push(lib.tiles()[t].name.clone()),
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
    assert_eq!(lib.families().len(), 2);
    assert_eq!(lib.len(), 2 + 4);
    assert!(lib.index_of("kerb_rot180").is_some());
}

/// Makes a FIFO at `path` with the `mkfifo` command.
fn mkfifo(path: &std::path::Path) {
    let status = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("mkfifo runs");
    assert!(status.success());
}

/// Runs `f` on a thread and fails if it does not return within a generous bound (a FIFO opened
/// for reading would block forever).
fn within_a_minute<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(60))
        .expect("returned instead of blocking")
}

#[test]
fn a_fifo_or_device_as_config_is_refused_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("config.ron");
    mkfifo(&fifo);
    let e = within_a_minute(move || terraingen::Config::load(&fifo).unwrap_err());
    let chain = format!("{e}: {}", std::error::Error::source(&e).unwrap());
    assert!(chain.contains("config.ron"), "{chain}");
    assert!(
        chain.contains("FIFO") && chain.contains("only regular files"),
        "{chain}"
    );
    let e = within_a_minute(|| terraingen::Config::load("/dev/zero").unwrap_err());
    let source = std::error::Error::source(&e).unwrap().to_string();
    assert!(e.to_string().contains("/dev/zero"), "{e}");
    assert!(source.contains("character device"), "{source}");
    let e = terraingen::Config::load(dir.path()).unwrap_err();
    assert!(
        std::error::Error::source(&e)
            .unwrap()
            .to_string()
            .contains("a folder"),
        "{e}"
    );
}

#[test]
fn a_fifo_among_the_tile_families_is_refused_not_read() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("a_flat.ron"),
        r#"Family(name: "flat", ground: Raster(cells: 1, height: "0"))"#,
    )
    .unwrap();
    mkfifo(&dir.path().join("b_pipe.ron"));
    let path = dir.path().to_path_buf();
    let e = within_a_minute(move || TileLibrary::load(&path).unwrap_err());
    assert!(matches!(e, terraingen::Error::Read { .. }), "{e}");
    assert!(e.to_string().contains("b_pipe.ron"), "{e}");
}

#[test]
fn an_input_file_over_16_mib_is_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.ron");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(terraingen::error::MAX_INPUT_BYTES + 1).unwrap(); // sparse: no disk used
    let e = terraingen::Config::load(&big).unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, terraingen::Error::TooLarge { .. }), "{s}");
    assert!(
        s.contains("big.ron") && s.contains("16777217 bytes") && s.contains("16777216"),
        "{s}"
    );
}

fn one_family(text: &str) -> terraingen::Result<TileLibrary> {
    TileLibrary::from_sources(&[("f.ron".into(), text.into())])
}

#[test]
fn a_family_whose_cells_and_rotations_exceed_the_budget_is_refused_before_expanding() {
    // 2 × 5 × 10 × 10 × 10 = 10,000 combinations (within the 100,000 limit), each with
    // 4 rotations × 2 mirrors × 257² heights: 5.3 billion values
    let text = r#"Family(name: "big", mirror: true, rotations: [0, 90, 180, 270],
        params: {"a": [0, 1], "b": [0, 1, 2, 3, 4], "c": [0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
                 "d": [0, 1, 2, 3, 4, 5, 6, 7, 8, 9], "e": [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]},
        ground: Heightfield(cells: 256, height: "0"))"#;
    let e = within_a_minute(move || one_family(text).unwrap_err());
    let s = e.to_string();
    assert!(matches!(e, terraingen::Error::TooLarge { .. }), "{s}");
    assert!(s.contains("5283920000 height values"), "{s}");
    assert!(s.contains("16000000"), "{s}");
    assert!(s.contains("family `big`"), "{s}");
}

#[test]
fn expression_work_over_the_budget_is_refused_before_evaluating() {
    // 100,000 combinations × 257² samples × a long expression
    let long = format!("0{}", " + 0".repeat(900));
    let values: Vec<String> = (0..10).map(|k| k.to_string()).collect();
    let list = values.join(", ");
    let text = format!(
        r#"Family(name: "slow", params: {{"a": [{list}], "b": [{list}], "c": [{list}],
           "d": [{list}], "e": [{list}]}}, ground: Raster(cells: 12, height: "{long}"))"#
    );
    let e = within_a_minute(move || one_family(&text).unwrap_err());
    let s = e.to_string();
    assert!(matches!(e, terraingen::Error::TooLarge { .. }), "{s}");
    assert!(s.contains("expression") && s.contains("1000000000"), "{s}");
}

#[test]
fn repeated_rotations_and_huge_footprints_are_refused() {
    let e = one_family(
        r#"Family(name: "x", rotations: [0, 90, 0], ground: Raster(cells: 1, height: "0"))"#,
    )
    .unwrap_err();
    assert!(e.to_string().contains("rotation 0 is listed twice"), "{e}");
    // a convex 100-gon: its plane fit would be cubic in the vertices
    let pts: Vec<String> = (0..100)
        .map(|k| {
            let a = k as f64 / 100.0 * std::f64::consts::TAU;
            format!("({}, {})", 0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin())
        })
        .collect();
    let text = format!(
        r#"Family(name: "x", ground: Planar(pieces: [Piece(footprint: [{}], height: "0")]))"#,
        pts.join(", ")
    );
    let e = one_family(&text).unwrap_err();
    assert!(
        e.to_string().contains("100 vertices; expected 3 to 64"),
        "{e}"
    );
}
