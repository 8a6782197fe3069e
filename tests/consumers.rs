//! Our files loaded by the tools users use: trimesh (OBJ, STL, PLY, GLB), usd-core (USDA),
//! MuJoCo (MJCF: compiles, and spheres dropped on the ground and on an overhang rest where our
//! heightmap and solids say), numpy and Pillow (rasters).
//!
//! The checks are Python scripts in `tests/consumers/`, given a JSON spec of what they must
//! find. They need `python3` with the pinned packages of `tests/consumers/requirements.txt`, so
//! they are ignored tests: `cargo test --release` lists them as ignored with the command that
//! runs them, and `.ci/run` installs the packages and runs them with `-- --ignored`. Run that
//! way, a missing interpreter or package fails the test (it never passes without checking).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use glam::Vec2;
use serde_json::json;
use terraingen::export::merge::BoxMerge;
use terraingen::maps::{vertical_extent, ElevationMap};
use terraingen::{generate, Config, Terrain, TileLibrary};

const SEED: u64 = 4;
const GRID: (usize, usize) = (10, 10);

/// The Python interpreter with every consumer importable; panics, naming what is missing,
/// otherwise: these tests run only when asked for (`--ignored`), and then must not pass
/// without checking.
fn python() -> &'static str {
    static FOUND: OnceLock<Result<(), String>> = OnceLock::new();
    let found = FOUND.get_or_init(|| {
        match Command::new("python3")
            .args(["-c", "import numpy, PIL, trimesh, rtree, mujoco, pxr"])
            .output()
        {
            Ok(o) if o.status.success() => Ok(()),
            // the last line of the traceback: "ModuleNotFoundError: No module named 'mujoco'"
            Ok(o) => Err(String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("no output")
                .trim()
                .to_owned()),
            Err(e) => Err(format!("cannot run python3: {e}")),
        }
    });
    if let Err(why) = found {
        panic!(
            "the consumer checks need python3 with numpy, pillow, trimesh, rtree, mujoco and usd-core \
             ({why}); install them with `pip install -r tests/consumers/requirements.txt`"
        );
    }
    "python3"
}

/// The terrain, written in every format by the CLI into a fresh folder.
struct Fixture {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    terrain: Terrain,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let o = Command::new(env!("CARGO_BIN_EXE_terraingen"))
            .args([
                "--seed",
                &SEED.to_string(),
                "--grid",
                &format!("{}x{}", GRID.0, GRID.1),
            ])
            .args(["--formats", "all", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let config = Config {
            grid: GRID,
            ..Config::default()
        };
        let terrain = generate(&TileLibrary::default(), &config, SEED).unwrap();
        Fixture {
            _tmp: tmp,
            dir,
            terrain,
        }
    })
}

fn check(script: &str, spec: serde_json::Value) {
    let py = python();
    let f = fixture();
    let spec_path = f.dir.join(format!("{script}.spec.json"));
    std::fs::write(&spec_path, serde_json::to_string_pretty(&spec).unwrap()).unwrap();
    let script_path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/consumers")
        .join(format!("{script}.py"));
    let o = Command::new(py)
        .arg(&script_path)
        .arg(&spec_path)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    eprintln!("{script}:\n{out}{err}");
    assert!(o.status.success(), "{script} failed:\n{out}\n{err}");
}

fn path(name: &str) -> String {
    fixture().dir.join(name).display().to_string()
}

fn counts() -> serde_json::Value {
    let m = fixture().terrain.to_mesh();
    let b = fixture().terrain.bounds();
    json!({
        "ground": {"vertices": m.ground.vertices.len(), "triangles": m.ground.triangles.len()},
        "overhangs": {"vertices": m.overhangs.vertices.len(), "triangles": m.overhangs.triangles.len()},
        "bounds": [b.min, b.max],
    })
}

#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --test consumers -- --ignored"]
fn trimesh_loads_obj_stl_ply_glb_with_our_counts() {
    let mut spec = counts();
    spec["files"] = json!({
        "obj": path("terrain.obj"), "stl": path("terrain.stl"),
        "ply": path("terrain.ply"), "glb": path("terrain.glb"),
    });
    check("check_meshes", spec);
}

#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --test consumers -- --ignored"]
fn usd_core_opens_the_stage_with_collision_meshes() {
    let mut spec = counts();
    spec["usda"] = json!(path("terrain.usda"));
    check("check_usd", spec);
}

#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --test consumers -- --ignored"]
fn numpy_and_pillow_read_the_rasters_as_documented() {
    let f = fixture();
    let maps = ElevationMap::new(&f.terrain, 0.05).unwrap();
    let clearance = maps.clearance();
    // a few cells, with their values from the library (the files must hold the same)
    let cells: Vec<serde_json::Value> = [
        (0, 0),
        (17, 230),
        (200, 3),
        (399, 399),
        (150, 151),
        (390, 7),
    ]
    .iter()
    .map(|&(ix, iy)| {
        let c = clearance.get(ix, iy);
        json!({"ix": ix, "iy": iy, "floor": maps.floor.get(ix, iy),
                   "clearance": if c.is_finite() { json!(c) } else { json!("inf") }})
    })
    .collect();
    check(
        "check_rasters",
        json!({"meta": path("terrain.json"), "dir": f.dir.display().to_string(), "cells": cells}),
    );
}

/// The union mesh and its signed distance field (cargo feature `union`; not in `--formats all`),
/// written by the CLI beside the voxels, checked by trimesh (closed volume, distances, inside
/// tests) and numpy (the layout of the metadata).
#[cfg(feature = "union")]
#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --features union --test consumers -- --ignored"]
fn trimesh_finds_the_union_closed_and_the_sdf_its_signed_distance() {
    let f = fixture();
    let dir = f.dir.join("union");
    let o = Command::new(env!("CARGO_BIN_EXE_terraingen"))
        .args(["--seed", &SEED.to_string()])
        .args(["--grid", &format!("{}x{}", GRID.0, GRID.1)])
        .args(["--formats", "union,sdf,voxels,meta", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b = f.terrain.bounds();
    check(
        "check_union",
        json!({"meta": dir.join("terrain.json").display().to_string(),
               "dir": dir.display().to_string(), "bounds": [b.min, b.max], "samples": 2000}),
    );
}

/// Flat open spots for the MuJoCo drops: every 2 m, the floor flat within 2 mm over a 0.15 m
/// radius and nothing above, at several heights.
fn drop_points(t: &Terrain) -> Vec<serde_json::Value> {
    let maps = ElevationMap::new(t, 0.02).unwrap();
    let m = &maps.floor;
    let mut out = Vec::new();
    let mut heights: Vec<i32> = Vec::new();
    let ext = t.extent();
    let mut y = 0.5;
    while y < ext.y - 0.5 {
        let mut x = 0.5;
        while x < ext.x - 0.5 {
            let p = Vec2::new(x, y);
            let z = m.sample(p).unwrap();
            let flat = (0..24).all(|k| {
                let q =
                    p + Vec2::from_angle(k as f32 * 0.2618) * (0.15 * ((k % 3 + 1) as f32 / 3.0));
                (m.sample(q).unwrap() - z).abs() < 2e-3
                    && maps.ceiling.sample(q).unwrap().is_infinite()
            });
            let key = (z * 20.0).round() as i32;
            if flat && heights.iter().filter(|&&h| h == key).count() < 2 {
                heights.push(key);
                out.push(json!({"label": format!("ground z={z:.2}"), "x": x, "y": y, "z_expected": z, "tol": 0.005}));
            }
            x += 1.37;
        }
        y += 1.61;
    }
    out
}

#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --test consumers -- --ignored"]
fn mujoco_compiles_the_mjcf_and_spheres_rest_where_our_maps_say() {
    let t = &fixture().terrain;
    let mut drops = drop_points(t);
    let distinct: std::collections::BTreeSet<i64> = drops
        .iter()
        .map(|d| (d["z_expected"].as_f64().unwrap() * 100.0).round() as i64)
        .collect();
    assert!(
        drops.len() >= 6 && distinct.len() >= 3,
        "weak test: {drops:?}"
    );
    // on top of level overhangs with nothing above them
    let mut on_overhangs = 0;
    for o in t.overhangs() {
        if o.rpy.x.abs() > 1e-6 || o.rpy.y.abs() > 1e-6 {
            continue;
        }
        let top = o.center.z + o.size.z * 0.5;
        let p = Vec2::new(o.center.x, o.center.y);
        // nothing above the drop point within the sphere's radius
        let covered = (0..9).any(|k| {
            let r = if k == 8 { 0.0 } else { 0.06 };
            let q = p + Vec2::from_angle(k as f32 * 0.785) * r;
            t.overhangs().iter().any(|other| {
                vertical_extent(&other.shape(), q).is_some_and(|(lo, _)| lo > top - 1e-3)
            })
        });
        if !covered {
            drops.push(json!({"label": format!("{:?} top z={top:.2}", o.kind), "x": p.x, "y": p.y, "z_expected": top, "tol": 0.005}));
            on_overhangs += 1;
        }
    }
    assert!(on_overhangs >= 1, "no level overhang to drop on");
    check(
        "check_mujoco",
        json!({"mjcf": path("terrain.xml"), "radius": 0.05, "drops": drops,
               "geoms": BoxMerge::new(t.solids()).geom_count()}),
    );
}

#[test]
#[ignore = "needs Python consumers: pip install -r tests/consumers/requirements.txt, then cargo test --release --test consumers -- --ignored"]
fn mujoco_rays_hit_our_surface_at_every_raster_cell() {
    // with and without overhangs; the default MJCF writes each ramp corner as one heightfield
    // cell (as two prisms, their shared vertical face made MuJoCo's rays fall through it)
    let library = TileLibrary::default();
    let res = 0.05f32;
    let tmp = tempfile::tempdir().unwrap();
    let cases = [(SEED, true), (1, false), (7, true)];
    for (seed, overhangs) in cases {
        let mut config = Config {
            grid: GRID,
            ..Config::default()
        };
        if !overhangs {
            config.overhangs = None;
        }
        let t = generate(&library, &config, seed).unwrap();
        let dir = tmp.path().join(format!("s{seed}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut xml = Vec::new();
        terraingen::export::mjcf::write_mjcf(&mut xml, &t, "t", false).unwrap();
        std::fs::write(dir.join("t.xml"), xml).unwrap();
        let index = terraingen::SolidIndex::new(&t);
        let ext = t.bounds().max;
        let (nx, ny) = (
            (ext.x / res).round() as usize,
            (ext.y / res).round() as usize,
        );
        let mut tops = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let p = Vec2::new((ix as f32 + 0.5) * res, (iy as f32 + 0.5) * res);
                let mut top = f32::NAN;
                index.column(p, |_, _, hi| {
                    top = if top.is_nan() { hi } else { top.max(hi) }
                });
                tops.push(top);
            }
        }
        let mut npy = Vec::new();
        terraingen::export::npy::write_npy(&mut npy, &[ny, nx], &tops).unwrap();
        std::fs::write(dir.join("tops.npy"), npy).unwrap();
        let spec = dir.join("rays.spec.json");
        let body = json!({"mjcf": "t.xml", "tops": "tops.npy", "resolution": res, "tol": 1e-4});
        std::fs::write(&spec, body.to_string()).unwrap();
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/consumers/check_mujoco_rays.py");
        let o = Command::new(python())
            .arg(&script)
            .arg(&spec)
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        eprintln!("seed {seed}: {out}{err}");
        assert!(o.status.success(), "seed {seed}:\n{out}\n{err}");
    }
}

/// Run as asked for (`--ignored`) without Python on `PATH`, a consumer check fails with a
/// message naming what is missing, instead of passing without checking.
#[test]
fn an_ignored_check_run_without_python_fails_and_says_why() {
    let empty = tempfile::tempdir().unwrap();
    let o = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "usd_core_opens_the_stage_with_collision_meshes",
        ])
        .env("PATH", empty.path())
        .output()
        .unwrap();
    let out = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!o.status.success(), "passed without Python:\n{out}");
    assert!(
        out.contains("the consumer checks need python3") && out.contains("1 failed"),
        "{out}"
    );
}
