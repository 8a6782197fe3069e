//! Terrain solids, overhangs and meshes: closed, clean, non-overlapping, where the config says.

use std::collections::HashMap;

use glam::{Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::shape::Cuboid;
use terraingen::config::{KindWeights, OverhangConfig, Passability};
use terraingen::export::obj::{write_obj, ObjOptions};
use terraingen::mesh::solid_mesh;
use terraingen::overhangs::crossable;
use terraingen::{generate, Config, Shape, Tag, Terrain, TileLibrary};

fn library() -> &'static TileLibrary {
    static LIB: std::sync::OnceLock<TileLibrary> = std::sync::OnceLock::new();
    LIB.get_or_init(TileLibrary::default)
}

fn terrain(seed: u64) -> Terrain {
    generate(library(), &Config::default(), seed).unwrap()
}

#[test]
fn every_solid_is_closed_oriented_and_clean() {
    for seed in [1, 2, 3] {
        let t = terrain(seed);
        assert!(
            t.overhangs().len() > 10,
            "a 40 m x 40 m terrain gets overhangs"
        );
        for s in t.solids() {
            let m = solid_mesh(s);
            let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
            for tri in &m.triangles {
                for k in 0..3 {
                    *edges.entry((tri[k], tri[(k + 1) % 3])).or_default() += 1;
                }
            }
            for (&(a, b), &n) in &edges {
                assert_eq!(n, 1, "edge used twice in one direction: {s:?}");
                assert_eq!(edges.get(&(b, a)), Some(&1), "open edge in {s:?}");
            }
            assert!(m.vertices.iter().all(|v| v.is_finite()));
            for k in 0..m.triangles.len() {
                assert!(m.triangle_area(k) > 1e-6, "degenerate triangle in {s:?}");
            }
            let v = m.signed_volume();
            assert!(v > 0.0, "inward-facing solid");
            assert!((v - s.shape.volume()).abs() <= 1e-3 * v.max(1.0));
        }
    }
}

/// xy footprint polygon of a ground solid.
fn footprint(s: &Shape) -> Vec<Vec2> {
    match s {
        Shape::Prism { footprint, .. } => footprint.clone(),
        other => {
            let b = other.aabb();
            terraingen::geometry::rect(b.min.truncate(), b.max.truncate()).to_vec()
        }
    }
}

#[test]
fn solids_do_not_overlap() {
    let t = terrain(4);
    // ground: footprints tile the plane without overlap (every ground solid spans the full
    // height from the common bottom up, so disjoint footprints mean disjoint solids)
    let ground: Vec<Vec<Vec2>> = t
        .solids_tagged(Tag::Ground)
        .map(|s| footprint(&s.shape))
        .collect();
    let area: f32 = ground.iter().map(|p| terraingen::geometry::area(p)).sum();
    let ext = t.extent();
    assert!(
        (area - ext.x * ext.y).abs() < 1e-2,
        "footprints cover the grid once: {area}"
    );
    let bounds: Vec<(Vec2, Vec2)> = ground.iter().map(terraingen::geometry::bounds).collect();
    for (i, a) in ground.iter().enumerate() {
        for (j, b) in ground.iter().enumerate().skip(i + 1) {
            let ((alo, ahi), (blo, bhi)) = (bounds[i], bounds[j]);
            if alo.x >= bhi.x || blo.x >= ahi.x || alo.y >= bhi.y || blo.y >= ahi.y {
                continue;
            }
            let c = terraingen::geometry::clip_convex(a, b);
            assert!(
                terraingen::geometry::area(&c) < 1e-6,
                "ground footprints overlap: {a:?} {b:?} {c:?}"
            );
        }
    }
    // overhangs: pairwise disjoint and clear of the ground
    check_overhangs(&t, OverhangConfig::default().clearance);
}

#[test]
fn tile_seams_are_bit_identical_for_any_tile_size() {
    for size in [0.7, 1.7, 2.0] {
        let config = Config {
            grid: (7, 5),
            tile_size: size,
            overhangs: None,
            ..Config::default()
        };
        let t = generate(library(), &config, 2).unwrap();
        // every footprint x or y within 1e-3 of a tile boundary must be exactly that boundary
        let mut near: HashMap<(usize, i64), std::collections::BTreeSet<u32>> = HashMap::new();
        for s in t.solids_tagged(Tag::Ground) {
            for p in footprint(&s.shape) {
                for (axis, x) in [(0, p.x), (1, p.y)] {
                    let k = (x as f64 / size).round();
                    if (x as f64 - k * size).abs() < 1e-3 {
                        near.entry((axis, k as i64))
                            .or_default()
                            .insert(x.to_bits());
                    }
                }
            }
        }
        for ((axis, k), values) in near {
            assert_eq!(
                values.len(),
                1,
                "tile size {size}: boundary {k} on axis {axis} has {values:?}"
            );
        }
    }
}

/// The lowest point of an overhang box above (x, y), if the vertical line hits it.
fn box_bottom_at(center: Vec3, half: Vec3, rot: glam::Quat, x: f32, y: f32) -> Option<f32> {
    let ray = parry3d::query::Ray::new(Vec3::new(x, y, -100.0), Vec3::Z);
    use parry3d::query::RayCast;
    let toi = Cuboid::new(half).cast_ray(&Pose::from_parts(center, rot), &ray, 1000.0, true)?;
    Some(-100.0 + toi)
}

/// Checks every overhang of `t` against the ground, the bounds, the spawn tile, each other and
/// the configured clearance range, sampling the ground independently of the placement code.
fn check_overhangs(t: &Terrain, clearance: (f64, f64)) {
    let lib = library();
    let ext = t.extent();
    let [s0, s1] = t.spawn;
    for o in t.overhangs() {
        assert!(
            o.clearance >= clearance.0 as f32 - 1e-6 && o.clearance <= clearance.1 as f32 + 1e-6,
            "clearance {} out of range {clearance:?}",
            o.clearance
        );
        let corners = Shape::cuboid_corners(o.center, o.size * 0.5, o.rotation);
        let lowest = corners.iter().map(|c| c.z).fold(f32::INFINITY, f32::min);
        for c in &corners {
            assert!(c.x >= -1e-4 && c.y >= -1e-4 && c.x <= ext.x + 1e-4 && c.y <= ext.y + 1e-4);
        }
        // Sample the ground under the box every 2 cm (its top and bottom faces, projected down,
        // cover its footprint): nowhere may it come closer than its clearance. Then sample a
        // footprint grown by 2 cm: the clearance is measured from the highest ground under the
        // whole footprint, which may be a sliver at its edge, so the grown footprint's highest
        // ground bounds it from the other side.
        let half = o.size * 0.5;
        let (nx, ny) = (
            (o.size.x / 0.02) as usize + 1,
            (o.size.y / 0.02) as usize + 1,
        );
        let (mut inner_max, mut outer_max) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        for (grow, scale) in [(0.0, 0.9999), (0.02, 1.0)] {
            for face in [-1.0, 1.0] {
                for j in 0..=ny {
                    for i in 0..=nx {
                        let local = Vec3::new(
                            (i as f32 / nx as f32 * 2.0 - 1.0) * (half.x * scale + grow),
                            (j as f32 / ny as f32 * 2.0 - 1.0) * (half.y * scale + grow),
                            face * half.z,
                        );
                        let p = (o.center + o.rotation * local).truncate();
                        let Some(g) = t.ground_height(lib, p.x, p.y) else {
                            continue;
                        };
                        if grow > 0.0 {
                            outer_max = outer_max.max(g);
                            continue;
                        }
                        let over_spawn = p.x > s0.x + 1e-3
                            && p.x < s1.x - 1e-3
                            && p.y > s0.y + 1e-3
                            && p.y < s1.y - 1e-3;
                        assert!(!over_spawn, "overhang over the spawn tile: {o:?}");
                        inner_max = inner_max.max(g);
                        if let Some(bottom) = box_bottom_at(o.center, half, o.rotation, p.x, p.y) {
                            assert!(
                                bottom - g >= o.clearance - 1e-3,
                                "overhang too close to the ground"
                            );
                        }
                    }
                }
            }
        }
        // (2 cm samples miss the exact maximum of a sloped surface by up to a centimetre)
        let outer_max = outer_max.max(inner_max);
        assert!(
            lowest - inner_max >= o.clearance - 1e-3 && lowest - outer_max <= o.clearance + 0.01,
            "clearance is not the drawn value: {o:?} lowest {lowest} ground {inner_max}..{outer_max}"
        );
    }
    // pairwise disjoint
    let boxes: Vec<(Pose, Cuboid)> = t
        .overhangs()
        .iter()
        .map(|o| {
            (
                Pose::from_parts(o.center, o.rotation),
                Cuboid::new(o.size * 0.5),
            )
        })
        .collect();
    for (i, (pa, ca)) in boxes.iter().enumerate() {
        for (pb, cb) in &boxes[i + 1..] {
            let hit = parry3d::query::intersection_test(pa, ca, pb, cb).unwrap();
            assert!(!hit.intersecting, "overhangs intersect");
        }
    }
}

#[test]
fn overhangs_hang_at_their_clearance_inside_the_bounds() {
    for seed in [5, 6] {
        let t = terrain(seed);
        assert!(!t.overhangs().is_empty());
        check_overhangs(&t, OverhangConfig::default().clearance);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 12, ..Default::default() })]

    #[test]
    fn overhang_invariants_hold_for_any_config(
        seed in 0u64..1000,
        lo in 0.2f64..0.8,
        span in 0.0f64..0.6,
        density in 0.0f64..8.0,
        tilt in 0.0f64..40.0,
        passable in proptest::bool::ANY,
    ) {
        let config = Config {
            grid: (8, 6),
            overhangs: Some(OverhangConfig {
                density,
                clearance: (lo, lo + span),
                max_tilt_deg: tilt,
                passability: passable.then(Passability::default),
                ..OverhangConfig::default()
            }),
            ..Config::default()
        };
        let t = generate(library(), &config, seed).unwrap();
        check_overhangs(&t, (lo, lo + span));
        for o in t.overhangs() {
            let worst = o.rpy.x.abs().max(o.rpy.y.abs()).to_degrees() as f64;
            proptest::prop_assert!(worst <= tilt + 1e-3);
        }
    }
}

#[test]
fn every_kind_of_overhang_appears() {
    let t = terrain(7);
    use terraingen::OverhangKind::*;
    for kind in [Ceiling, Beam, TiltedPlate, OpeningPair] {
        assert!(
            t.overhangs().iter().any(|o| o.kind == kind),
            "{kind:?} missing"
        );
    }
    for o in t.overhangs() {
        if o.kind == TiltedPlate {
            let tilt = o.rpy.x.abs().max(o.rpy.y.abs()).to_degrees();
            assert!(tilt > 4.9 && tilt <= 30.001, "tilt {tilt}");
        }
        if let Some(p) = o.partner() {
            assert_eq!(
                t.overhangs()[p].partner(),
                Some(t.overhangs().iter().position(|x| x == o).unwrap())
            );
        }
    }
}

/// An independent crossability check for flat ground at height 0: a robot centre may stand
/// on a 0.1 m cell when no overhang within its half-width comes lower than its clearance
/// (overhang bottoms found by vertical ray casts); it moves between 4-neighbours from the spawn
/// tile to the last tile column.
fn crossable_flat(t: &Terrain, robot: &Passability) -> bool {
    let res = 0.1f32;
    let ext = t.extent();
    let (nx, ny) = (
        (ext.x / res).round() as usize,
        (ext.y / res).round() as usize,
    );
    let mut low = vec![false; nx * ny];
    for j in 0..ny {
        for i in 0..nx {
            // sample the cell on a 3 x 3 pattern so thin beams are not missed
            for (di, dj) in [
                (0.1, 0.1),
                (0.5, 0.1),
                (0.9, 0.1),
                (0.1, 0.5),
                (0.5, 0.5),
                (0.9, 0.5),
                (0.1, 0.9),
                (0.5, 0.9),
                (0.9, 0.9),
            ] {
                let (x, y) = ((i as f32 + di) * res, (j as f32 + dj) * res);
                for o in t.overhangs() {
                    if let Some(b) = box_bottom_at(o.center, o.size * 0.5, o.rotation, x, y) {
                        low[j * nx + i] |= b < robot.clearance as f32;
                    }
                }
            }
        }
    }
    let r = ((robot.width as f32 * 0.5) / res).ceil() as isize;
    let fits = |i: usize, j: usize| {
        (-r..=r).all(|dj| {
            (-r..=r).all(|di| {
                let (a, b) = (i as isize + di, j as isize + dj);
                a < 0
                    || b < 0
                    || a >= nx as isize
                    || b >= ny as isize
                    || !low[b as usize * nx + a as usize]
            })
        })
    };
    let tile = (t.grid.tile_size / res).round() as usize;
    let [s0, s1] = t.spawn;
    let mut seen = vec![false; nx * ny];
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for j in (s0.y / res) as usize..(s1.y / res) as usize {
        for i in (s0.x / res) as usize..(s1.x / res) as usize {
            if fits(i, j) {
                seen[j * nx + i] = true;
                stack.push((i, j));
            }
        }
    }
    while let Some((i, j)) = stack.pop() {
        if i >= nx - tile {
            return true;
        }
        let next = [
            (i + 1, j),
            (i.wrapping_sub(1), j),
            (i, j + 1),
            (i, j.wrapping_sub(1)),
        ];
        for (a, b) in next {
            if a < nx && b < ny && !seen[b * nx + a] && fits(a, b) {
                seen[b * nx + a] = true;
                stack.push((a, b));
            }
        }
    }
    false
}

#[test]
fn dense_low_overhangs_keep_the_terrain_crossable() {
    let flat = TileLibrary::from_sources(&[(
        "flat.ron".into(),
        r#"Family(name: "flat", params: {"h": [0.0]}, label: "h{h}", ground: Raster(cells: 1, height: "h"))"#.into(),
    )])
    .unwrap();
    let robot = Passability {
        width: 1.0,
        ..Passability::default()
    };
    let low = |passability| OverhangConfig {
        density: 30.0,
        clearance: (0.3, 0.33),
        ceiling_size: (1.5, 3.0),
        tries: 200,
        kinds: KindWeights {
            ceiling: 1.0,
            beam: 1.0,
            tilted_plate: 0.0,
            opening_pair: 0.0,
        },
        passability,
        ..OverhangConfig::default()
    };
    let mut blocked_without = 0;
    for seed in 0..6 {
        let mut config = Config {
            grid: (8, 8),
            overhangs: Some(low(Some(robot))),
            ..Config::default()
        };
        let with = generate(&flat, &config, seed).unwrap();
        assert_eq!(with.stats.ground_passable, Some(true));
        assert!(with.overhangs().len() > 20);
        assert!(
            crossable_flat(&with, &robot),
            "seed {seed}: the guarantee failed"
        );
        assert!(crossable(&with, &robot).unwrap());
        config.overhangs = Some(low(None));
        let without = generate(&flat, &config, seed).unwrap();
        let blocked = !crossable_flat(&without, &robot);
        assert_eq!(
            blocked,
            !crossable(&without, &robot).unwrap(),
            "seed {seed}: the two checks disagree"
        );
        blocked_without += blocked as u32;
    }
    assert!(
        blocked_without > 0,
        "the test config is dense enough to block without the check"
    );
}

#[test]
fn same_seed_same_terrain_different_seed_different_terrain() {
    assert_eq!(terrain(11), terrain(11));
    assert_ne!(terrain(11).grid.tiles, terrain(12).grid.tiles);
}

/// One OBJ object as read back: name, vertices, faces (1-based).
type ObjObject = (String, Vec<[f32; 3]>, Vec<[u64; 3]>);

/// Parses our OBJ output back: per object, vertex and face counts and the coordinates.
fn parse_obj(text: &str) -> Vec<ObjObject> {
    let mut out: Vec<ObjObject> = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("o") => out.push((it.next().unwrap().to_string(), vec![], vec![])),
            Some("v") => {
                let v: Vec<f32> = it.map(|x| x.parse().unwrap()).collect();
                out.last_mut().unwrap().1.push([v[0], v[1], v[2]]);
            }
            Some("f") => {
                let f: Vec<u64> = it.map(|x| x.parse().unwrap()).collect();
                out.last_mut().unwrap().2.push([f[0], f[1], f[2]]);
            }
            _ => {}
        }
    }
    out
}

#[test]
fn obj_loads_back_with_the_same_counts() {
    let t = terrain(8);
    let mesh = t.to_mesh();
    let mut buf = Vec::new();
    write_obj(&mut buf, &mesh, ObjOptions::default(), &["test".into()]).unwrap();
    let objs = parse_obj(std::str::from_utf8(&buf).unwrap());
    assert_eq!(objs.len(), 2);
    let total_v: usize = objs.iter().map(|o| o.1.len()).sum();
    for ((name, m), (oname, verts, faces)) in mesh.objects().iter().zip(&objs) {
        assert_eq!(name, oname);
        assert_eq!(verts.len(), m.vertices.len());
        assert_eq!(faces.len(), m.triangles.len());
        for (a, b) in verts.iter().zip(&m.vertices) {
            assert_eq!(Vec3::from(*a), *b, "round-trip exact");
        }
        assert!(faces
            .iter()
            .flatten()
            .all(|&i| i >= 1 && i as usize <= total_v));
    }
    // a box solid has its 8 corners welded: 8 vertices, 12 triangles
    let boxes = t.overhangs().len();
    assert_eq!(mesh.overhangs.vertices.len(), 8 * boxes);
    assert_eq!(mesh.overhangs.triangles.len(), 12 * boxes);
    // Y-up maps (x, y, z) to (x, z, -y)
    let mut up = Vec::new();
    write_obj(&mut up, &mesh, ObjOptions { y_up: true }, &[]).unwrap();
    let yup = parse_obj(std::str::from_utf8(&up).unwrap());
    for (a, b) in yup[0].1.iter().zip(&mesh.ground.vertices) {
        assert_eq!(*a, [b.x, b.z, -b.y]);
    }
}

#[test]
fn a_clearance_grid_over_its_budget_is_refused_before_allocating() {
    // 50 x 50 tiles of 100 m at 0.1 m: 50,000 x 50,000 cells (it used to abort allocating 10 GB)
    let config = Config {
        grid: (50, 50),
        tile_size: 100.0,
        overhangs: Some(OverhangConfig {
            density: 0.0,
            ..OverhangConfig::default()
        }),
        ..Config::default()
    };
    let e = config.validate().unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, terraingen::Error::TooLarge { .. }), "{s}");
    assert!(
        s.contains("overhangs.passability.resolution = 0.1")
            && s.contains("2500000000 clearance cells")
            && s.contains("25000000"),
        "{s}"
    );
    // the issue's example, with the default overhangs: the clearance grid is named first
    let s = Config {
        grid: (50, 50),
        tile_size: 100.0,
        ..Config::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(
        s.contains("overhangs.passability.resolution = 0.1 needs 2500000000 clearance cells"),
        "{s}"
    );
    // crossable() checks its own robot the same way
    let t = generate(
        library(),
        &Config {
            grid: (4, 4),
            ..Config::default()
        },
        1,
    )
    .unwrap();
    let fine = Passability {
        resolution: 0.02,
        ..Passability::default()
    };
    assert!(crossable(&t, &fine).is_ok());
    let e = crossable(
        &t,
        &Passability {
            width: f64::INFINITY,
            ..fine
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("passability.width"), "{e}");
}

#[test]
fn too_many_overhangs_are_refused_before_placing() {
    let config = Config {
        grid: (100, 100),
        overhangs: Some(OverhangConfig {
            density: 1000.0,
            passability: None,
            ..OverhangConfig::default()
        }),
        ..Config::default()
    };
    let s = config.validate().unwrap_err().to_string();
    assert!(
        s.contains("overhangs.density = 1000")
            && s.contains("400000 overhangs")
            && s.contains("10000"),
        "{s}"
    );
}

#[test]
fn every_config_number_has_a_finite_bound() {
    // each of these used to pass validation and give inf or NaN geometry, or run without end
    let o = OverhangConfig::default;
    let cases: Vec<(Config, &str)> = vec![
        (
            Config {
                ground_bottom: -1e300,
                ..Config::default()
            },
            "ground_bottom",
        ),
        (
            Config {
                overhangs: Some(OverhangConfig {
                    clearance: (0.3, 1e300),
                    ..o()
                }),
                ..Config::default()
            },
            "overhangs.clearance",
        ),
        (
            Config {
                overhangs: Some(OverhangConfig {
                    ceiling_size: (1.0, 1e30),
                    ..o()
                }),
                ..Config::default()
            },
            "overhangs.ceiling_size",
        ),
        (
            Config {
                overhangs: Some(OverhangConfig { gap: 1e300, ..o() }),
                ..Config::default()
            },
            "overhangs.gap",
        ),
        (
            Config {
                overhangs: Some(OverhangConfig {
                    kinds: KindWeights {
                        beam: 1e300,
                        ..KindWeights::default()
                    },
                    ..o()
                }),
                ..Config::default()
            },
            "overhangs.kinds.beam",
        ),
        (
            Config {
                overhangs: Some(OverhangConfig {
                    passability: Some(Passability {
                        width: 1e300,
                        ..Passability::default()
                    }),
                    ..o()
                }),
                ..Config::default()
            },
            "overhangs.passability.width",
        ),
        (
            Config {
                tile_size: 1e-30,
                ..Config::default()
            },
            "tile_size",
        ),
        (
            Config {
                max_riser: Some(1e300),
                ..Config::default()
            },
            "max_riser",
        ),
        (
            Config {
                connectivity: terraingen::connectivity::ConnectivityConfig {
                    quantum: 1e300,
                    ..Default::default()
                },
                ..Config::default()
            },
            "connectivity.quantum",
        ),
        (
            Config {
                wfc: terraingen::wfc::SolveOptions {
                    budget_growth: 1e300,
                    ..Default::default()
                },
                ..Config::default()
            },
            "wfc.budget_growth",
        ),
        (
            Config {
                sites: terraingen::sites::SiteConfig {
                    flatness: 1e300,
                    ..Default::default()
                },
                ..Config::default()
            },
            "sites.flatness",
        ),
    ];
    for (config, field) in cases {
        let s = config.validate().unwrap_err().to_string();
        assert!(s.contains(&format!("{field} = ")), "{field}: {s}");
        assert!(s.len() < 300, "huge values are shown in exponent form: {s}");
    }
    // and the RON the issue quoted
    let e = Config::from_ron("(ground_bottom: -1e300)", "c.ron").unwrap_err();
    assert!(e.to_string().contains("-1000 to 1000"), "{e}");
}

#[test]
fn a_solver_state_over_its_budget_is_refused_before_allocating() {
    // 2000 flat tiles at distinct heights: 2000 edge labels, so 17 kB of state per cell
    let heights: Vec<String> = (0..2000).map(|k| format!("{}", k as f64 * 0.01)).collect();
    let family = format!(
        r#"Family(name: "flat", params: {{"h": [{}]}}, ground: Raster(cells: 1, height: "h"))"#,
        heights.join(", ")
    );
    let lib = TileLibrary::from_sources(&[("flat.ron".into(), family)]).unwrap();
    let config = Config {
        grid: (400, 400),
        overhangs: None,
        spawn: None,
        ..Config::default()
    };
    let e = generate(&lib, &config, 1).unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(
            e,
            terraingen::Error::Wfc(terraingen::wfc::WfcError::TooLarge { .. })
        ),
        "{s}"
    );
    assert!(
        s.contains("grid = 400x400 with 2000 tiles and 2000 edge labels")
            && s.contains("5534608000")
            && s.contains("4294967296"),
        "{s}"
    );
}

#[test]
fn a_big_overhang_on_tiny_tiles_keeps_the_index_small() {
    // 0.01 m tiles under a 100 m slab: one-tile buckets would need 10^8 entries for the slab
    let mut t = generate(
        library(),
        &Config {
            grid: (4, 4),
            overhangs: None,
            spawn: None,
            ..Config::default()
        },
        2,
    )
    .unwrap();
    t.grid.width = 10_000;
    t.grid.height = 10_000;
    t.grid.tile_size = 0.01;
    t.add_overhang(terraingen::Overhang::new(
        terraingen::OverhangKind::Ceiling,
        Vec3::new(50.0, 50.0, 5.125),
        Vec3::new(100.0, 100.0, 0.25),
        glam::Quat::IDENTITY,
        Vec3::ZERO,
        5.0,
    ));
    let index = terraingen::maps::SolidIndex::new(&t);
    let mut hits = 0;
    index.column(Vec2::new(50.0, 50.0), |tag, lo, _| {
        assert_eq!((tag, lo), (Tag::Overhang, 5.0));
        hits += 1;
    });
    assert_eq!(hits, 1);
}

#[test]
fn site_search_over_its_budget_is_refused() {
    let mut t = generate(
        library(),
        &Config {
            grid: (2, 2),
            overhangs: None,
            ..Config::default()
        },
        2,
    )
    .unwrap();
    t.grid.tile_size = 1000.0;
    let e =
        terraingen::sites::find_sites(&t, &terraingen::sites::SiteConfig::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("2000 x 2000 m") && s.contains("64016001") && s.contains("25000000"),
        "{s}"
    );
}

/// Far from the origin (an 80 × 40-tile terrain reaches 160 m), `f32` areas of small clipped
/// polygons carry errors of about 1e-3 m² (the shoelace sums products of large coordinates), so
/// the placement's sliver tests are coarse there; the boxes must still keep their clearance
/// above the ground everywhere under them.
#[test]
fn overhangs_clear_the_ground_far_from_the_origin() {
    for seed in [1, 4] {
        let config = Config {
            grid: (80, 40),
            ..Config::default()
        };
        let t = generate(library(), &config, seed).unwrap();
        assert!(t.overhangs().len() > 200);
        check_overhangs(&t, OverhangConfig::default().clearance);
    }
}
