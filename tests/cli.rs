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

/// Exit code of a wrong command line (found before any work).
const USAGE: i32 = 2;
/// Exit code of a refused input file or a failed write.
const INPUT: i32 = 1;

/// Runs with bad input: must exit with `code` and a message containing `expect`, and write
/// nothing.
fn assert_fails(code: i32, args: &[&str], setup: impl Fn(&Path), expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let before: Vec<_> = walk(dir.path());
    let o = run(args, dir.path());
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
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
    assert_fails(
        USAGE,
        &["--grid", "0x0", "--out", "t.obj"],
        none,
        "grid 0x0",
    );
    assert_fails(
        USAGE,
        &["--grid", "ten", "--out", "t.obj"],
        none,
        "WIDTHxHEIGHT",
    );
    assert_fails(
        USAGE,
        &["--tile-size", "-1", "--out", "t.obj"],
        none,
        "'--tile-size <METRES>': -1 is not a length",
    );
    assert_fails(
        USAGE,
        &["--tile-size", "NaN", "--out", "t.obj"],
        none,
        "NaN is not a length",
    );
    assert_fails(
        USAGE,
        &["--out", "t.fbx"],
        none,
        "unknown output format for t.fbx (extension .fbx)",
    );
    assert_fails(
        USAGE,
        &["--formats", "obj,fbx", "--out", "o/"],
        none,
        "unknown output format `fbx`",
    );
    assert_fails(
        USAGE,
        &["--formats", "obj", "--out", "t.obj"],
        none,
        "looks like a file",
    );
    assert_fails(
        USAGE,
        &["--out", "t.obj", "--preview", "p.jpg"],
        none,
        "must name a .png",
    );
    assert_fails(
        USAGE,
        &["--out", "t.npy", "--resolution", "0"],
        none,
        "'--resolution <METRES>': 0 is not a length",
    );
    assert_fails(
        USAGE,
        &["batch", "--count", "2", "--out", "b", "--shard", "4/4"],
        none,
        "shard = 4/4",
    );
    assert_fails(
        USAGE,
        &["batch", "--count", "0", "--out", "b"],
        none,
        "--count 0: 1 to",
    );
    assert_fails(
        USAGE,
        &[
            "batch",
            "--count",
            "2",
            "--out",
            "b",
            "--resolution",
            "0.0001",
        ],
        none,
        "--resolution 0.0001: a finite length of at least 0.001 m",
    );
    assert_fails(
        USAGE,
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
        "--y-up true: false when writing URDF",
    );
    assert_fails(
        USAGE,
        &["--formats", "obj", "--out", "o/", "--name", "../x"],
        none,
        "'--name <STEM>': `../x` must be a plain file name stem",
    );
    assert_fails(
        USAGE,
        &["--formats", "obj", "--out", "o/", "--name", ""],
        none,
        "plain file name",
    );
    assert_fails(
        USAGE,
        &["--formats", "obj", "--out", "o/", "--name", " "],
        none,
        "plain file name",
    );
    assert_fails(
        USAGE,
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
        USAGE,
        &["--out", "p.png", "--preview", "./p.png"],
        none,
        "would overwrite",
    );
    // a write that fails after folders were made for the picture removes them all again
    assert_fails(
        INPUT,
        &["--out", "/proc/no/t.obj", "--preview", "n1/n2/p.png"],
        none,
        "cannot create the output folder /proc/no",
    );
    let file = |d: &Path| std::fs::write(d.join("f"), "x").unwrap();
    assert_fails(
        INPUT,
        &["--formats", "obj", "--out", "f/sub/"],
        file,
        "cannot create the output folder f/sub/",
    );
    assert_fails(
        INPUT,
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
        INPUT,
        &["--config", "c.ron", "--out", "t.obj"],
        bad_cfg,
        "c.ron:4:",
    );
    let malformed = |d: &Path| std::fs::write(d.join("c.ron"), "(\n  grid: (4 4),\n)").unwrap();
    assert_fails(
        INPUT,
        &["--config", "c.ron", "--out", "t.obj"],
        malformed,
        "c.ron:2:",
    );
    assert_fails(
        INPUT,
        &["--config", "missing.ron", "--out", "t.obj"],
        none,
        "cannot read missing.ron",
    );
    let empty = |d: &Path| std::fs::create_dir(d.join("tiles")).unwrap();
    assert_fails(
        INPUT,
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
        INPUT,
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
        INPUT,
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
        INPUT,
        &["--tiles", "tiles", "--config", "c.ron", "--out", "t.obj"],
        unsat,
        "cannot be satisfied",
    );
    let readonly = |d: &Path| std::fs::write(d.join("file"), "x").unwrap();
    assert_fails(INPUT, &["--out", "file/t.obj"], readonly, "file");
    // an existing file is not clobbered by a failing run
    let keep = |d: &Path| std::fs::write(d.join("t.obj"), "precious").unwrap();
    assert_fails(USAGE, &["--grid", "0x3", "--out", "t.obj"], keep, "grid");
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

/// Names of the files directly in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn exit_codes_tell_usage_errors_from_input_errors() {
    let none = |_: &Path| {};
    // clap's own usage errors
    assert_fails(USAGE, &["--bogus"], none, "--bogus");
    assert_fails(USAGE, &["frobnicate"], none, "frobnicate");
    assert_fails(USAGE, &["batch", "--out", "b"], none, "--count");
    // values out of range, named by the flag the user typed, before any work
    assert_fails(
        USAGE,
        &["--tile-size", "5000", "--out", "t.obj"],
        none,
        "--tile-size 5000: at most 1000 m",
    );
    assert_fails(
        USAGE,
        &["--grid", "2000x1000", "--out", "t.obj"],
        none,
        "--grid 2000x1000: ",
    );
    assert_fails(
        USAGE,
        &[
            "course", "--kind", "obstacle", "--value", "9", "--out", "c/",
        ],
        none,
        "--value 9: an obstacle height",
    );
    assert_fails(
        USAGE,
        &["batch", "--count", "2", "--levels", "0", "--out", "b"],
        none,
        "--levels 0: 1 to 1000",
    );
    // the same value in a config file is the file's fault: exit 1, named by its field
    let big = |d: &Path| std::fs::write(d.join("c.ron"), "(tile_size: 5000.0)").unwrap();
    assert_fails(
        INPUT,
        &["--config", "c.ron", "--out", "t.obj"],
        big,
        "tile_size = 5000",
    );
    // even when a flag sets the field too: the file is checked as it is
    assert_fails(
        INPUT,
        &["--config", "c.ron", "--tile-size", "1", "--out", "t.obj"],
        big,
        "tile_size = 5000",
    );
    assert_fails(
        INPUT,
        &[
            "batch", "--count", "1", "--out", "b", "--config", "none.ron",
        ],
        none,
        "none.ron",
    );
}

#[test]
fn jobs_and_trials_are_bounded_when_parsed() {
    let none = |_: &Path| {};
    for args in [
        &["batch", "--count", "1", "--out", "b", "--jobs", "100000"][..],
        &[
            "eval",
            "--policy",
            "builtin:high",
            "-o",
            "e",
            "-j",
            "100000",
        ][..],
    ] {
        assert_fails(
            USAGE,
            args,
            none,
            "100000 threads is out of range; give 1 to 1024",
        );
    }
    assert_fails(
        USAGE,
        &["batch", "--count", "1", "--out", "b", "-j", "0"],
        none,
        "0 threads is out of range",
    );
    assert_fails(
        USAGE,
        &[
            "eval",
            "--policy",
            "builtin:high",
            "--trials",
            "18446744073709551615",
        ],
        none,
        "is out of range; give 1 to 10000",
    );
    // the bound itself is accepted
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "batch", "--count", "1", "--grid", "2x2", "--out", "b", "--jobs", "1024",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // count words: one terrain
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(": 1 terrain ("), "{out}");
}

#[test]
fn seeds_are_unsigned_integers() {
    let none = |_: &Path| {};
    for cmd in [&[][..], &["batch", "--count", "1", "--out", "b"][..]] {
        let args = [cmd, &["--seed", "-1"]].concat();
        assert_fails(
            USAGE,
            &args,
            none,
            "`-1` is not a seed; a seed is an unsigned integer 0..=18446744073709551615",
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--seed", "-1", "--out", "t.obj"], dir.path());
    assert!(
        !stderr(&o).contains("unexpected argument"),
        "{}",
        stderr(&o)
    );
    let o = run(
        &[
            "--seed",
            "18446744073709551615",
            "--grid",
            "2x2",
            "--out",
            "t.obj",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn an_out_folder_without_formats_gets_obj_and_meta_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ok = |args: &[&str]| {
        let o = run(args, d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        String::from_utf8(o.stdout).unwrap()
    };
    ok(&["--grid", "3x3", "--out", "one/"]);
    assert_eq!(names(&d.join("one")), ["terrain.json", "terrain.obj"]);
    ok(&["batch", "--count", "1", "--grid", "3x3", "-o", "b"]);
    let b = names(&d.join("b"));
    assert!(
        b.contains(&"terrain_000000.obj".into()) && b.contains(&"terrain_000000.json".into()),
        "{b:?}"
    );
    assert_eq!(
        b.iter().filter(|n| n.starts_with("terrain_")).count(),
        2,
        "{b:?}"
    );
    ok(&[
        "course", "--kind", "obstacle", "--value", "0.2", "--out", "c/",
    ]);
    assert_eq!(
        names(&d.join("c")),
        ["obstacle_0.20.json", "obstacle_0.20.obj"]
    );
    // course defaults its --out like the default command: out/ for one, out/courses/ for all
    ok(&["course", "--kind", "obstacle", "--value", "0.25"]);
    assert_eq!(
        names(&d.join("out")),
        ["obstacle_0.25.json", "obstacle_0.25.obj"]
    );
    let all = ok(&["course", "--all", "--kind", "obstacle"]);
    assert!(d.join("out/courses/manifest.json").is_file(), "{all}");
    assert!(all.starts_with("8 courses, 16 files"), "{all}");
    assert!(d.join("out/courses/obstacle_0.05.obj").is_file());
}

#[test]
fn the_preview_is_listed_with_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &["--grid", "3x3", "--out", "t.obj", "--preview", "p.png"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::metadata(dir.path().join("p.png")).unwrap().len();
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.lines().any(|l| l == format!("  p.png ({bytes} bytes)")),
        "{out}"
    );
}

#[cfg(feature = "eval")]
#[test]
fn eval_takes_short_flags_tiles_and_counts_its_words() {
    let dir = tempfile::tempdir().unwrap();
    // -o and -j as in batch
    let o = run(common::SMALL_EVAL, dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("e/results.md").is_file());
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains("8 episodes (8 courses × 1 policy × 1 trial)"),
        "{out}"
    );
    let bytes = std::fs::metadata(dir.path().join("e/results.csv"))
        .unwrap()
        .len();
    assert!(
        out.contains(&format!("  e/results.csv ({bytes} bytes)")),
        "{out}"
    );
    // --tiles is where a rough background comes from
    let empty = |d: &Path| std::fs::create_dir(d.join("tiles")).unwrap();
    for cmd in [
        &["eval", "--policy", "builtin:high", "-o", "e2"][..],
        &[
            "course", "--kind", "obstacle", "--value", "0.2", "--out", "c/",
        ][..],
    ] {
        let args = [cmd, &["--background", "rough", "--tiles", "tiles"]].concat();
        assert_fails(INPUT, &args, empty, "empty tile set");
    }
}

/// Starts a run that writes many large files into `dir/big/`, waits until its first temporary
/// file appears, sends `signal` (a `kill` name) and returns its exit code and stderr.
#[cfg(unix)]
fn interrupt(dir: &Path, signal: &str) -> (Option<i32>, String) {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let mut child = bin()
        .args(["--grid", "200x200", "--formats", "all", "--out", "big/"])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let temporary = |d: &Path| {
        walk(d)
            .iter()
            .any(|p| p.to_string_lossy().contains(".tmp-"))
    };
    while !(dir.join("big").is_dir() && temporary(dir)) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before writing was seen"
        );
        // a hang guard, not a timing assertion
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "no temporary file appeared"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let kill = std::process::Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    (o.status.code(), stderr(&o))
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_exits_with_128_plus_the_signal() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = interrupt(dir.path(), "INT");
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("stopped by SIGINT"), "{err}");
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_no_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = interrupt(dir.path(), "TERM");
    assert_eq!(code, Some(143), "{err}");
    let left: Vec<_> = walk(dir.path())
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
