//! Benchmark courses: the feature is where its parameters say (checked through the elevation
//! map), sweeps, rough backgrounds, every export format, and the `course` command.

mod common;

use std::path::Path;
use std::process::Output;
use std::sync::OnceLock;

use common::stderr;
use glam::Vec2;
use terraingen::courses::{
    self, Background, Course, CourseBuilder, CourseKind, CourseParams, CourseSpec, Manifest,
    ManifestEntry,
};
use terraingen::export::bundle::{Artifact, ExportOptions, Exporter, Format};
use terraingen::export::meta::CourseInfo;
use terraingen::maps::{ElevationMap, GridMap};
use terraingen::preview::{self, PreviewOptions};
use terraingen::sites::{find_sites, Sites};
use terraingen::{OverhangKind, Shape, Tag, TileLibrary};

const RES: f32 = 0.05;

fn library() -> &'static TileLibrary {
    static LIB: OnceLock<TileLibrary> = OnceLock::new();
    LIB.get_or_init(TileLibrary::default)
}

fn builder() -> &'static CourseBuilder<'static> {
    static B: OnceLock<CourseBuilder<'static>> = OnceLock::new();
    B.get_or_init(|| CourseBuilder::new(library(), &CourseParams::default()).unwrap())
}

/// Whether `x` lies inside `[lo, hi]` by more than half a raster cell (cells whose centre is
/// that close to an edge are not checked).
fn inside(x: f32, lo: f32, hi: f32) -> Option<bool> {
    let m = RES / 2.0 + 1e-4;
    if x > lo + m && x < hi - m {
        Some(true)
    } else if x < lo - m || x > hi + m {
        Some(false)
    } else {
        None
    }
}

/// The checks of one course against its own parameters, through the elevation map.
fn check_course(c: &Course, p: &CourseParams) {
    let name = c.spec.name();
    let maps = ElevationMap::new(&c.terrain, RES).unwrap();
    let clearance: GridMap = maps.clearance();
    let floor = &maps.floor;
    let v = c.spec.value as f32;
    // start and goal: 6 m apart along +x, on flat ground at z = 0 with nothing overhead
    assert_eq!(c.goal - c.start, glam::Vec3::new(6.0, 0.0, 0.0), "{name}");
    let (sx, sy) = p.start();
    assert_eq!(
        c.start,
        glam::Vec3::new(sx as f32, sy as f32, 0.0),
        "{name}"
    );
    let spawn = c.terrain.spawn;
    assert_eq!((spawn[0] + spawn[1]) * 0.5, c.start.truncate(), "{name}");
    for q in [c.start, c.goal] {
        let q = q.truncate();
        for d in [Vec2::ZERO, Vec2::X * 0.4, -Vec2::X * 0.4, Vec2::Y * 0.4] {
            assert_eq!(floor.sample(q + d), Some(0.0), "{name} floor near {q}");
            assert_eq!(
                clearance.sample(q + d),
                Some(f32::INFINITY),
                "{name} clearance near {q}"
            );
        }
    }
    // what the parameters say
    let mid = p.midpoint() as f32;
    let (obstacle, overhang, height, free) = match c.spec.kind {
        CourseKind::Overhanging => (None, Some(p.overhang_depth), 0.0, v),
        CourseKind::Obstacle => (Some(p.obstacle_depth), None, v, f32::INFINITY),
        CourseKind::Combined => (
            Some(p.combined_obstacle_depth),
            Some(p.overhang_depth),
            p.combined_obstacle_height as f32,
            v,
        ),
    };
    let half = |d: Option<f64>| d.map(|d| d as f32 / 2.0);
    assert_eq!(
        c.feature.obstacle.map(|[a, b]| (a.x + b.x) / 2.0),
        obstacle.map(|_| mid),
        "{name}: the obstacle is centred at the midpoint"
    );
    assert_eq!(
        c.feature.overhang.map(|[a, b]| (a.x + b.x) / 2.0),
        overhang.map(|_| mid),
        "{name}: the overhang is centred at the midpoint"
    );
    assert_eq!(mid, (c.start.x + c.goal.x) / 2.0);
    let mut obstacle_cells = 0;
    let mut overhang_cells = 0;
    for iy in 0..floor.ny {
        for ix in 0..floor.nx {
            let q = floor.cell_center(ix, iy);
            let on_line = iy == floor.ny / 2 && q.x >= c.start.x && q.x <= c.goal.x;
            let in_x = |h: Option<f32>| match h {
                Some(h) => inside(q.x, mid - h, mid + h),
                None => Some(false),
            };
            // the whole width: every row, and along the start-goal line every cell
            if let Some(on) = in_x(half(obstacle)) {
                if on || on_line {
                    let want = if on { height } else { 0.0 };
                    let got = floor.get(ix, iy);
                    assert!(
                        (got - want).abs() < 1e-6,
                        "{name}: floor {got} at {q}, want {want}"
                    );
                    obstacle_cells += on as usize;
                }
            }
            if let Some(on) = in_x(half(overhang)) {
                if on || on_line {
                    let got = clearance.get(ix, iy);
                    if on {
                        assert!(
                            (got - free).abs() < 1e-5,
                            "{name}: clearance {got} at {q}, want {free}"
                        );
                        overhang_cells += 1;
                    } else {
                        assert_eq!(got, f32::INFINITY, "{name}: clearance at {q}");
                    }
                }
            }
        }
    }
    // the feature spans every row
    let per_row = |h: Option<f64>| h.map_or(0, |d| (d as f32 / RES).round() as usize - 2);
    assert_eq!(obstacle_cells, per_row(obstacle) * floor.ny, "{name}");
    assert_eq!(overhang_cells, per_row(overhang) * floor.ny, "{name}");
    for box_ in [c.feature.obstacle, c.feature.overhang]
        .into_iter()
        .flatten()
    {
        assert_eq!((box_[0].y, box_[1].y), (0.0, 6.0), "{name}: full width");
    }
    // the records
    assert_eq!(c.feature.reference_height, height, "{name}");
    assert_eq!(
        c.feature.clearance,
        overhang.map(|_| v),
        "{name}: feature clearance"
    );
    assert_eq!(c.terrain.overhangs().len(), overhang.is_some() as usize);
    for o in c.terrain.overhangs() {
        assert_eq!(o.kind, OverhangKind::Ceiling);
        assert_eq!(o.clearance, v);
        assert_eq!(o.rpy, glam::Vec3::ZERO);
        let s = &c.terrain.solids()[o.solid()];
        assert_eq!((s.tag, &s.shape), (Tag::Overhang, &o.shape()));
        let bottom = o.center.z - o.size.z / 2.0;
        assert!(
            (bottom - (height + v)).abs() < 1e-6,
            "{name}: bottom {bottom}"
        );
        assert!((o.size.z - p.overhang_thickness as f32).abs() < 1e-6);
    }
    // ground first, then overhangs
    let first_overhang = c
        .terrain
        .solids()
        .iter()
        .position(|s| s.tag == Tag::Overhang);
    let ground = c.terrain.solids_tagged(Tag::Ground).count();
    assert_eq!(first_overhang.unwrap_or(ground), ground, "{name}");
    if let Some([min, max]) = c.feature.obstacle {
        let last = &c.terrain.solids()[ground - 1];
        assert_eq!(last.shape, Shape::AxisBox { min, max }, "{name}");
        assert_eq!(min.z, 0.0, "{name}: the obstacle stands on the ground");
    }
}

#[test]
fn every_course_of_the_grid_is_where_its_parameters_say() {
    let p = CourseParams::default();
    let specs = courses::grid(&p);
    assert_eq!(specs.len(), 30);
    let kinds: Vec<CourseKind> = specs.iter().map(|s| s.kind).collect();
    let mut sorted = kinds.clone();
    sorted.sort();
    assert_eq!(kinds, sorted, "overhanging, then obstacle, then combined");
    let mut names: Vec<String> = specs.iter().map(CourseSpec::name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), 30, "names are unique");
    for spec in &specs {
        let c = builder().build(spec).unwrap();
        check_course(&c, &p);
        // the one-call form builds the same
        if spec.value == 0.3 {
            assert_eq!(courses::build(library(), &p, spec).unwrap(), c);
        }
    }
}

#[test]
fn sweeps_have_the_paper_values() {
    let p = CourseParams::default();
    let o = courses::sweep(&p, CourseKind::Overhanging);
    let b = courses::sweep(&p, CourseKind::Obstacle);
    let c = courses::sweep(&p, CourseKind::Combined);
    assert_eq!((o.len(), b.len(), c.len()), (11, 8, 11));
    assert_eq!((o[0], o[10], o[5]), (0.3, 0.8, 0.55));
    assert_eq!((b[0], b[7], b[3]), (0.05, 0.4, 0.2));
    assert_eq!(c, o);
    let p = CourseParams {
        obstacle_heights: (0.1, 0.3, 0.025),
        ..p
    };
    let b = courses::sweep(&p, CourseKind::Obstacle);
    assert_eq!(b.len(), 9);
    assert_eq!(b[1], 0.125);
    assert_eq!(
        CourseSpec::flat(CourseKind::Obstacle, b[1]).name(),
        "obstacle_0.125"
    );
    assert_eq!(
        CourseSpec::flat(CourseKind::Obstacle, b[2]).name(),
        "obstacle_0.15"
    );
}

#[test]
fn rough_backgrounds_are_deterministic_and_keep_the_feature_exact() {
    let p = CourseParams::default();
    for kind in CourseKind::ALL {
        let spec = CourseSpec {
            kind,
            value: 0.35,
            background: Background::Rough,
            seed: 11,
        };
        let rough = builder().build(&spec).unwrap();
        assert_eq!(
            rough,
            builder().build(&spec).unwrap(),
            "same seed, same terrain"
        );
        let flat = builder().build(&CourseSpec::flat(kind, 0.35)).unwrap();
        assert_ne!(rough.terrain.grid.tiles, flat.terrain.grid.tiles);
        let other = builder().build(&CourseSpec { seed: 12, ..spec }).unwrap();
        assert_ne!(rough.terrain.grid.tiles, other.terrain.grid.tiles);
        assert_eq!(spec.name(), format!("{kind}_0.35_rough11"));
        // start and goal tiles and the feature's columns are flat; something else is not
        let g = &rough.terrain.grid;
        let s = g.tile_size;
        let boxes = [flat.feature.obstacle, flat.feature.overhang];
        let (lo, hi) = boxes
            .iter()
            .flatten()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), [a, b]| {
                (lo.min(a.x), hi.max(b.x))
            });
        let columns: Vec<usize> = (0..g.width)
            .filter(|&x| (x as f32) * s < hi + 0.5 && (x as f32 + 1.0) * s > lo - 0.5)
            .collect();
        assert!(!columns.is_empty());
        for y in 0..g.height {
            for &x in &columns {
                assert_eq!(g.names[y * g.width + x], "flat_h0", "{kind} ({x}, {y})");
            }
        }
        for q in [rough.start, rough.goal] {
            let (x, y) = ((q.x / s) as usize, (q.y / s) as usize);
            assert_eq!(g.names[y * g.width + x], "flat_h0", "{kind} at {q}");
        }
        // rough ground lies on the way from the start to the goal (the combined course's 3 m
        // obstacle and its margins cover the whole way between the start and goal tiles)
        let (x0, x1) = ((rough.start.x / s) as usize, (rough.goal.x / s) as usize);
        let row = (rough.start.y / s) as usize;
        assert_eq!(
            (x0..=x1).any(|x| g.names[row * g.width + x] != "flat_h0"),
            kind != CourseKind::Combined,
            "{kind}: rough ground between start and goal"
        );
        assert!(g.names.iter().any(|n| n != "flat_h0"), "{kind}");
        let maps = ElevationMap::new(&rough.terrain, RES).unwrap();
        let flat_maps = ElevationMap::new(&flat.terrain, RES).unwrap();
        assert_ne!(maps.floor.data, flat_maps.floor.data);
        check_course(&rough, &p);
    }
}

#[test]
fn bad_specs_and_params_are_refused() {
    for (kind, value) in [
        (CourseKind::Overhanging, -1.0),
        (CourseKind::Obstacle, f64::NAN),
        (CourseKind::Combined, 9.0),
        (CourseKind::Obstacle, 0.0),
    ] {
        let e = builder()
            .build(&CourseSpec::flat(kind, value))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("{kind} value = {value}")), "{e}");
    }
    let bad = CourseParams {
        grid: (3, 3),
        ..CourseParams::default()
    };
    let e = CourseBuilder::new(library(), &bad).unwrap_err().to_string();
    assert!(e.contains("distance"), "{e}");
}

#[test]
fn every_export_format_writes_a_course() {
    let c = builder()
        .build(&CourseSpec::flat(CourseKind::Combined, 0.5))
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let exporter = Exporter::new(&c.terrain, &c.config, ExportOptions::default()).unwrap();
    let artifacts: Vec<_> = Format::ALL
        .iter()
        .flat_map(|f| f.artifacts())
        .copied()
        .collect();
    let files = exporter.write(&artifacts, dir.path(), "c").unwrap();
    assert_eq!(files.len(), artifacts.len());
    for f in &files {
        let len = std::fs::metadata(dir.path().join(&f.path)).unwrap().len();
        assert!(len > 0 && len == f.bytes, "{}", f.path);
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("c.json")).unwrap()).unwrap();
    assert_eq!(meta["overhangs"].as_array().unwrap().len(), 1);
    assert!(!meta["spawns"].as_array().unwrap().is_empty());
}

/// The `course` object of a course's metadata, checked against the course it was written
/// from and against its manifest entry: the same kind, value, background, seed, name, start,
/// goal and feature; the spawn and goal points are the course's start and goal.
fn check_course_metadata(meta: &serde_json::Value, course: &Course, entry: &ManifestEntry) {
    let name = course.spec.name();
    let info: CourseInfo = serde_json::from_value(meta["course"].clone())
        .unwrap_or_else(|e| panic!("{name}: no course object in the metadata: {e}"));
    assert_eq!(info, course.info(), "{name}");
    assert_eq!(info.kind, course.spec.kind.name(), "{name}");
    assert_eq!(info.value, course.spec.value, "{name}");
    assert_eq!(info.background, course.spec.background.name(), "{name}");
    assert_eq!(info.seed, course.spec.seed, "{name}");
    assert_eq!(
        (info.start, info.goal),
        (course.start, course.goal),
        "{name}"
    );
    assert_eq!(info.feature, course.feature, "{name}");
    // the manifest entry, field by field, as written (JSON text values, not only Rust ones)
    let text = serde_json::to_string(entry).unwrap();
    let mut want: serde_json::Value = serde_json::from_str(&text).unwrap();
    want.as_object_mut().unwrap().remove("files");
    assert_eq!(meta["course"], want, "{name}: metadata vs manifest entry");
    assert_eq!(meta["spawns"], serde_json::json!([want["start"]]), "{name}");
    assert_eq!(meta["goals"], serde_json::json!([want["goal"]]), "{name}");
}

#[test]
fn a_course_writes_its_own_start_goal_and_feature() {
    let dir = tempfile::tempdir().unwrap();
    for spec in [
        CourseSpec::flat(CourseKind::Obstacle, 0.2),
        CourseSpec::flat(CourseKind::Overhanging, 0.45),
        CourseSpec {
            kind: CourseKind::Combined,
            value: 0.3,
            background: Background::Rough,
            seed: 5,
        },
    ] {
        let c = builder().build(&spec).unwrap();
        let exporter = c.exporter(ExportOptions::default()).unwrap();
        let stem = spec.name();
        let files = exporter
            .write(&[Artifact::Preview, Artifact::Meta], dir.path(), &stem)
            .unwrap();
        let meta: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.path().join(format!("{stem}.json"))).unwrap(),
        )
        .unwrap();
        check_course_metadata(&meta, &c, &ManifestEntry::new(&c, files));
        // the preview marks the course's start and goal, not the generic sites
        let maps = ElevationMap::new(&c.terrain, RES).unwrap();
        let own = Sites {
            spawns: vec![c.start],
            goals: vec![c.goal],
        };
        let png = |sites: &Sites| {
            let mut b = Vec::new();
            let img = preview::render(&c.terrain, &maps, sites, &PreviewOptions::default());
            preview::write_png(&mut b, &img).unwrap();
            b
        };
        let written = std::fs::read(dir.path().join(format!("{stem}_preview.png"))).unwrap();
        assert_eq!(
            written,
            png(&own),
            "{stem}: preview of the course's start and goal"
        );
        let generic = find_sites(&c.terrain, &c.config.sites).unwrap();
        assert_ne!(
            generic, own,
            "{stem}: the generic sites differ from the course's"
        );
        assert_ne!(written, png(&generic), "{stem}");
        // a plain exporter of the same terrain keeps the generic sites and has no course
        let plain = Exporter::new(&c.terrain, &c.config, ExportOptions::default()).unwrap();
        assert!(plain.course().is_none());
        assert_eq!(plain.sites().unwrap(), &generic);
        let doc = serde_json::to_value(plain.metadata(&[]).unwrap()).unwrap();
        assert!(
            doc.get("course").is_none(),
            "{stem}: {:?}",
            doc.get("course")
        );
    }
}

// ---- the command line ----

/// Runs `terraingen course` with `args` in `dir`.
fn run(args: &[&str], dir: &Path) -> Output {
    common::run(&[&["course"], args].concat(), dir)
}

#[test]
fn cli_writes_one_course() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &["--kind", "obstacle", "--value", "0.2", "--out", "x.obj"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("x.obj")).unwrap();
    assert!(text.contains("\no ground\n") && text.lines().any(|l| l.starts_with("f ")));
    // the obstacle's top is at 0.2
    assert!(text
        .lines()
        .any(|l| l.starts_with("v ") && l.ends_with(" 0.2")));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains("obstacle_0.20") && out.contains("x.obj"),
        "{out}"
    );
    // a folder with --formats and --name, rough background
    let o = run(
        &[
            "--kind",
            "combined",
            "--value",
            "0.4",
            "--background",
            "rough",
            "--seed",
            "3",
            "--formats",
            "mjcf,meta",
            "--name",
            "c",
            "--out",
            "sub/",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["sub/c.xml", "sub/c.json"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
}

#[test]
fn cli_course_files_carry_the_printed_start_and_goal() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "--kind",
            "obstacle",
            "--value",
            "0.2",
            "--formats",
            "meta,preview",
            "--out",
            "cf/",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(out.contains("goal (6.5, 3.5, 0)"), "{out}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("cf/obstacle_0.20.json")).unwrap())
            .unwrap();
    assert_eq!(meta["goals"], serde_json::json!([[6.5, 3.5, 0.0]]));
    assert_eq!(meta["spawns"], serde_json::json!([[0.5, 3.5, 0.0]]));
    assert_eq!(meta["course"]["kind"], "obstacle");
    assert_eq!(meta["course"]["feature"]["reference_height"], 0.2);
    let c = builder()
        .build(&CourseSpec::flat(CourseKind::Obstacle, 0.2))
        .unwrap();
    let files = vec![];
    check_course_metadata(&meta, &c, &ManifestEntry::new(&c, files));
    assert!(dir.path().join("cf/obstacle_0.20_preview.png").is_file());
}

#[test]
fn cli_writes_the_whole_grid_with_a_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--all", "--out", "all"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let folder = dir.path().join("all");
    let manifest: Manifest =
        serde_json::from_slice(&std::fs::read(folder.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.courses.len(), 30);
    assert_eq!(manifest.params, CourseParams::default());
    for e in &manifest.courses {
        assert_eq!(e.files.len(), 2, "obj and meta");
        for f in &e.files {
            assert!(f.path.starts_with(&e.name), "{}", f.path);
            let len = std::fs::metadata(folder.join(&f.path)).unwrap().len();
            assert_eq!(len, f.bytes, "{}", f.path);
        }
        assert_eq!(e.goal.x - e.start.x, 6.0);
        let meta: serde_json::Value = serde_json::from_slice(
            &std::fs::read(folder.join(format!("{}.json", e.name))).unwrap(),
        )
        .unwrap();
        let spec = CourseSpec {
            kind: e.kind,
            value: e.value,
            background: e.background,
            seed: e.seed,
        };
        check_course_metadata(&meta, &builder().build(&spec).unwrap(), e);
    }
    assert_eq!(std::fs::read_dir(&folder).unwrap().count(), 61);
    // one kind only, other formats
    let o = run(
        &[
            "--all",
            "--kind",
            "obstacle",
            "--formats",
            "stl",
            "--out",
            "obst",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: Manifest =
        serde_json::from_slice(&std::fs::read(dir.path().join("obst/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest.courses.len(), 8);
    assert!(manifest
        .courses
        .iter()
        .all(|e| e.kind == CourseKind::Obstacle));
    assert!(dir.path().join("obst/obstacle_0.05.stl").is_file());
}

#[test]
fn cli_refuses_bad_input_without_output() {
    let dir = tempfile::tempdir().unwrap();
    for (args, says) in [
        (&["--kind", "overhanging", "--value", "-1"][..], "-1"),
        (&["--kind", "overhanging", "--value", "nan"][..], "NaN"),
        (&["--kind", "combined", "--value", "9.5"][..], "9.5"),
        (&["--kind", "bogus", "--value", "0.3"][..], "bogus"),
        (&["--value", "0.3"][..], "--kind"),
        (&["--kind", "obstacle"][..], "--value"),
        (&["--all", "--value", "0.3"][..], "--value"),
    ] {
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--out", "new/x.obj"]);
        let o = run(&a, dir.path());
        assert!(!o.status.success(), "{a:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(says), "{a:?}: {e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{a:?}");
    }
    let e = stderr(&run(
        &["--kind", "combined", "--value", "9.5", "--out", "x.obj"],
        dir.path(),
    ));
    assert!(e.contains("at most 5"), "{e}");
    // --all into a fresh folder with a bad value in the params leaves nothing
    std::fs::write(
        dir.path().join("p.ron"),
        "(obstacle_heights: (0.05, 0.4, -1.0))",
    )
    .unwrap();
    let o = run(&["--all", "--params", "p.ron", "--out", "grid"], dir.path());
    assert!(!o.status.success());
    assert!(stderr(&o).contains("obstacle_heights"), "{}", stderr(&o));
    assert!(!dir.path().join("grid").exists());
}
