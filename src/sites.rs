//! Spawn and goal points: places on flat, free ground where the robot can stand, found from a
//! terrain's [`ElevationMap`].

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::maps::ElevationMap;
use crate::terrain::Terrain;

/// What makes a point a valid place to stand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SiteConfig {
    /// Radius of the robot's footprint, metres: the ground within it must be flat and free.
    pub radius: f64,
    /// Largest height difference of the ground within the radius, metres.
    pub flatness: f64,
    /// Free height the standing robot needs above the ground, metres.
    pub standing_clearance: f64,
    /// Spawn points and goal points to report (each).
    pub count: usize,
}

impl Default for SiteConfig {
    fn default() -> Self {
        SiteConfig {
            radius: 0.5,
            flatness: 0.02,
            standing_clearance: 0.8,
            count: 8,
        }
    }
}

/// Spawn points (in the spawn area at the west edge) and goal points (in the east column of
/// tiles), each on the ground surface.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Sites {
    /// Where a robot may start; the first is nearest the spawn area's centre.
    pub spawns: Vec<Vec3>,
    /// Where a robot may be sent.
    pub goals: Vec<Vec3>,
}

/// Finds spawn and goal points on `terrain` from its elevation map.
///
/// A candidate is a point of a lattice (spacing half the radius, at least one map cell) whose
/// disc of `radius` lies on the terrain, where the floor varies by at most `flatness` and the
/// clearance is at least `standing_clearance` everywhere in the disc. Spawn candidates lie in
/// the terrain's spawn area, goal candidates in the east column of tiles. From each set up to
/// `count` points are picked by farthest-point sampling, starting with the candidate nearest
/// the area's centre, so the points spread out; the result is deterministic.
pub fn find_sites(terrain: &Terrain, maps: &ElevationMap, cfg: &SiteConfig) -> Sites {
    let ext = terrain.extent();
    let s = terrain.grid.tile_size;
    let spawn = (terrain.spawn[0], terrain.spawn[1]);
    let goal = (
        Vec2::new((ext.x - s).max(0.0), 0.0),
        Vec2::new(ext.x, ext.y),
    );
    Sites {
        spawns: pick(
            maps,
            cfg,
            candidates(maps, cfg, spawn, ext),
            (spawn.0 + spawn.1) * 0.5,
        ),
        goals: pick(
            maps,
            cfg,
            candidates(maps, cfg, goal, ext),
            Vec2::new(ext.x - s * 0.5, ext.y * 0.5),
        ),
    }
}

/// Lattice points of the area `[lo, hi]` that pass the standing test.
fn candidates(
    maps: &ElevationMap,
    cfg: &SiteConfig,
    (lo, hi): (Vec2, Vec2),
    ext: Vec2,
) -> Vec<Vec2> {
    let res = maps.floor.resolution;
    let r = cfg.radius as f32;
    let step = (r * 0.5).max(res);
    let lo = lo.max(Vec2::splat(r));
    let hi = hi.min(ext - r);
    let mut out = Vec::new();
    if lo.x > hi.x || lo.y > hi.y {
        return out;
    }
    let (nx, ny) = (
        ((hi.x - lo.x) / step).floor() as usize + 1,
        ((hi.y - lo.y) / step).floor() as usize + 1,
    );
    for j in 0..ny {
        for i in 0..nx {
            let p = lo + Vec2::new(i as f32, j as f32) * step;
            if stands(maps, cfg, p) {
                out.push(p);
            }
        }
    }
    out
}

/// Whether the robot can stand at `p`: flat, free ground over its whole disc.
fn stands(maps: &ElevationMap, cfg: &SiteConfig, p: Vec2) -> bool {
    let m = &maps.floor;
    let res = m.resolution;
    let r = cfg.radius as f32;
    let cell = |v: f32, n: usize| (((v / res).floor()).max(0.0) as usize).min(n - 1);
    let (x0, x1) = (
        cell(p.x - r - m.origin.x, m.nx),
        cell(p.x + r - m.origin.x, m.nx),
    );
    let (y0, y1) = (
        cell(p.y - r - m.origin.y, m.ny),
        cell(p.y + r - m.origin.y, m.ny),
    );
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for iy in y0..=y1 {
        for ix in x0..=x1 {
            // every cell the disc touches
            let gap = ((m.cell_center(ix, iy) - p).abs() - 0.5 * res).max(Vec2::ZERO);
            if gap.length() > r {
                continue;
            }
            let f = m.get(ix, iy);
            lo = lo.min(f);
            hi = hi.max(f);
            if (maps.ceiling.get(ix, iy) - f) < cfg.standing_clearance as f32 {
                return false;
            }
        }
    }
    hi - lo <= cfg.flatness as f32 + 1e-5
}

/// Farthest-point sampling of up to `count` candidates, starting nearest `centre`.
fn pick(maps: &ElevationMap, cfg: &SiteConfig, cands: Vec<Vec2>, centre: Vec2) -> Vec<Vec3> {
    let mut chosen: Vec<Vec2> = Vec::new();
    let mut dist: Vec<f32> = cands.iter().map(|c| c.distance_squared(centre)).collect();
    // first: nearest the centre; then: farthest from everything chosen (ties: lowest index)
    let mut first = true;
    while chosen.len() < cfg.count && chosen.len() < cands.len() {
        let best = (0..cands.len()).fold(None, |b: Option<usize>, k| {
            let better = match b {
                None => true,
                Some(b) if first => dist[k] < dist[b],
                Some(b) => dist[k] > dist[b],
            };
            if better {
                Some(k)
            } else {
                b
            }
        });
        let Some(k) = best else { break };
        if !first && dist[k] <= 0.0 {
            break;
        }
        let p = cands[k];
        if first {
            dist = vec![f32::INFINITY; cands.len()];
            first = false;
        }
        chosen.push(p);
        for (d, c) in dist.iter_mut().zip(&cands) {
            *d = d.min(c.distance_squared(p));
        }
    }
    chosen
        .into_iter()
        .map(|p| p.extend(maps.floor.sample(p).unwrap_or(0.0)))
        .collect()
}
