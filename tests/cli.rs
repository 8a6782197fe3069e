//! The `terraingen` binary: the main job, determinism across runs and thread counts, the
//! `tiles` and `config` subcommands, and clear failures without partial output on bad input.

mod common;

use std::path::Path;

use common::{bin, run, stderr};

#[test]
fn main_job_writes_an_obj_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--seed", "3", "--out", "terrain.obj"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("terrain.obj")).unwrap();
    assert!(text.contains("\no ground\n") && text.contains("\no overhangs\n"));
    assert!(text.contains("units: metres; up axis: +Z"));
    let summary = String::from_utf8(o.stdout).unwrap();
    assert!(summary.contains("grid 20x20"), "{summary}");
    for word in ["distinct tiles", "overhangs", "triangles", " s"] {
        assert!(summary.contains(word), "{summary}");
    }
    // the ground spans 40 m x 40 m
    let xs: Vec<f32> = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect();
    let (lo, hi) = xs
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    assert_eq!((lo, hi), (0.0, 40.0));
}

#[test]
fn same_seed_is_byte_identical_across_runs_and_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let make = |name: &str, seed: &str, threads: &str| {
        let o = bin()
            .args(["--seed", seed, "--grid", "12x9", "--out", name])
            .env("RAYON_NUM_THREADS", threads)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(dir.path().join(name)).unwrap()
    };
    let a = make("a.obj", "5", "1");
    let b = make("b.obj", "5", "2");
    let c = make("c.obj", "5", "2");
    let d = make("d.obj", "6", "2");
    assert!(a == b && b == c, "same seed must give the same bytes");
    assert_ne!(a, d, "different seeds give different terrain");
    // every format and the preview, with 1 and 2 threads
    let all = |folder: &str, threads: &str| {
        let o = bin()
            .args([
                "--seed",
                "5",
                "--grid",
                "12x9",
                "--formats",
                "all",
                "--out",
                folder,
            ])
            .args(["--preview", &format!("{folder}/preview.png")])
            .env("RAYON_NUM_THREADS", threads)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.path().join(folder))
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        files.sort();
        files
    };
    let one = all("t1", "1");
    assert_eq!(one.len(), 14);
    assert!(one == all("t2", "2"), "thread count changed an export");
}

#[test]
fn options_change_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "--seed",
            "1",
            "--grid",
            "6x4",
            "--tile-size",
            "1.5",
            "--no-overhangs",
            "--y-up",
            "--out",
            "sub/dir/t.obj",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("sub/dir/t.obj")).unwrap();
    assert!(text.contains("up axis: +Y"));
    // no overhang vertices: the overhangs object is empty
    let after = text.split("o overhangs\n").nth(1).unwrap();
    assert_eq!(after.trim(), "g overhangs");
    // Y up: x spans 6 * 1.5 m, the former y axis is now -z
    let vs: Vec<Vec<f32>> = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| l.split(' ').map(|x| x.parse().unwrap()).collect())
        .collect();
    let max_x = vs.iter().map(|v| v[0]).fold(f32::MIN, f32::max);
    let min_z = vs.iter().map(|v| v[2]).fold(f32::MAX, f32::min);
    assert_eq!(max_x, 9.0);
    assert_eq!(min_z, -6.0);
}

#[test]
fn config_subcommand_prints_an_editable_default() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["config"], dir.path());
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let parsed = terraingen::Config::from_ron(&text, "stdout").unwrap();
    assert_eq!(parsed, terraingen::Config::default());
    // edit it and use it
    let edited = text.replace("grid: (20, 20)", "grid: (5, 3)");
    assert_ne!(edited, text, "the printed config names the grid");
    std::fs::write(dir.path().join("c.ron"), edited).unwrap();
    let o = run(&["--config", "c.ron", "--out", "x.obj"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8(o.stdout).unwrap().contains("grid 5x3"));
}

#[test]
fn tiles_subcommand_lists_families_and_total() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["tiles"], dir.path());
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.lines().any(|l| l.starts_with("stairs ")), "{text}");
    let total = text.lines().find(|l| l.starts_with("total")).unwrap();
    assert!(total.split_whitespace().eq(["total", "1570"]), "{text}");
    // the family rows add up to the total
    let sum: usize = text
        .lines()
        .skip(1)
        .take_while(|l| !l.starts_with("total"))
        .map(|l| {
            l.split_whitespace()
                .nth(1)
                .unwrap()
                .parse::<usize>()
                .unwrap()
        })
        .sum();
    assert_eq!(sum, 1570);
    let o = run(&["tiles", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["total"], 1570);
    let sum: u64 = v["families"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(sum, 1570);
}

/// Runs with bad input: must fail with a message containing `expect`, and write nothing.
fn assert_fails(args: &[&str], setup: impl Fn(&Path), expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let before: Vec<_> = walk(dir.path());
    let o = run(args, dir.path());
    assert!(!o.status.success(), "{args:?} should fail");
    let err = stderr(&o);
    assert!(
        err.contains(expect),
        "{args:?}: expected `{expect}` in: {err}"
    );
    assert_eq!(walk(dir.path()), before, "{args:?} left files behind");
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        }
        out.push(p);
    }
    out.sort();
    out
}

#[test]
fn bad_input_fails_clearly_without_partial_output() {
    let none = |_: &Path| {};
    assert_fails(&["--grid", "0x0", "--out", "t.obj"], none, "grid 0x0");
    assert_fails(&["--grid", "ten", "--out", "t.obj"], none, "WIDTHxHEIGHT");
    assert_fails(
        &["--tile-size", "-1", "--out", "t.obj"],
        none,
        "tile_size = -1",
    );
    assert_fails(
        &["--tile-size", "NaN", "--out", "t.obj"],
        none,
        "tile_size = NaN",
    );
    assert_fails(
        &["--out", "t.fbx"],
        none,
        "unknown output format for t.fbx (extension .fbx)",
    );
    assert_fails(
        &["--formats", "obj,fbx", "--out", "o/"],
        none,
        "unknown output format `fbx`",
    );
    assert_fails(
        &["--formats", "obj", "--out", "t.obj"],
        none,
        "looks like a file",
    );
    assert_fails(
        &["--out", "t.obj", "--preview", "p.jpg"],
        none,
        "must name a .png",
    );
    assert_fails(
        &["--out", "t.npy", "--resolution", "0"],
        none,
        "resolution = 0",
    );
    assert_fails(
        &["batch", "--count", "2", "--out", "b", "--shard", "4/4"],
        none,
        "shard = 4/4",
    );
    assert_fails(&["batch", "--count", "0", "--out", "b"], none, "count = 0");
    assert_fails(
        &["batch", "--count", "2", "--out", "b", "--resolution", "0"],
        none,
        "resolution = 0",
    );
    assert_fails(
        &[
            "batch",
            "--count",
            "2",
            "--out",
            "b",
            "--y-up",
            "--formats",
            "urdf",
        ],
        none,
        "y_up",
    );
    assert_fails(
        &["--formats", "obj", "--out", "o/", "--name", "../x"],
        none,
        "--name `../x`",
    );
    assert_fails(
        &["--formats", "obj", "--out", "o/", "--name", ""],
        none,
        "plain file name",
    );
    assert_fails(
        &["--formats", "obj", "--out", "o/", "--name", " "],
        none,
        "plain file name",
    );
    assert_fails(
        &[
            "--formats",
            "heightmap",
            "--out",
            "o/",
            "--preview",
            "o/terrain_heightmap.png",
        ],
        none,
        "would overwrite an output file",
    );
    assert_fails(
        &["--out", "p.png", "--preview", "./p.png"],
        none,
        "would overwrite",
    );
    // a write that fails after folders were made for the picture removes them all again
    assert_fails(
        &["--out", "/proc/no/t.obj", "--preview", "n1/n2/p.png"],
        none,
        "cannot create the output folder /proc/no",
    );
    let file = |d: &Path| std::fs::write(d.join("f"), "x").unwrap();
    assert_fails(
        &["--formats", "obj", "--out", "f/sub/"],
        file,
        "cannot create the output folder f/sub/",
    );
    assert_fails(
        &[
            "--formats",
            "obj",
            "--out",
            "f/sub/",
            "--preview",
            "pics/p.png",
        ],
        file,
        "cannot create the output folder f/sub/",
    );
    let bad_cfg = |d: &Path| {
        std::fs::write(
            d.join("c.ron"),
            "(\n  grid: (4, 4),\n  tile_size: 2.0,\n  colour: 3,\n)",
        )
        .unwrap()
    };
    assert_fails(
        &["--config", "c.ron", "--out", "t.obj"],
        bad_cfg,
        "c.ron:4:",
    );
    let malformed = |d: &Path| std::fs::write(d.join("c.ron"), "(\n  grid: (4 4),\n)").unwrap();
    assert_fails(
        &["--config", "c.ron", "--out", "t.obj"],
        malformed,
        "c.ron:2:",
    );
    assert_fails(
        &["--config", "missing.ron", "--out", "t.obj"],
        none,
        "cannot read missing.ron",
    );
    let empty = |d: &Path| std::fs::create_dir(d.join("tiles")).unwrap();
    assert_fails(
        &["--tiles", "tiles", "--out", "t.obj"],
        empty,
        "empty tile set",
    );
    let unknown_field = |d: &Path| {
        std::fs::create_dir(d.join("tiles")).unwrap();
        std::fs::write(
            d.join("tiles/flat.ron"),
            "Family(\n  name: \"flat\",\n  heigth: 1,\n  ground: Raster(cells: 1, height: \"0\"),\n)",
        )
        .unwrap();
    };
    assert_fails(
        &["--tiles", "tiles", "--out", "t.obj"],
        unknown_field,
        "flat.ron:3:",
    );
    let bad_expr = |d: &Path| {
        std::fs::create_dir(d.join("tiles")).unwrap();
        std::fs::write(
            d.join("tiles/x.ron"),
            "Family(name: \"x\", ground: Raster(cells: 2, height: \"h +\"))",
        )
        .unwrap();
    };
    assert_fails(
        &["--tiles", "tiles", "--out", "t.obj"],
        bad_expr,
        "unknown variable `h`",
    );
    // a tile set that cannot tile any grid: a ramp whose high side matches nothing
    let unsat = |d: &Path| {
        std::fs::create_dir(d.join("tiles")).unwrap();
        std::fs::write(
            d.join("tiles/ramp.ron"),
            "Family(name: \"ramp\", ground: Planar(pieces: [Piece(footprint: [(0, 0), (1, 0), (1, 1), (0, 1)], height: \"0.5 * u\")]))",
        )
        .unwrap();
        std::fs::write(d.join("c.ron"), "(spawn: None)").unwrap();
    };
    assert_fails(
        &["--tiles", "tiles", "--config", "c.ron", "--out", "t.obj"],
        unsat,
        "cannot be satisfied",
    );
    let readonly = |d: &Path| std::fs::write(d.join("file"), "x").unwrap();
    assert_fails(&["--out", "file/t.obj"], readonly, "file");
    // an existing file is not clobbered by a failing run
    let keep = |d: &Path| std::fs::write(d.join("t.obj"), "precious").unwrap();
    assert_fails(&["--grid", "0x3", "--out", "t.obj"], keep, "grid");
}

#[test]
fn previews_and_tile_sheets_are_written_as_png() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "--seed",
            "2",
            "--grid",
            "6x4",
            "--out",
            "t.json",
            "--preview",
            "pics/p.png",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(dir.path().join("pics/p.png")).unwrap();
    // 20 px per metre over 12 m x 8 m, plus margins and the legend strip
    assert!(
        img.width() >= 240 && img.height() > 160,
        "{}x{}",
        img.width(),
        img.height()
    );
    let o = run(&["tiles", "--preview", "sheets"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let lib = terraingen::TileLibrary::default();
    for f in lib.families() {
        let p = dir.path().join("sheets").join(format!("{}.png", f.name));
        assert!(
            image::open(&p).is_ok(),
            "{} missing or unreadable",
            p.display()
        );
    }
}

#[test]
fn formats_into_a_folder_and_single_files_by_extension() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "--seed",
            "1",
            "--grid",
            "4x4",
            "--formats",
            "all",
            "--out",
            "all/",
            "--name",
            "x",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("all"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "x.glb",
            "x.json",
            "x.obj",
            "x.ply",
            "x.stl",
            "x.urdf",
            "x.usda",
            "x.xml",
            "x_clearance.npy",
            "x_heightmap.npy",
            "x_heightmap.png",
            "x_preview.png",
            "x_voxels.npy"
        ]
    );
    // the summary lists every file; single files by extension are byte-identical to those
    let summary = String::from_utf8_lossy(&o.stdout);
    assert_eq!(summary.lines().count(), 1 + 13, "{summary}");
    for name in [
        "x.stl",
        "x.glb",
        "x.xml",
        "x_heightmap.png",
        "x_voxels.npy",
        "x_preview.png",
    ] {
        let o = run(
            &[
                "--seed",
                "1",
                "--grid",
                "4x4",
                "--out",
                &format!("one/{name}"),
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            std::fs::read(dir.path().join("one").join(name)).unwrap(),
            std::fs::read(dir.path().join("all").join(name)).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn a_folder_with_a_dot_in_its_name_is_a_folder_when_it_ends_in_a_slash() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &["--grid", "3x3", "--formats", "obj", "--out", "v1.2/"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("v1.2/terrain.obj").is_file());
}

#[test]
fn spawns_stay_in_the_spawn_area_or_a_warning_says_there_are_none() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("big.ron"),
        "(grid: (6, 6), sites: (radius: 1.2, flatness: 0.05, standing_clearance: 0.5, count: 4))",
    )
    .unwrap();
    let o = run(
        &["--config", "big.ron", "--seed", "1", "--out", "t.json"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: 0 spawn"), "{}", stderr(&o));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("t.json")).unwrap()).unwrap();
    assert_eq!(meta["spawns"].as_array().unwrap().len(), 0);
}
