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
    ManifestEntry, FLAT_MARGIN,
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
    if c.spec.kind == CourseKind::Procedural {
        return check_beyond_paper(c, p);
    }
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
        _ => return check_beyond_paper(c, p),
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

/// The kinds beyond the paper, checked through the elevation map: the tilted plates'
/// clearance at their low edge and along their slope, the walls and the opening, the
/// procedural terrain's start and goal on its sites.
fn check_beyond_paper(c: &Course, p: &CourseParams) {
    let name = c.spec.name();
    let maps = ElevationMap::new(&c.terrain, RES).unwrap();
    let clearance: GridMap = maps.clearance();
    let floor = &maps.floor;
    let v = c.spec.value as f32;
    let second = c.spec.second.unwrap_or(0.0) as f32;
    let mid = p.midpoint() as f32;
    let wall_h = p.wall_height as f32;
    // ground first, then overhangs, made through Overhang::new + add_overhang
    let ground = c.terrain.solids_tagged(Tag::Ground).count();
    assert!(
        c.terrain.solids()[..ground]
            .iter()
            .all(|s| s.tag == Tag::Ground),
        "{name}"
    );
    for o in c.terrain.overhangs() {
        let s = &c.terrain.solids()[o.solid()];
        assert_eq!((s.tag, &s.shape), (Tag::Overhang, &o.shape()), "{name}");
    }
    let cells = |f: &mut dyn FnMut(Vec2, usize, usize)| {
        for iy in 0..floor.ny {
            for ix in 0..floor.nx {
                f(floor.cell_center(ix, iy), ix, iy);
            }
        }
    };
    match c.spec.kind {
        CourseKind::TiltedPitch => {
            // the plate falls towards the goal; its lowest point is v over every row
            let o = &c.terrain.overhangs()[0];
            assert_eq!(o.kind, OverhangKind::TiltedPlate, "{name}");
            assert_eq!(o.rpy, glam::Vec3::new(0.0, second, 0.0), "{name}");
            let mut lowest = vec![f32::INFINITY; floor.ny];
            let mut along = Vec::new();
            cells(&mut |q, ix, iy| {
                let got = clearance.get(ix, iy);
                lowest[iy] = lowest[iy].min(got);
                if iy == floor.ny / 2 && got.is_finite() {
                    along.push((q.x, got));
                }
            });
            let slack = RES * second.tan() + 1e-4;
            for l in &lowest {
                assert!(
                    *l >= v - 1e-4 && *l <= v + slack,
                    "{name}: lowest {l}, want {v}"
                );
            }
            // the slope: clearance falls by tan(angle) per metre
            // (away from the ends, where the raster meets the plate's end faces)
            let ends = (along[0].0 + 0.2, along[along.len() - 1].0 - 0.2);
            let inner: Vec<(f32, f32)> = along
                .iter()
                .copied()
                .filter(|&(x, _)| x >= ends.0 && x <= ends.1)
                .collect();
            let (x0, c0) = inner[0];
            let (x1, c1) = inner[inner.len() - 1];
            let slope = (c0 - c1) / (x1 - x0);
            assert!((slope - second.tan()).abs() < 0.02, "{name}: slope {slope}");
            assert!(x0 < mid && x1 > mid, "{name}: over the midpoint");
        }
        CourseKind::TiltedRoll | CourseKind::NarrowOpening => {
            let (depth, (lo, hi)) = if c.spec.kind == CourseKind::TiltedRoll {
                (p.tilted_depth as f32, p.corridor())
            } else {
                (p.opening_depth as f32, p.opening(c.spec.value))
            };
            let (lo, hi) = (lo as f32, hi as f32);
            let mut free = 0;
            cells(&mut |q, ix, iy| {
                let (Some(in_x), Some(in_y)) = (
                    inside(q.x, mid - depth / 2.0, mid + depth / 2.0),
                    inside(q.y, lo, hi),
                ) else {
                    return;
                };
                // a rough background is flat only near the feature
                let flat = c.spec.background == Background::Flat
                    || (q.x - mid).abs() < depth / 2.0 + FLAT_MARGIN as f32 - RES;
                if !flat {
                    return;
                }
                let f = floor.get(ix, iy);
                let want = if in_x && !in_y { wall_h } else { 0.0 };
                assert!(
                    (f - want).abs() < 1e-6,
                    "{name}: floor {f} at {q}, want {want}"
                );
                if !(in_x && in_y) {
                    return;
                }
                free += 1;
                let got = clearance.get(ix, iy);
                if c.spec.kind == CourseKind::NarrowOpening {
                    let want = if second < wall_h {
                        second
                    } else {
                        f32::INFINITY
                    };
                    let close = got == want || (got - want).abs() < 1e-5;
                    assert!(close, "{name}: opening height {got} at {q}, want {want}");
                } else {
                    // rising from v at the low edge by tan(angle) per metre across
                    let o = &c.terrain.overhangs()[0];
                    let edge = lo + 0.001 + o.size.z * second.sin();
                    let want = v + (q.y - edge) * second.tan();
                    if q.y > edge + RES {
                        assert!(
                            (got - want).abs() < 2e-3,
                            "{name}: {got} at {q}, want {want}"
                        );
                    }
                }
            });
            assert!(free > 0, "{name}: the way through is open");
            let width = if c.spec.kind == CourseKind::NarrowOpening {
                c.spec.value as f32
            } else {
                p.corridor_width as f32
            };
            assert!((hi - lo - width).abs() < 1e-6);
        }
        CourseKind::Procedural => {
            // start and goal are the terrain's first spawn and goal sites
            let sites = find_sites(&c.terrain, &c.config.sites).unwrap();
            assert_eq!(Some(&c.start), sites.spawns.first(), "{name}");
            assert_eq!(Some(&c.goal), sites.goals.first(), "{name}");
            assert!(
                !c.terrain.overhangs().is_empty(),
                "{name}: it has overhangs"
            );
            assert_eq!(c.terrain.seed, c.spec.seed);
            assert!(c.spec.seed >= courses::PROCEDURAL_SEED_BASE, "held out");
        }
        _ => unreachable!(),
    }
}

#[test]
fn the_grids_beyond_the_paper_are_where_their_parameters_say() {
    let p = CourseParams::default();
    let all = courses::all(&p);
    assert_eq!(
        &all[..30],
        &courses::grid(&p)[..],
        "the paper's grid comes first"
    );
    let mut names: Vec<String> = all.iter().map(CourseSpec::name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), all.len(), "names are unique");
    let count = |k| all.iter().filter(|s| s.kind == k).count();
    assert_eq!(count(CourseKind::TiltedPitch), 9);
    assert_eq!(count(CourseKind::TiltedRoll), 9);
    assert_eq!(count(CourseKind::NarrowOpening), 15);
    assert_eq!(count(CourseKind::Procedural), 10);
    for spec in &all[30..] {
        let c = builder().build(spec).unwrap();
        check_course(&c, &p);
    }
    let s = CourseSpec::with_second(CourseKind::TiltedPitch, 0.45, 0.2);
    assert_eq!(s.name(), "tilted_pitch0.20_0.45");
    assert_eq!(s.label(), "pitch 0.20 · 0.45");
    let s = CourseSpec::with_second(CourseKind::NarrowOpening, 0.5, 0.3);
    assert_eq!(s.name(), "narrow_opening_w0.50_h0.30");
    assert_eq!(
        s.on(Background::Rough, 4).name(),
        "narrow_opening_w0.50_h0.30_rough4"
    );
    assert_eq!(CourseSpec::procedural(3).name(), "procedural_1000000003");
    assert_eq!(
        CourseSpec::procedural(3).on(Background::Rough, 4),
        CourseSpec::procedural(3)
    );
    // the paper's specs serialise as before: no second value
    let text = serde_json::to_string(&CourseSpec::flat(CourseKind::Obstacle, 0.2)).unwrap();
    assert_eq!(
        text,
        r#"{"kind":"obstacle","value":0.2,"background":"flat","seed":0}"#
    );
    // rough backgrounds keep the feature exact here too
    let rough = builder()
        .build(&CourseSpec::with_second(CourseKind::TiltedRoll, 0.2, 0.25).on(Background::Rough, 3))
        .unwrap();
    check_course(&rough, &p);
    // a second value is required where the kind has one, refused elsewhere
    for bad in [
        CourseSpec::flat(CourseKind::TiltedRoll, 0.2),
        CourseSpec::with_second(CourseKind::Obstacle, 0.2, 0.1),
        CourseSpec::with_second(CourseKind::NarrowOpening, 9.0, 0.5),
        CourseSpec::with_second(CourseKind::TiltedPitch, 0.3, 2.0),
    ] {
        let e = builder().build(&bad).unwrap_err().to_string();
        assert!(e.contains("value"), "{e}");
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
    for kind in CourseKind::PAPER {
        let spec = CourseSpec {
            kind,
            value: 0.35,
            background: Background::Rough,
            seed: 11,
            second: None,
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
            second: None,
        },
        CourseSpec::with_second(CourseKind::NarrowOpening, 0.5, 0.5),
        CourseSpec::procedural(1),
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

/// FNV-1a (64 bit) over `names` (sorted) in `dir`: each name, a 0 byte, its bytes, a 0 byte.
fn files_hash(dir: &Path, names: &[String]) -> u64 {
    let mut names = names.to_vec();
    names.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for n in &names {
        let bytes = std::fs::read(dir.join(n)).unwrap();
        for b in n.bytes().chain([0]).chain(bytes).chain([0]) {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// [`files_hash`] of the paper grid's obj and meta files as main's `terraingen course --all`
/// wrote them before the kinds beyond the paper existed (main at fb1b732).
const MAIN_PAPER_GRID_HASH: u64 = 0x34c0_29a9_c190_5a65;

/// [`files_hash`] of the OBJ and MJCF of main's `course --kind combined --value 0.4
/// --background rough --seed 3 --formats obj,meta,mjcf` (main at 19ae307, before the MJCF
/// merged its boxes: today's MJCF with `--mjcf-names`; the metadata now lists other file
/// sizes). Since 5549dc8 the MJCF writes each hfield's heights above its lowest vertex (and
/// shares identical hfields): compared with 43c7003's files, the OBJ is the same bytes and the
/// MJCF differs only in its 5 `<hfield>` lines. Since 5834ff6 the classes default their geoms
/// to `type="box"` and box geoms leave it out: compared with 570f5e4's files, the OBJ is the
/// same bytes and the MJCF is the same once every ` type="box"` is deleted from both.
const MAIN_ROUGH_COMBINED_HASH: u64 = 0x88cf_dabe_832d_563e;

#[test]
fn a_rough_paper_course_is_byte_for_byte_mains() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &'static str| {
        [
            "--kind",
            "combined",
            "--value",
            "0.4",
            "--background",
            "rough",
            "--seed",
            "3",
            "--formats",
            "obj,meta,mjcf",
            "--out",
            out,
        ]
    };
    let named: Vec<&str> = args("n/").into_iter().chain(["--mjcf-names"]).collect();
    for a in [&named[..], &args("r/")[..]] {
        let o = run(a, dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // main's files: the default run's OBJ and the MJCF with --mjcf-names (the default MJCF
    // merges boxes and names no geom)
    let names = ["obj", "xml"].map(|e| format!("combined_0.40_rough3.{e}"));
    let mains = dir.path().join("m");
    std::fs::create_dir(&mains).unwrap();
    for (n, from) in names.iter().zip(["r", "n"]) {
        std::fs::copy(dir.path().join(from).join(n), mains.join(n)).unwrap();
    }
    assert_eq!(files_hash(&mains, &names), MAIN_ROUGH_COMBINED_HASH);
    let read = |d: &str, n: &String| std::fs::read(dir.path().join(d).join(n)).unwrap();
    assert_eq!(read("r", &names[0]), read("n", &names[0]));
    assert!(read("r", &names[1]).len() < read("n", &names[1]).len());
}

#[test]
fn cli_writes_the_whole_grid_with_a_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--all", "--out", "all"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let folder = dir.path().join("all");
    let manifest: Manifest =
        serde_json::from_slice(&std::fs::read(folder.join("manifest.json")).unwrap()).unwrap();
    let all = courses::all(&CourseParams::default());
    assert_eq!(manifest.courses.len(), all.len());
    assert_eq!(manifest.params, CourseParams::default());
    let names: Vec<String> = all.iter().map(CourseSpec::name).collect();
    let written: Vec<String> = manifest.courses.iter().map(|e| e.name.clone()).collect();
    assert_eq!(written, names, "every kind, in grid order");
    for e in &manifest.courses {
        assert_eq!(e.files.len(), 2, "obj and meta");
        for f in &e.files {
            assert!(f.path.starts_with(&e.name), "{}", f.path);
            let len = std::fs::metadata(folder.join(&f.path)).unwrap().len();
            assert_eq!(len, f.bytes, "{}", f.path);
        }
        if e.kind != CourseKind::Procedural {
            assert_eq!(e.goal.x - e.start.x, 6.0);
        }
        let meta: serde_json::Value = serde_json::from_slice(
            &std::fs::read(folder.join(format!("{}.json", e.name))).unwrap(),
        )
        .unwrap();
        let spec = CourseSpec {
            kind: e.kind,
            value: e.value,
            background: e.background,
            seed: e.seed,
            second: e.second,
        };
        assert_eq!(spec.name(), e.name);
        check_course_metadata(&meta, &builder().build(&spec).unwrap(), e);
    }
    assert_eq!(
        std::fs::read_dir(&folder).unwrap().count(),
        2 * all.len() + 1
    );
    // the paper's 30 courses are byte for byte what main wrote before the new kinds
    let paper: Vec<String> = courses::grid(&CourseParams::default())
        .iter()
        .flat_map(|s| [format!("{}.json", s.name()), format!("{}.obj", s.name())])
        .collect();
    assert_eq!(files_hash(&folder, &paper), MAIN_PAPER_GRID_HASH);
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

#[test]
fn cli_writes_and_checks_the_kinds_beyond_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "--kind",
            "tilted_pitch",
            "--value",
            "0.4",
            "--second",
            "0.2",
            "--formats",
            "meta",
            "--out",
            "tp/",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let meta: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("tp/tilted_pitch0.20_0.40.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(meta["course"]["kind"], "tilted_pitch");
    assert_eq!(meta["course"]["value"], 0.4);
    let c = builder()
        .build(&CourseSpec::with_second(CourseKind::TiltedPitch, 0.4, 0.2))
        .unwrap();
    check_course_metadata(&meta, &c, &ManifestEntry::new(&c, vec![]));
    for (args, name) in [
        (
            &[
                "--kind",
                "narrow_opening",
                "--value",
                "0.5",
                "--second",
                "0.3",
            ][..],
            "narrow_opening_w0.50_h0.30",
        ),
        (
            &[
                "--kind",
                "tilted_roll",
                "--value",
                "0.2",
                "--second",
                "0.25",
            ][..],
            "tilted_roll0.25_0.20",
        ),
        (
            &["--kind", "procedural", "--value", "2"][..],
            "procedural_1000000002",
        ),
    ] {
        let mut a = args.to_vec();
        a.extend(["--formats", "obj", "--out", "more/"]);
        let o = run(&a, dir.path());
        assert!(o.status.success(), "{a:?}: {}", stderr(&o));
        assert!(
            dir.path().join(format!("more/{name}.obj")).is_file(),
            "{a:?}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    // bad values: a clear error naming the flag, a failure status, nothing written
    let dir = tempfile::tempdir().unwrap();
    for (args, says) in [
        (
            &["--kind", "tilted_pitch", "--value", "0.4"][..],
            "--second",
        ),
        (
            &["--kind", "tilted_roll", "--value", "0.2", "--second", "2"][..],
            "--second",
        ),
        (
            &[
                "--kind",
                "tilted_roll",
                "--value",
                "0.2",
                "--second",
                "-0.1",
            ][..],
            "--second",
        ),
        (
            &["--kind", "obstacle", "--value", "0.2", "--second", "0.1"][..],
            "--second",
        ),
        (
            &["--kind", "narrow_opening", "--value", "0.5"][..],
            "--second",
        ),
        (
            &[
                "--kind",
                "narrow_opening",
                "--value",
                "4.5",
                "--second",
                "0.5",
            ][..],
            "--value",
        ),
        (
            &[
                "--kind",
                "narrow_opening",
                "--value",
                "0.5",
                "--second",
                "nan",
            ][..],
            "--second",
        ),
        (&["--kind", "procedural", "--value", "1.5"][..], "--value"),
        (&["--kind", "procedural", "--value", "-1"][..], "--value"),
        (&["--all", "--second", "0.2"][..], "--second"),
    ] {
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--out", "new/x.obj"]);
        let o = run(&a, dir.path());
        assert!(!o.status.success(), "{a:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(says), "{a:?}: {e}");
        assert!(o.stdout.is_empty(), "{a:?}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{a:?}");
    }
}
