//! Tests of the observations against independent computations (rapier point queries, analytic
//! geometry) on hand-built terrains.

use std::f32::consts::FRAC_PI_2;

use glam::{Quat, Vec2, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::QueryFilter;

use super::*;
use crate::eval::robot::Command;
use crate::{Shape, Solid, Tag, Terrain, TileGrid};

const GROUND_TOP: f32 = 0.0137;

/// A terrain of 4 × 4 tiles of 2 m holding exactly `solids`.
fn terrain(solids: Vec<Solid>) -> Terrain {
    let grid = TileGrid {
        width: 4,
        height: 4,
        tile_size: 2.0,
        tiles: vec![0; 16],
        names: vec![String::new(); 16],
    };
    Terrain::new(0, grid, solids, [Vec2::ZERO, Vec2::splat(8.0)], -0.5)
}

fn ground_box(min: Vec3, max: Vec3) -> Solid {
    Solid::ground(Shape::AxisBox { min, max })
}

fn slab() -> Solid {
    ground_box(Vec3::new(0.0, 0.0, -0.5), Vec3::new(8.0, 8.0, GROUND_TOP))
}

fn overhang(center: Vec3, half_extents: Vec3, rotation: Quat) -> Solid {
    Solid {
        tag: Tag::Overhang,
        shape: Shape::Cuboid {
            center,
            half_extents,
            rotation,
        },
    }
}

/// Ground slab, a raised block, a thin wall and a tilted, rotated overhang slab.
fn handmade() -> Terrain {
    terrain(vec![
        slab(),
        ground_box(
            Vec3::new(3.31, 2.53, GROUND_TOP),
            Vec3::new(4.07, 3.77, 0.2531),
        ),
        ground_box(
            Vec3::new(5.213, 3.013, GROUND_TOP),
            Vec3::new(5.347, 5.511, 1.2043),
        ),
        overhang(
            Vec3::new(3.9, 4.6, 0.83),
            Vec3::new(0.9, 0.35, 0.06),
            Quat::from_rotation_z(0.5) * Quat::from_rotation_x(0.15),
        ),
    ])
}

fn state(position: Vec3, yaw: f32) -> RobotState {
    RobotState {
        position,
        yaw,
        roll: 0.0,
        pitch: 0.0,
        velocity: Vec3::ZERO,
        angular_velocity: Vec3::ZERO,
        body_height: 0.52,
        ground: GROUND_TOP,
        planar_velocity: Vec2::ZERO,
        yaw_rate: 0.0,
        height_setpoint: 0.52,
        command: Command::default(),
        time: 0.0,
    }
}

// grid cells then start at z = 0.5 − 1.0 and no solid face lies on a cell boundary
const HERE: Vec3 = Vec3::new(4.03, 4.07, 0.5);

fn exact(world: &World, s: &RobotState, cfg: &VoxelConfig) -> OccupancyGrid {
    let mut g = OccupancyGrid::default();
    voxels::sample(world.index(), s, cfg, Vec3::ZERO, &mut g);
    g
}

fn cells(dims: [usize; 3]) -> impl Iterator<Item = (usize, usize, usize)> {
    let [nx, ny, nz] = dims;
    (0..nx).flat_map(move |x| (0..ny).flat_map(move |y| (0..nz).map(move |z| (x, y, z))))
}

/// Every cell agrees with rapier point queries sampled every millimetre along its column:
/// a solid sample strictly inside the cell's z range (2 mm margin) makes it occupied, and an
/// occupied cell has a solid sample within 2 mm of its z range.
#[test]
fn exact_grid_matches_rapier_point_queries() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let q = world.queries(QueryFilter::new());
    for yaw in [0.3, -2.2] {
        let s = state(HERE, yaw);
        let g = exact(&world, &s, &cfg);
        let [nx, ny, nz] = cfg.dims;
        let (size, margin, dz) = (cfg.size, 0.002, 0.001);
        let z_start = s.position.z + cfg.origin.z - margin;
        let samples = ((nz as f32 * size + 2.0 * margin) / dz) as usize + 1;
        let (mut occupied, mut checked) = (0, 0);
        for ix in 0..nx {
            for iy in 0..ny {
                let c = s.from_yaw_frame(cfg.cell_center(ix, iy, 0));
                let solid: Vec<bool> = (0..samples)
                    .map(|k| {
                        let p = Vec3::new(c.x, c.y, z_start + k as f32 * dz);
                        q.intersect_point(p).next().is_some()
                    })
                    .collect();
                for iz in 0..nz {
                    let z0 = s.position.z + cfg.origin.z + iz as f32 * size;
                    let z1 = z0 + size;
                    let any = |a: f32, b: f32| {
                        solid.iter().enumerate().any(|(k, &on)| {
                            let z = z_start + k as f32 * dz;
                            on && z >= a && z <= b
                        })
                    };
                    let inner = any(z0 + margin, z1 - margin);
                    let outer = any(z0 - margin, z1 + margin);
                    let got = g.get(ix, iy, iz);
                    assert!(!inner || got, "cell {ix} {iy} {iz} should be occupied");
                    assert!(!got || outer, "cell {ix} {iy} {iz} should be free");
                    occupied += usize::from(got);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 32 * 32 * 32);
        // the ground fills about 6 layers; the block, wall and overhang add more
        assert!(occupied > 6 * 1024 + 300, "{occupied} occupied");
    }
}

/// The overhang appears as occupied cells above free cells in the same column.
#[test]
fn overhang_leaves_free_cells_below() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let g = exact(&world, &state(HERE, 0.3), &cfg);
    let [nx, ny, nz] = cfg.dims;
    let mut columns = 0;
    for ix in 0..nx {
        for iy in 0..ny {
            let col: Vec<bool> = (0..nz).map(|iz| g.get(ix, iy, iz)).collect();
            let top = col.iter().rposition(|&o| o);
            let gap = col.windows(2).any(|w| !w[0] && w[1]);
            columns += usize::from(gap && top.is_some());
        }
    }
    assert!(columns > 50, "{columns} columns with an overhang");
}

/// Turning the robot by 90° turns the grid: cell (ix, iy) of the turned grid is at yaw-frame
/// (x, y), which the first grid sees at (−y, x), i.e. cell (27 − iy, ix + 4) for the default
/// origin (x from −0.96, y from −1.28, 0.08 m cells).
#[test]
fn turning_the_robot_turns_the_grid() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let a = exact(&world, &state(HERE, 0.3), &cfg);
    let b = exact(&world, &state(HERE, 0.3 + FRAC_PI_2), &cfg);
    let (mut compared, mut occupied) = (0, 0);
    for (ix, iy, iz) in cells(cfg.dims) {
        let (jx, jy) = (27_i32 - iy as i32, ix + 4);
        if jx < 0 || jy >= 32 {
            continue;
        }
        let on = b.get(ix, iy, iz);
        assert_eq!(on, a.get(jx as usize, jy, iz), "cell {ix} {iy} {iz}");
        compared += 1;
        occupied += usize::from(on);
    }
    assert_eq!(compared, 28 * 28 * 32);
    assert!(occupied > 6 * 28 * 28 + 100);
}

/// Moving the robot by one cell forward (along its heading) or up shifts the grid by one cell.
#[test]
fn moving_the_robot_by_a_cell_shifts_the_grid() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let yaw = 0.3;
    let a = exact(&world, &state(HERE, yaw), &cfg);
    let forward = Quat::from_rotation_z(yaw) * Vec3::X * cfg.size;
    let b = exact(&world, &state(HERE + forward, yaw), &cfg);
    let c = exact(&world, &state(HERE + Vec3::Z * cfg.size, yaw), &cfg);
    for (ix, iy, iz) in cells(cfg.dims) {
        if ix < 31 {
            assert_eq!(b.get(ix, iy, iz), a.get(ix + 1, iy, iz), "x {ix} {iy} {iz}");
        }
        if iz < 31 {
            assert_eq!(c.get(ix, iy, iz), a.get(ix, iy, iz + 1), "z {ix} {iy} {iz}");
        }
    }
}

/// A terrain with a 1.47 m wall across the robot's path, 0.78 m ahead of the trunk centre
/// (x = 4.813 … 4.957).
fn walled() -> Terrain {
    terrain(vec![
        slab(),
        ground_box(
            Vec3::new(4.813, 1.0, GROUND_TOP),
            Vec3::new(4.957, 7.0, 1.47),
        ),
    ])
}

fn observer(noise: NoiseConfig, seed: u64) -> Observer {
    let cfg = ObservationConfig {
        noise,
        ..ObservationConfig::default()
    };
    Observer::new(&cfg, &RobotConfig::default(), seed)
}

const VOXELS: Needs = Needs {
    voxels: true,
    height_scan: false,
    rays: false,
};

fn grid_of(obs: &mut Observer, world: &World, s: &RobotState) -> Vec<f32> {
    obs.observe(world, s, Vec3::ZERO, 1.0, 1.0, VOXELS)
        .voxels
        .clone()
}

/// No noise, or an all-zero config, gives exactly the exact grid.
#[test]
fn zero_noise_is_exact() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let s = state(HERE, 0.3);
    let mut want = Vec::new();
    exact(&world, &s, &VoxelConfig::default()).write_f32(&mut want);
    let zero = NoiseConfig {
        sensor: Some(Vec3::ONE),
        ..NoiseConfig::none()
    };
    for noise in [NoiseConfig::none(), zero] {
        let mut o = observer(noise, 7);
        assert_eq!(o.episode_offset(), Vec3::ZERO);
        assert_eq!(grid_of(&mut o, &world, &s), want);
        assert_eq!(grid_of(&mut o, &world, &s), want);
    }
}

#[test]
fn flip_and_dropout_rates_match_their_probabilities() {
    let dims = [32, 32, 32];
    let n = 32 * 32 * 32;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // flips on an empty grid: 20 grids, p = 0.01 → mean 327.68, σ of the mean ≈ 4.0
    let mut flipped = 0;
    for _ in 0..20 {
        let mut g = OccupancyGrid::new(dims);
        noise::flip(&mut g, 0.01, &mut rng);
        flipped += g.count();
    }
    let mean = flipped as f64 / 20.0;
    assert!((mean - 327.68).abs() < 20.0, "flip mean {mean}");
    // dropout on a half-full grid (lower 16 layers): only occupied cells change, rate 0.1
    let mut dropped = 0;
    for _ in 0..20 {
        let mut g = OccupancyGrid::new(dims);
        for (x, y, z) in cells(dims).filter(|c| c.2 < 16) {
            g.set(x, y, z, true);
        }
        noise::dropout(&mut g, 0.1, &mut rng);
        assert!(cells(dims).all(|(x, y, z)| z < 16 || !g.get(x, y, z)));
        dropped += n / 2 - g.count();
    }
    let mean = dropped as f64 / 20.0;
    // expected 1638.4, σ of the mean ≈ 8.6
    assert!((mean - 1638.4).abs() < 45.0, "dropout mean {mean}");
    // probability 1 flips everything; 0 nothing
    let mut g = OccupancyGrid::new(dims);
    noise::flip(&mut g, 1.0, &mut rng);
    assert_eq!(g.count(), n);
    noise::dropout(&mut g, 0.0, &mut rng);
    noise::flip(&mut g, 0.0, &mut rng);
    assert_eq!(g.count(), n);
    noise::dropout(&mut g, 1.0, &mut rng);
    assert_eq!(g.count(), 0);
}

/// Occlusion keeps the wall's front face and the ground before it, and hides the ground
/// behind the wall and the wall's back face.
#[test]
fn occlusion_hides_what_is_behind_a_wall() {
    let t = walled();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let s = state(HERE, 0.0);
    let g = exact(&world, &s, &cfg);
    let only_occlusion = NoiseConfig {
        occlusion: true,
        ..NoiseConfig::none()
    };
    let half = RobotConfig::default().half_extents();
    let sensor = (only_occlusion.sensor_point(half) - cfg.origin) / cfg.size;
    let mut seen = OccupancyGrid::default();
    noise::occlude(&g, sensor, Visibility::Faces, &mut seen);
    // columns whose centre is in the wall: x = −0.96 + (ix + ½)·0.08 ∈ [0.783, 0.927]
    let (wall_front, wall_back) = (22, 23);
    let ground_iz = ((GROUND_TOP - s.position.z - cfg.origin.z) / cfg.size) as usize;
    assert_eq!(ground_iz, 6);
    for iy in 4..28 {
        // the ground's top cell before the wall, and the wall's face from the ground to the top
        for ix in 14..wall_front {
            assert!(seen.get(ix, iy, ground_iz), "ground {ix} {iy}");
        }
        for iz in ground_iz + 1..25 {
            assert!(g.get(wall_front, iy, iz));
            assert!(seen.get(wall_front, iy, iz), "wall {iy} {iz}");
            assert!(!seen.get(wall_back, iy, iz), "wall back {iy} {iz}");
        }
        for ix in wall_back + 1..32 {
            assert!(g.get(ix, iy, ground_iz));
            assert!(!seen.get(ix, iy, ground_iz), "behind {ix} {iy}");
        }
        // buried cells are hidden
        assert!(!seen.get(20, iy, ground_iz - 2));
    }
    // the Observer applies the same rule
    let mut o = observer(only_occlusion, 1);
    let mut want = Vec::new();
    seen.write_f32(&mut want);
    assert_eq!(grid_of(&mut o, &world, &s), want);
}

/// Whether the segment from `from` to `to` (grid units) passes through an occupied cell other
/// than `skip`, by 10 000 evenly spaced samples (the end point excluded).
fn marched_blocked(g: &OccupancyGrid, from: Vec3, to: Vec3, skip: [glam::IVec3; 2]) -> bool {
    (1..10_000).any(|k| {
        let c = (from + (to - from) * (k as f32 / 10_000.0))
            .floor()
            .as_ivec3();
        !skip.contains(&c)
            && c.min_element() >= 0
            && g.get(c.x as usize, c.y as usize, c.z as usize)
    })
}

/// Both occlusion rules, with their DDA walks and the no-exposed-face shortcut, agree with a
/// fine point march along the same segments, but for segments passing within a hair of a cell
/// edge or corner; and the face rule sees far more of the floor than the centre rule.
#[test]
fn occlusion_agrees_with_a_fine_march() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let g = exact(&world, &state(HERE, 0.3), &VoxelConfig::default());
    let sensor = Vec3::new(17.23, 16.11, 14.37);
    let sc = sensor.floor().as_ivec3();
    let mut counts = Vec::new();
    for rule in [Visibility::Faces, Visibility::Centres] {
        let mut seen = OccupancyGrid::default();
        noise::occlude(&g, sensor, rule, &mut seen);
        let (mut differ, mut total) = (0, 0);
        for (ix, iy, iz) in cells(g.dims()).filter(|&(x, y, z)| g.get(x, y, z)) {
            let target = glam::IVec3::new(ix as i32, iy as i32, iz as i32);
            let centre = target.as_vec3() + 0.5;
            let visible = match rule {
                Visibility::Centres => !marched_blocked(&g, sensor, centre, [sc, target]),
                Visibility::Faces => (0..3).any(|a| {
                    let s = (target[a] - sc[a]).signum();
                    let mut n = target;
                    n[a] -= s;
                    let mut aim = centre;
                    aim[a] = (target[a] + i32::from(s < 0)) as f32;
                    s != 0
                        && !(n != sc
                            && n.min_element() >= 0
                            && g.get(n.x as usize, n.y as usize, n.z as usize))
                        && !marched_blocked(&g, sensor, aim, [sc, target])
                }),
            };
            differ += usize::from(visible != seen.get(ix, iy, iz));
            total += 1;
        }
        assert!(differ * 200 < total, "{rule:?}: {differ} of {total} differ");
        counts.push(seen.count());
    }
    assert!(counts[0] > 1000 && counts[0] < g.count() / 2, "{counts:?}");
    assert!(counts[1] * 2 < counts[0], "{counts:?}");
}

/// The column-word occlusion gives the same grid, to the bit, as the cell-by-cell DDA it
/// replaced: on random grids of every density (one word per column, exactly 64 cells, and
/// several words), with the sensor inside, on cell boundaries and outside the grid, under
/// both rules, and on the exact grids of a generated terrain. Each grid is occluded twice, and
/// grids of one size share sensors, so walks recorded on one grid are repeated on itself and
/// on others.
#[test]
fn occlusion_is_bit_identical_to_the_cell_by_cell_walk() {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let check = |g: &OccupancyGrid, sensor: Vec3, what: &str| {
        for rule in [Visibility::Faces, Visibility::Centres] {
            let (mut fast, mut slow) = (OccupancyGrid::default(), OccupancyGrid::default());
            noise::reference::occlude(g, sensor, rule, &mut slow);
            // twice: the first call may record its walks, the second repeats the recording
            for call in ["first", "second"] {
                noise::occlude(g, sensor, rule, &mut fast);
                assert_eq!(fast, slow, "{what}, sensor {sensor}, {rule:?}, {call} call");
            }
        }
    };
    let mut checked = 0;
    for dims in [
        [12, 9, 20],
        [7, 10, 64],
        [6, 5, 150],
        [1, 1, 70],
        [16, 16, 32],
    ] {
        for density in [0.02, 0.2, 0.5, 0.9] {
            let mut g = OccupancyGrid::new(dims);
            for (x, y, z) in cells(dims) {
                if rng.random_bool(density) {
                    g.set(x, y, z, true);
                }
            }
            // and a floor with a step: the shapes of real terrain
            for (x, y) in cells([dims[0], dims[1], 1]).map(|(x, y, _)| (x, y)) {
                for z in 0..(2 + (x > dims[0] / 2) as usize * 2).min(dims[2]) {
                    g.set(x, y, z, true);
                }
            }
            let n = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32);
            for k in 0..12 {
                let sensor = match k {
                    // on cell corners and faces
                    0 => (n * 0.5).floor(),
                    1 => Vec3::new((n.x * 0.5).floor(), n.y * 0.37, (n.z * 0.5).floor()),
                    // outside the grid: beyond a face, beyond a corner
                    2 => Vec3::new(-2.3, n.y * 0.4, n.z * 0.6),
                    3 => n + Vec3::new(1.7, 3.1, 0.4),
                    4 => Vec3::new(n.x * 0.5, n.y * 0.5, n.z + 5.2),
                    _ => Vec3::new(
                        rng.random_range(0.0..n.x),
                        rng.random_range(0.0..n.y),
                        rng.random_range(0.0..n.z),
                    ),
                };
                check(&g, sensor, &format!("{dims:?} density {density}"));
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 5 * 4 * 12);
    // the exact grids of a generated terrain, from the default sensor
    let library = crate::TileLibrary::default();
    let config = crate::Config {
        grid: (6, 6),
        ..crate::Config::default()
    };
    let t = crate::generate(&library, &config, 3).unwrap();
    let world = World::new(&t).unwrap();
    let cfg = VoxelConfig::default();
    let half = RobotConfig::default().half_extents();
    let sensor = (NoiseConfig::default().sensor_point(half) - cfg.origin) / cfg.size;
    let ext = t.extent();
    for _ in 0..24 {
        let p = Vec3::new(
            rng.random_range(1.0..ext.x - 1.0),
            rng.random_range(1.0..ext.y - 1.0),
            rng.random_range(0.2..0.8),
        );
        let g = exact(&world, &state(p, rng.random_range(-3.1..3.1)), &cfg);
        check(&g, sensor, "generated terrain");
    }
}

#[test]
fn noise_is_deterministic_per_seed() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let s = state(HERE, 0.3);
    let run = |seed| {
        let mut o = observer(NoiseConfig::default(), seed);
        (0..3)
            .map(|_| grid_of(&mut o, &world, &s))
            .collect::<Vec<_>>()
    };
    let (a, b, c) = (run(5), run(5), run(6));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a[0], a[1], "the flips and jitter change every step");
    let mut want = Vec::new();
    exact(&world, &s, &VoxelConfig::default()).write_f32(&mut want);
    let differ = a[0].iter().zip(&want).filter(|(x, y)| x != y).count();
    assert!(
        differ > 100 && differ < want.len() / 2,
        "{differ} cells differ"
    );
    let offset = observer(NoiseConfig::default(), 5).episode_offset();
    assert!(offset != Vec3::ZERO && offset.abs().max_element() <= 0.03);
}

const ALL: Needs = Needs {
    voxels: true,
    height_scan: true,
    rays: true,
};

#[test]
fn needs_select_what_is_computed() {
    let t = handmade();
    let world = World::new(&t).unwrap();
    let cfg = ObservationConfig::default();
    cfg.validate().unwrap();
    let lens = cfg.lens();
    assert_eq!(
        (lens.voxels, lens.height_scan, lens.rays, lens.proprio),
        (32768, 208, 128, 19)
    );
    let mut o = Observer::new(&cfg, &RobotConfig::default(), 1);
    let s = state(HERE, 0.3);
    let obs = o.observe(&world, &s, Vec3::ZERO, 1.0, 2.0, ALL);
    assert_eq!(obs.voxels.len(), lens.voxels);
    assert_eq!(obs.height_scan.len(), lens.height_scan);
    assert_eq!(obs.rays.len(), lens.rays);
    assert_eq!(obs.proprio.len(), lens.proprio);
    let obs = o.observe(&world, &s, Vec3::ZERO, 1.0, 2.0, Needs::default());
    assert!(obs.voxels.is_empty() && obs.height_scan.is_empty() && obs.rays.is_empty());
    assert_eq!(obs.proprio.len(), PROPRIO_LEN);
}

fn scan(world: &World, s: &RobotState, cfg: &HeightScanConfig) -> Vec<f32> {
    let mut out = Vec::new();
    let feet = cfg.feet(&RobotConfig::default());
    height_scan::write(world.index(), s, cfg, feet, &mut out);
    out
}

#[test]
fn height_scan_on_flat_ground_under_a_ceiling_and_off_the_edge() {
    let t = terrain(vec![
        slab(),
        overhang(
            Vec3::new(4.0, 4.0, 1.0),
            Vec3::new(3.0, 3.0, 0.05),
            Quat::IDENTITY,
        ),
    ]);
    let world = World::new(&t).unwrap();
    let cfg = HeightScanConfig::default();
    let feet = cfg.feet(&RobotConfig::default());
    assert!((feet[0] - Vec2::new(0.34, 0.2)).length() < 1e-6);
    assert!((feet[3] - Vec2::new(-0.34, -0.2)).length() < 1e-6);
    let s = state(Vec3::new(4.0, 4.0, 0.55), 1.1);
    let v = scan(&world, &s, &cfg);
    assert_eq!(v.len(), cfg.len());
    assert!(v.iter().all(|&h| (h - (0.55 - GROUND_TOP)).abs() < 1e-6));
    // at the terrain's edge (x = 0) facing −x, the front feet's points are off the terrain
    let s = state(Vec3::new(0.3, 4.0, 0.55), std::f32::consts::PI);
    let v = scan(&world, &s, &cfg);
    let off = v.iter().filter(|&&h| h == cfg.max_height).count();
    assert!(off > 52 && off < 104, "{off} points off the terrain");
    // trunk below the ground: clamped to 0
    let s = state(Vec3::new(4.0, 4.0, -0.2), 0.0);
    assert!(scan(&world, &s, &cfg).iter().all(|&h| h == 0.0));
}

/// Point order: foot LF first, inner ring first, counter-clockwise from +x.
#[test]
fn height_scan_order() {
    // a 0.1 m block covering yaw-frame x > LF.x + 0.05 and y > LF.y + 0.05 (robot at (4, 4),
    // yaw 0): only LF points on the inner ring at 60° qualify among its first six
    let t = terrain(vec![
        slab(),
        ground_box(
            Vec3::new(4.0 + 0.34 + 0.03, 4.0 + 0.2 + 0.05, GROUND_TOP),
            Vec3::new(8.0, 8.0, GROUND_TOP + 0.1),
        ),
    ]);
    let world = World::new(&t).unwrap();
    let cfg = HeightScanConfig::default();
    let s = state(Vec3::new(4.0, 4.0, 0.55), 0.0);
    let v = scan(&world, &s, &cfg);
    let low = 0.55 - GROUND_TOP;
    let high = low - 0.1;
    let near = |a: f32, b: f32| (a - b).abs() < 1e-5;
    // ring 0 of LF: angles 0, 60, 120, 180, 240, 300°: only 60° is at x > +0.03, y > +0.05
    let ring0: Vec<bool> = v[..6].iter().map(|&h| near(h, high)).collect();
    assert_eq!(ring0, [false, true, false, false, false, false]);
    assert!(v[..6].iter().all(|&h| near(h, high) || near(h, low)));
    // the other feet's points all miss the block (RF reaches y > +0.25 only at 90° on its
    // outer ring, where x = 0.34 < 0.37; the hind feet reach x ≤ 0.14)
    assert!(v[52..].iter().all(|&h| near(h, low)));
}

#[test]
fn rays_on_flat_ground_under_a_ceiling() {
    let ceiling_bottom = 1.25;
    let t = terrain(vec![
        slab(),
        overhang(
            Vec3::new(4.0, 4.0, ceiling_bottom + 0.05),
            Vec3::new(4.0, 4.0, 0.05),
            Quat::IDENTITY,
        ),
    ]);
    let world = World::new(&t).unwrap();
    let cfg = RayConfig::default();
    let s = state(Vec3::new(4.0, 4.0, 0.55), 0.7);
    let mut v = Vec::new();
    rays::write(&world, &s, &cfg, &mut v);
    assert_eq!(v.len(), cfg.count);
    let (below, above) = (0.55 - GROUND_TOP, ceiling_bottom - 0.55);
    for (i, &t) in v.iter().enumerate() {
        let d = rays::direction(i, cfg.count);
        assert!((d.length() - 1.0).abs() < 1e-5);
        let want = if d.z < 0.0 {
            below / -d.z
        } else if d.z > 0.0 {
            above / d.z
        } else {
            f32::INFINITY
        };
        assert!(
            (t - want.min(cfg.max_range)).abs() < 1e-3,
            "ray {i}: {t} vs {want}"
        );
    }
    assert!(v.contains(&cfg.max_range) && v.iter().any(|&t| t < 0.6));
    // the directions cover the sphere evenly
    let mean = (0..cfg.count)
        .map(|i| rays::direction(i, cfg.count))
        .sum::<Vec3>()
        / 128.0;
    assert!(mean.length() < 0.02, "{mean}");
    // i = 0 of 4: z = 1 − 1/4, φ = 0; i = 1: z = 1 − 3/4, φ = golden angle
    let d0 = rays::direction(0, 4);
    assert!((d0 - Vec3::new(0.4375f32.sqrt(), 0.0, 0.75)).length() < 1e-6);
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let r1 = 0.9375f32.sqrt();
    let d1 = Vec3::new(r1 * golden.cos(), r1 * golden.sin(), 0.25);
    assert!((rays::direction(1, 4) - d1).length() < 1e-6);
}

#[test]
fn proprio_terms() {
    let mut s = state(Vec3::new(1.0, 2.0, 0.5), FRAC_PI_2);
    s.velocity = Vec3::new(0.0, 0.8, 0.1);
    s.angular_velocity = Vec3::new(0.1, -0.2, 0.3);
    s.pitch = 0.2;
    s.body_height = 0.45;
    s.command = Command {
        vx: 0.5,
        vy: -0.1,
        yaw_rate: 0.2,
        roll: 0.05,
        pitch: 0.2,
        height: 0.45,
    };
    let goal = Vec3::new(1.0, 5.0, 0.0);
    let mut out = Vec::new();
    proprio::write(&s, goal, 30.0, 120.0, &mut out);
    assert_eq!(out.len(), PROPRIO_LEN);
    let want = [
        0.8,
        0.0,
        0.1, // heading +y: world +y velocity is forward
        0.1,
        -0.2,
        0.3, //
        0.2f32.sin(),
        0.0,
        -0.2f32.cos(), // nose down: gravity points forward
        0.45,          //
        3.0,
        0.0,  // goal 3 m ahead
        0.25, //
        0.5,
        -0.1,
        0.2,
        0.05,
        0.2,
        0.45,
    ];
    for (k, (a, b)) in out.iter().zip(want).enumerate() {
        assert!((a - b).abs() < 1e-5, "term {k}: {a} vs {b}");
    }
    // goal to the left; rolled right side down (roll > 0 turns +y towards +z), gravity in the
    // trunk frame gains a −y component: (0, −sin r, −cos r)
    s.pitch = 0.0;
    s.roll = 0.3;
    proprio::write(&s, Vec3::new(0.0, 2.0, 0.0), 0.0, 0.0, &mut out);
    assert!((out[7] - -0.3f32.sin()).abs() < 1e-5 && out[6].abs() < 1e-6);
    assert!((out[10] - 0.0).abs() < 1e-5 && (out[11] - 1.0).abs() < 1e-5);
    assert_eq!(out[12], 0.0);
}

/// FNV-1a over the bytes of `values` (little-endian f32), for pinning grids.
fn fnv(values: &[f32], mut h: u64) -> u64 {
    for v in values {
        for b in v.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The exact and the noisy grids (default noise: offset, jitter, occlusion, dropout, flips)
/// of a generated terrain with overhangs, over several steps at many robot states, are the
/// bytes they were before the speed work (hashes pinned from the implementation of commit
/// 7b48805): a faster sampler or occlusion must not change a single cell.
#[test]
fn voxel_grids_are_pinned_to_their_bytes() {
    use rand::Rng;
    let library = crate::TileLibrary::default();
    let config = crate::Config {
        grid: (8, 8),
        ..crate::Config::default()
    };
    let t = crate::generate(&library, &config, 5).unwrap();
    assert!(!t.overhangs().is_empty());
    let world = World::new(&t).unwrap();
    let robot = RobotConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let ext = t.extent();
    let (mut exact_hash, mut noisy_hash) = (0xcbf2_9ce4_8422_2325u64, 0xcbf2_9ce4_8422_2325u64);
    let (mut states, mut occupied) = (0, 0);
    while states < 24 {
        let p = Vec2::new(
            rng.random_range(1.0..ext.x - 1.0),
            rng.random_range(1.0..ext.y - 1.0),
        );
        let Ok(bot) = crate::eval::Robot::spawn(&robot, &world, p, rng.random_range(-3.1..3.1))
        else {
            continue;
        };
        let mut e = observer(NoiseConfig::none(), states);
        let g = grid_of(&mut e, &world, &bot.state);
        occupied += g.iter().filter(|&&v| v == 1.0).count();
        exact_hash = fnv(&g, exact_hash);
        let mut o = observer(NoiseConfig::default(), states);
        for _ in 0..3 {
            noisy_hash = fnv(&grid_of(&mut o, &world, &bot.state), noisy_hash);
        }
        states += 1;
    }
    assert!(occupied > 24 * 2000, "{occupied}");
    assert_eq!(
        (exact_hash, noisy_hash),
        (6_154_235_656_983_494_696, 14_509_503_893_085_595_253),
        "the voxel grids changed"
    );
}
