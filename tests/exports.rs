//! Exports checked against independent computations: heightmap and clearance against parry3d
//! ray casts on our meshes, voxels against parry3d point tests, the metadata against the
//! terrain, format selection, all-or-nothing writes and determinism.

use std::path::Path;

use glam::{Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh as ParryMesh};
use terraingen::export::bundle::{save, Artifact, ExportOptions, Exporter, Format};
use terraingen::maps::{ElevationMap, VoxelGrid};
use terraingen::{generate, Config, Shape, Tag, Terrain, TileLibrary};

fn terrain(grid: (usize, usize), seed: u64) -> (Terrain, Config) {
    let config = Config {
        grid,
        ..Config::default()
    };
    (
        generate(&TileLibrary::default(), &config, seed).unwrap(),
        config,
    )
}

fn parry(m: &terraingen::TriMesh) -> ParryMesh {
    ParryMesh::new(m.vertices.clone(), m.triangles.clone()).unwrap()
}

/// A deterministic scatter of `n` indices below `len`.
fn scatter(n: usize, len: usize, salt: u64) -> impl Iterator<Item = usize> {
    (0..n as u64).map(move |k| (terraingen::rng::derive(salt, &[k]) % len as u64) as usize)
}

#[test]
fn heightmap_and_clearance_agree_with_ray_casts_on_the_mesh() {
    for seed in [1, 7] {
        let (t, _) = terrain((8, 8), seed);
        assert!(!t.overhangs().is_empty());
        let mesh = t.to_mesh();
        let (ground, over) = (parry(&mesh.ground), parry(&mesh.overhangs));
        let maps = ElevationMap::new(&t, 0.05).unwrap();
        let clearance = maps.clearance();
        let m = &maps.floor;
        assert_eq!((m.nx, m.ny), (320, 320));
        let top = t.bounds().max.z + 1.0;
        let mut under = 0;
        for k in scatter(4000, m.nx * m.ny, seed) {
            let (ix, iy) = (k % m.nx, k / m.nx);
            let p = m.cell_center(ix, iy);
            let down = Ray::new(p.extend(top), -Vec3::Z);
            let toi = ground
                .cast_ray(&Pose::IDENTITY, &down, 100.0, false)
                .expect("every point of the terrain has ground");
            let z = top - toi;
            assert!(
                (z - m.get(ix, iy)).abs() < 1e-4,
                "floor at {p}: ray {z}, map {}",
                m.get(ix, iy)
            );
            let up = Ray::new(p.extend(z + 1e-4), Vec3::Z);
            match over.cast_ray(&Pose::IDENTITY, &up, 100.0, false) {
                Some(d) => {
                    under += 1;
                    let c = clearance.get(ix, iy);
                    assert!(
                        (d + 1e-4 - c).abs() < 1e-3,
                        "clearance at {p}: ray {d}, map {c}"
                    );
                    assert!(
                        c >= 0.3 - 1e-3,
                        "clearance below the configured minimum: {c}"
                    );
                }
                None => assert_eq!(clearance.get(ix, iy), f32::INFINITY, "at {p}"),
            }
        }
        assert!(
            under > 20,
            "few samples under overhangs ({under}): the test is weak"
        );
    }
}

#[test]
fn voxels_agree_with_independent_point_tests() {
    let (t, _) = terrain((6, 6), 3);
    let mesh = t.to_mesh();
    let ground = parry(&mesh.ground);
    let v = VoxelGrid::new(&t, 0.1).unwrap();
    let [nx, ny, nz] = v.dims;
    assert_eq!((nx, ny), (120, 120));
    assert!(v.origin.z <= t.bottom && v.origin.z + nz as f32 * 0.1 >= t.bounds().max.z);
    let cuboids: Vec<(Pose, Cuboid)> = t
        .solids_tagged(Tag::Overhang)
        .map(|s| match &s.shape {
            Shape::Cuboid {
                center,
                half_extents,
                rotation,
            } => (
                Pose::from_parts(*center, *rotation),
                Cuboid::new(*half_extents),
            ),
            other => panic!("overhang is not a cuboid: {other:?}"),
        })
        .collect();
    let top = t.bounds().max.z + 1.0;
    let (mut occupied, mut overhang_hits) = (0, 0);
    for k in scatter(20_000, nx * ny * nz, 11) {
        let (ix, iy, iz) = (k / (ny * nz), (k / nz) % ny, k % nz);
        let c = v.voxel_center(ix, iy, iz);
        // every ground solid is a column from the bottom up to the ground's top surface
        // the ground's top from rays at the centre and 1 mm around it; where they disagree the
        // centre is on a vertical face, where rounding decides, and it is skipped
        let tops: Vec<f32> = [
            (0.0, 0.0),
            (1e-3, 0.0),
            (-1e-3, 0.0),
            (0.0, 1e-3),
            (0.0, -1e-3),
        ]
        .iter()
        .map(|(dx, dy)| {
            let o = Vec3::new(c.x + dx, c.y + dy, top);
            top - ground
                .cast_ray(&Pose::IDENTITY, &Ray::new(o, -Vec3::Z), 100.0, false)
                .unwrap()
        })
        .collect();
        let ground_top = tops[0];
        if tops.iter().any(|z| (z - ground_top).abs() > 1e-4) || (ground_top - c.z).abs() < 1e-4 {
            continue;
        }
        let in_ground = c.z >= t.bottom && c.z <= ground_top;
        let in_overhang = cuboids
            .iter()
            .any(|(pose, cub)| cub.contains_point(pose, c));
        let expected = in_ground || in_overhang;
        assert_eq!(v.get(ix, iy, iz), expected, "voxel {ix} {iy} {iz} at {c}");
        occupied += expected as usize;
        overhang_hits += in_overhang as usize;
    }
    assert!(
        occupied > 1000 && overhang_hits > 5,
        "{occupied} {overhang_hits}"
    );
}

#[test]
fn metadata_describes_the_terrain_and_its_files() {
    let (t, config) = terrain((10, 10), 5);
    let dir = tempfile::tempdir().unwrap();
    let ex = Exporter::new(&t, &config, ExportOptions::default()).unwrap();
    let arts: Vec<Artifact> = [
        Format::Obj,
        Format::Heightmap,
        Format::Clearance,
        Format::Voxels,
        Format::Meta,
    ]
    .iter()
    .flat_map(|f| f.artifacts())
    .copied()
    .collect();
    let files = ex.write(&arts, dir.path(), "t").unwrap();
    let names: Vec<&str> = files.iter().map(|f| f.path.as_str()).collect();
    assert_eq!(
        names,
        [
            "t.obj",
            "t_heightmap.npy",
            "t_heightmap.png",
            "t_clearance.npy",
            "t_voxels.npy",
            "t.json"
        ]
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("t.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"], 5);
    assert_eq!(meta["export_options"]["voxel_size"].as_f64(), Some(0.1));
    assert!(meta["frame"]["up"].as_str().unwrap().starts_with("+z"));
    assert_eq!(meta["version"], env!("CARGO_PKG_VERSION"));
    let back: Config = serde_json::from_value(meta["config"].clone()).unwrap();
    assert_eq!(back, config);
    let rows = meta["grid"]["names"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    for (y, row) in rows.iter().enumerate() {
        for (x, name) in row.as_array().unwrap().iter().enumerate() {
            assert_eq!(name.as_str().unwrap(), t.grid.names[y * 10 + x]);
        }
    }
    assert_eq!(
        meta["overhangs"].as_array().unwrap().len(),
        t.overhangs().len()
    );
    // every file but the metadata itself is listed with its real size
    let listed = meta["files"].as_array().unwrap();
    assert_eq!(listed.len(), 5);
    for f in listed {
        let p = dir.path().join(f["path"].as_str().unwrap());
        assert_eq!(
            std::fs::metadata(p).unwrap().len(),
            f["bytes"].as_u64().unwrap()
        );
    }
    // spawn points lie in the spawn area, goals in the east column, all on flat free ground
    let maps = ex.maps().unwrap();
    let clearance = maps.clearance();
    let pts = |key: &str| -> Vec<Vec3> {
        meta[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let a: Vec<f32> = p
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap() as f32)
                    .collect();
                Vec3::new(a[0], a[1], a[2])
            })
            .collect()
    };
    let (spawns, goals) = (pts("spawns"), pts("goals"));
    assert!(!spawns.is_empty() && !goals.is_empty());
    assert!(spawns.len() <= config.sites.count && goals.len() <= config.sites.count);
    let r = config.sites.radius as f32;
    for (p, is_spawn) in spawns
        .iter()
        .map(|p| (p, true))
        .chain(goals.iter().map(|p| (p, false)))
    {
        if is_spawn {
            assert!(
                p.x >= t.spawn[0].x
                    && p.x <= t.spawn[1].x
                    && p.y >= t.spawn[0].y
                    && p.y <= t.spawn[1].y,
                "{p}"
            );
        } else {
            assert!(p.x >= t.extent().x - t.grid.tile_size, "{p}");
        }
        // independent check on a polar pattern of points within the radius
        for k in 0..48 {
            let a = k as f32 * std::f32::consts::TAU / 16.0;
            let q =
                Vec2::new(p.x, p.y) + Vec2::from_angle(a) * r * ((k / 16 + 1) as f32 / 3.0) * 0.999;
            let f = maps.floor.sample(q).unwrap();
            assert!(
                (f - p.z).abs() <= config.sites.flatness as f32 + 1e-4,
                "{p}: floor {f} at {q}"
            );
            assert!(clearance.sample(q).unwrap() >= config.sites.standing_clearance as f32);
        }
    }
}

#[test]
fn formats_follow_names_and_extensions() {
    assert_eq!(
        Format::parse_list("stl, obj,stl").unwrap(),
        vec![Format::Obj, Format::Stl]
    );
    assert_eq!(Format::parse_list("all").unwrap(), Format::ALL.to_vec());
    let e = Format::parse_list("obj,fbx").unwrap_err().to_string();
    assert!(
        e.contains("`fbx`") && e.contains("heightmap") && e.contains("mjcf"),
        "{e}"
    );
    for (name, a) in [
        ("a.obj", Artifact::Obj),
        ("a.STL", Artifact::Stl),
        ("a.ply", Artifact::Ply),
        ("a.glb", Artifact::Glb),
        ("a.usda", Artifact::Usda),
        ("a.xml", Artifact::Mjcf),
        ("a.mjcf", Artifact::Mjcf),
        ("a.urdf", Artifact::Urdf),
        ("a.npy", Artifact::HeightmapNpy),
        ("a_clearance.npy", Artifact::ClearanceNpy),
        ("a.voxels.npy", Artifact::VoxelsNpy),
        ("a.png", Artifact::HeightmapPng),
        ("a_preview.png", Artifact::Preview),
        ("a.json", Artifact::Meta),
    ] {
        assert_eq!(Artifact::from_path(Path::new(name)).unwrap(), a, "{name}");
    }
    let e = Artifact::from_path(Path::new("out/t.fbx"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("out/t.fbx") && e.contains(".usda"), "{e}");
}

#[test]
fn single_files_and_failures_leave_no_partial_output() {
    let (t, config) = terrain((4, 4), 2);
    let dir = tempfile::tempdir().unwrap();
    let ex = Exporter::new(&t, &config, ExportOptions::default()).unwrap();
    let files = save(&ex, &dir.path().join("x_voxels.npy")).unwrap();
    assert_eq!(files[0].artifact, Artifact::VoxelsNpy);
    let files = save(&ex, &dir.path().join("robot.urdf")).unwrap();
    let names: Vec<&str> = files.iter().map(|f| f.path.as_str()).collect();
    assert_eq!(names, ["robot.obj", "robot.urdf"]);
    // an unwritable folder: an error naming it, and nothing written
    let missing = dir.path().join("no/such/folder");
    let e = ex
        .write(&[Artifact::Obj, Artifact::Meta], &missing, "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such/folder"), "{e}");
    let before: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(before.len(), 3);
    // a bad resolution fails before anything is written
    let bad = Exporter::new(
        &t,
        &config,
        ExportOptions {
            resolution: 0.0,
            ..Default::default()
        },
    );
    assert!(bad.unwrap_err().to_string().contains("resolution"));
    let tiny = Exporter::new(
        &t,
        &config,
        ExportOptions {
            voxel_size: 0.001,
            ..Default::default()
        },
    )
    .unwrap();
    let e = tiny
        .write(&[Artifact::Obj, Artifact::VoxelsNpy], dir.path(), "big")
        .unwrap_err()
        .to_string();
    assert!(e.contains("voxel_size"), "{e}");
    assert!(
        !dir.path().join("big.obj").exists(),
        "one failed artifact must cancel the others"
    );
    let after: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(after.len(), 3, "{after:?}");
}

#[test]
fn spawn_and_goal_discs_are_flat_and_free_on_a_1_cm_grid() {
    use terraingen::config::OverhangConfig;
    use terraingen::maps::SolidIndex;
    use terraingen::sites::{find_sites, SiteConfig};
    let dense = |density: f64, clearance: (f64, f64)| {
        Some(OverhangConfig {
            density,
            clearance,
            tries: 60,
            ..OverhangConfig::default()
        })
    };
    let cases = [
        (
            10,
            (7, 5),
            2.0,
            SiteConfig::default(),
            dense(2.0, (0.3, 1.0)),
        ),
        (
            41,
            (10, 10),
            2.0,
            SiteConfig::default(),
            dense(30.0, (0.3, 0.6)),
        ),
        (
            46,
            (10, 10),
            2.0,
            SiteConfig::default(),
            dense(30.0, (0.3, 0.6)),
        ),
        (
            33,
            (8, 8),
            2.5,
            SiteConfig {
                radius: 0.3,
                flatness: 0.0,
                standing_clearance: 1.2,
                count: 20,
            },
            dense(15.0, (0.3, 1.0)),
        ),
        (
            9,
            (6, 6),
            3.0,
            SiteConfig::default(),
            dense(2.0, (0.3, 1.0)),
        ),
    ];
    let mut checked = 0;
    for (seed, grid, tile_size, sites, overhangs) in cases {
        let config = Config {
            grid,
            tile_size,
            sites,
            overhangs,
            ..Config::default()
        };
        let t = generate(&TileLibrary::default(), &config, seed).unwrap();
        let found = find_sites(&t, &sites).unwrap();
        assert_eq!(found, find_sites(&t, &sites).unwrap(), "deterministic");
        let index = SolidIndex::new(&t);
        let r = sites.radius as f32;
        let ext = t.extent();
        for (p, spawn) in found
            .spawns
            .iter()
            .map(|p| (p, true))
            .chain(found.goals.iter().map(|p| (p, false)))
        {
            let c = Vec2::new(p.x, p.y);
            let (lo, hi) = if spawn {
                (t.spawn[0], t.spawn[1])
            } else {
                // the east column, or as far east as there is a place to stand
                (Vec2::new(ext.x * 0.5 - r, 0.0), ext)
            };
            let area_fits = hi.x - lo.x >= 2.0 * r && hi.y - lo.y >= 2.0 * r;
            if area_fits {
                assert!(
                    c.x - r >= lo.x - 1e-4
                        && c.x + r <= hi.x + 1e-4
                        && c.y - r >= lo.y - 1e-4
                        && c.y + r <= hi.y + 1e-4,
                    "seed {seed}: disc at {c} leaves its area"
                );
            }
            assert!((index.floor(c).unwrap() - p.z).abs() < 1e-6);
            let (mut fmin, mut fmax) = (f32::INFINITY, f32::NEG_INFINITY);
            let n = (r / 0.01) as i32;
            for j in -n..=n {
                for i in -n..=n {
                    let q = c + Vec2::new(i as f32, j as f32) * 0.01;
                    if q.distance(c) > r {
                        continue;
                    }
                    let f = index.floor(q).unwrap();
                    fmin = fmin.min(f);
                    fmax = fmax.max(f);
                    let free = index.ceiling(q, f) - f;
                    assert!(
                        free >= sites.standing_clearance as f32 - 1e-4,
                        "seed {seed}: {c}: only {free} m free at {q}"
                    );
                    checked += 1;
                }
            }
            assert!(
                fmax - fmin <= sites.flatness as f32 + 1e-4,
                "seed {seed}: {c}: ground varies {fmin}..{fmax}"
            );
        }
        if seed == 10 || seed == 9 {
            assert!(
                !found.spawns.is_empty() && !found.goals.is_empty(),
                "seed {seed}: {found:?}"
            );
        }
    }
    assert!(checked > 100_000, "{checked}");
}

/// The files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn non_finite_geometry_is_refused_by_every_writer_naming_the_file_and_the_object() {
    let config = Config {
        grid: (3, 3),
        ground_bottom: -1e300,
        ..Config::default()
    };
    let t = match generate(&TileLibrary::default(), &config, 1) {
        // a config bound on ground_bottom refuses it even earlier, which is as good
        Err(e) => {
            assert!(e.to_string().contains("ground_bottom"), "{e}");
            return;
        }
        Ok(t) => t,
    };
    let dir = tempfile::tempdir().unwrap();
    let ex = Exporter::new(&t, &config, ExportOptions::default()).unwrap();
    for (file, object) in [
        ("t.obj", "mesh: vertex"),
        ("t.stl", "mesh: vertex"),
        ("t.ply", "mesh: vertex"),
        ("t.glb", "mesh: vertex"),
        ("t.usda", "mesh: vertex"),
        ("t.urdf", "mesh: vertex"),
        ("t.xml", "solid "),
    ] {
        let e = save(&ex, &dir.path().join(file)).unwrap_err().to_string();
        let stem_file = if file == "t.urdf" { "t.obj" } else { file };
        assert!(
            e.contains(stem_file) && e.contains(object) && e.contains("-inf"),
            "{file}: {e}"
        );
        assert!(
            listing(dir.path()).is_empty(),
            "{file}: {:?}",
            listing(dir.path())
        );
    }
}

#[cfg(unix)]
#[test]
fn special_files_as_outputs_are_refused_never_opened_or_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let (t, config) = terrain((2, 2), 3);
    let ex = Exporter::new(&t, &config, ExportOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.obj");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    // opening a FIFO for writing would block forever without a reader: a refusal must come
    // without opening it (a hang here fails the test by the harness's timeout)
    let refused = |e: terraingen::Error, target: &Path| {
        let e = e.report();
        assert!(
            e.contains(&target.display().to_string())
                && e.contains("not a regular file")
                && e.contains("regular file or a new name"),
            "{e}"
        );
    };
    refused(save(&ex, &fifo).unwrap_err(), &fifo);
    let null = Path::new("/dev/null");
    refused(
        terraingen::export::write_atomic(null, |w| std::io::Write::write_all(w, b"x")).unwrap_err(),
        null,
    );
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    assert_eq!(listing(dir.path()), ["pipe.obj"], "no temporaries left");
    let e = terraingen::export::write_atomic(&fifo, |w| std::io::Write::write_all(w, b"x"))
        .unwrap_err();
    assert!(e.report().contains("FIFO"), "{}", e.report());
}
