//! Spawn and goal points: places on flat, free ground where the robot can stand, found exactly
//! from a terrain's solids (independent of any raster resolution).

use std::cell::RefCell;
use std::collections::BTreeMap;

use glam::{Quat, Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::shape::{Cuboid, Cylinder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{at_most, non_negative, positive, Error, Result};
use crate::geometry::tolerance::{CELL_SNAP, FLATNESS_SLACK};
use crate::index::SolidIndex;
use crate::overhangs::inflated;
use crate::solid::{Aabb, Shape, Tag};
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

/// Most candidate points one search may test: the [`LATTICE`] points of the terrain's whole
/// extent (the goal search may widen to it): 25 million, a 1250 x 1250 m terrain.
pub const MAX_CANDIDATES: usize = 25_000_000;

impl SiteConfig {
    /// Checks every value's range, naming fields as `sites.FIELD`: `radius` above 0 and at most
    /// 100 m, `flatness` and `standing_clearance` from 0 to 100 m, `count` at most 10000.
    pub fn validate(&self) -> Result<()> {
        positive("sites.radius", self.radius)?;
        at_most("sites.radius", self.radius, 100.0, "m")?;
        non_negative("sites.flatness", self.flatness)?;
        at_most("sites.flatness", self.flatness, 100.0, "m")?;
        non_negative("sites.standing_clearance", self.standing_clearance)?;
        at_most(
            "sites.standing_clearance",
            self.standing_clearance,
            100.0,
            "m",
        )?;
        if self.count > 10_000 {
            return Err(Error::config("sites.count", self.count, "0 to 10000"));
        }
        Ok(())
    }
}

/// Checks the candidate lattice over a terrain of `extent` metres against
/// [`MAX_CANDIDATES`] before any point is listed.
pub fn check_size(extent: Vec2) -> Result<()> {
    let axis = |len: f32| (len as f64 / LATTICE as f64).floor() + 1.0;
    let points = axis(extent.x) * axis(extent.y);
    if points.is_nan() || points > MAX_CANDIDATES as f64 {
        return Err(Error::too_large(
            "terrain extent",
            format!("{} x {} m", extent.x, extent.y),
            format!("{points:.0} site candidates at the {LATTICE} m lattice"),
            format!("{MAX_CANDIDATES} candidates"),
        ));
    }
    Ok(())
}

/// Spawn points (in the spawn area at the west edge) and goal points (in the east column of
/// tiles, or as far east as there are places to stand), each on the ground surface.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Sites {
    /// Where a robot may start; the first is nearest the spawn area's centre.
    pub spawns: Vec<Vec3>,
    /// Where a robot may be sent; the first is nearest the middle of the east column.
    pub goals: Vec<Vec3>,
}

/// Spacing of the candidate lattice, metres.
pub const LATTICE: f32 = 0.25;

/// Finds spawn and goal points on `terrain`.
///
/// A candidate is a point of a [`LATTICE`]-spaced grid whose disc of `radius` lies inside its
/// area (an area smaller than the disc gives its centre as the only candidate). Spawns come
/// only from the spawn area. Goals come from the east column of tiles; where it has no place to
/// stand, from the easternmost tile-wide strip that has one (searching the east 2, 4, 8, ...
/// columns). A candidate passes when, exactly:
/// - the ground under the disc (a 16-gon around it, clipped against every ground solid) varies
///   by at most `flatness`, and
/// - no overhang intersects the upright cylinder of `radius` from the highest ground under the
///   disc up `standing_clearance` (parry3d cuboid–cylinder tests).
///
/// From each set up to `count` points are picked by farthest-point sampling, starting with
/// the candidate nearest the area's centre, so the points spread out. Each point's z is the
/// ground height there. The result is deterministic.
///
/// Fails, before any work, when `cfg` is out of range or the terrain is too large for the
/// lattice ([`check_size`]).
pub fn find_sites(terrain: &Terrain, cfg: &SiteConfig) -> Result<Sites> {
    cfg.validate()?;
    let ext = terrain.extent();
    check_size(ext)?;
    let s = terrain.grid.tile_size;
    let w = terrain.grid.width;
    let test = StandTest::new(terrain, cfg);
    let candidates = |lo: Vec2, hi: Vec2| -> Vec<Vec2> {
        lattice(lo, hi, cfg.radius as f32)
            .into_par_iter()
            .filter(|&p| test.stands(p))
            .collect()
    };
    let on_ground = |points: Vec<Vec2>| -> Vec<Vec3> {
        points
            .into_iter()
            .map(|p| p.extend(test.index.floor(p).unwrap_or(terrain.bottom)))
            .collect()
    };
    let [lo, hi] = terrain.spawn;
    let spawns = on_ground(pick(&candidates(lo, hi), (lo + hi) * 0.5, cfg.count));
    // goals: the east column; failing that, the easternmost tile-wide strip of the first of the
    // east 2, 4, 8, ... columns that has a place to stand
    let mut cols = 1;
    let goals = loop {
        let cands = candidates(Vec2::new((ext.x - cols as f32 * s).max(0.0), 0.0), ext);
        if !cands.is_empty() || cols >= w {
            let east = cands.iter().map(|p| p.x).fold(f32::NEG_INFINITY, f32::max);
            let strip: Vec<Vec2> = cands.into_iter().filter(|p| p.x >= east - s).collect();
            let centre = Vec2::new(east - s * 0.5, ext.y * 0.5);
            break on_ground(pick(&strip, centre, cfg.count));
        }
        cols = (cols * 2).min(w);
    };
    Ok(Sites { spawns, goals })
}

/// The first spawn and the first goal of [`find_sites`] (`spawns.first()`, `goals.first()`,
/// the same points bit for bit), testing candidates lazily instead of all of them: the spawn
/// is the first standing point of the spawn area's lattice in order of distance to the area's
/// centre (ties: lattice order); the goal search scans the region's lattice columns from
/// east to west until one has a standing point (the easternmost standing x), then takes the
/// first standing point of the tile-wide strip west of it in order of distance to the
/// strip's centre, widening the region (east 1, 2, 4, ... columns) exactly as
/// [`find_sites`] does. `None` where [`find_sites`] has no point (also when `count` is 0).
/// A training episode uses only these two points, at a fraction of the cost.
///
/// Fails as [`find_sites`] does.
pub fn first_sites(terrain: &Terrain, cfg: &SiteConfig) -> Result<(Option<Vec3>, Option<Vec3>)> {
    cfg.validate()?;
    let ext = terrain.extent();
    check_size(ext)?;
    if cfg.count == 0 {
        return Ok((None, None));
    }
    let s = terrain.grid.tile_size;
    let w = terrain.grid.width;
    let test = StandTest::new(terrain, cfg);
    // every point is tested at most once: the widened goal regions' lattices repeat the
    // narrower ones' points (bit for bit where the widths differ by whole lattice steps)
    let memo = RefCell::new(BTreeMap::new());
    let stands = |p: Vec2| {
        *memo
            .borrow_mut()
            .entry((p.x.to_bits(), p.y.to_bits()))
            .or_insert_with(|| test.stands(p))
    };
    let on_ground = |p: Vec2| p.extend(test.index.floor(p).unwrap_or(terrain.bottom));
    // the first of `points` (in lattice order) nearest `centre` that stands
    let nearest = |points: Vec<Vec2>, centre: Vec2| {
        let mut order: Vec<(f32, usize, Vec2)> = points
            .into_iter()
            .enumerate()
            .map(|(k, p)| (p.distance_squared(centre), k, p))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        order.into_iter().map(|o| o.2).find(|&p| stands(p))
    };
    let [lo, hi] = terrain.spawn;
    let spawn = nearest(lattice(lo, hi, cfg.radius as f32), (lo + hi) * 0.5);
    let mut cols = 1;
    let goal = loop {
        let region = (Vec2::new((ext.x - cols as f32 * s).max(0.0), 0.0), ext);
        let (xs, ys) = lattice_axes(region.0, region.1, cfg.radius as f32);
        // the easternmost lattice column with a standing point
        let east = xs
            .iter()
            .rev()
            .copied()
            .find(|&x| ys.iter().any(|&y| stands(Vec2::new(x, y))));
        if let Some(east) = east {
            let strip: Vec<Vec2> = lattice(region.0, region.1, cfg.radius as f32)
                .into_iter()
                .filter(|p| p.x >= east - s)
                .collect();
            break nearest(strip, Vec2::new(east - s * 0.5, ext.y * 0.5));
        }
        if cols >= w {
            break None;
        }
        cols = (cols * 2).min(w);
    };
    Ok((spawn.map(on_ground), goal.map(on_ground)))
}

/// Lattice points of `[lo, hi]` whose disc of radius `r` stays inside it.
fn lattice(lo: Vec2, hi: Vec2, r: f32) -> Vec<Vec2> {
    let (xs, ys) = lattice_axes(lo, hi, r);
    ys.iter()
        .flat_map(|&y| xs.iter().map(move |&x| Vec2::new(x, y)))
        .collect()
}

/// The x and the y coordinates of [`lattice`]`(lo, hi, r)` (its points are every pair, y
/// major: point `iy · xs.len() + ix` is `(xs[ix], ys[iy])`).
fn lattice_axes(lo: Vec2, hi: Vec2, r: f32) -> (Vec<f32>, Vec<f32>) {
    let axis = |a: f32, b: f32| -> Vec<f32> {
        let (a, b) = (a + r, b - r);
        if a > b {
            return vec![(a + b) * 0.5];
        }
        let n = ((b - a) / LATTICE + CELL_SNAP).floor() as usize + 1;
        // centred in the range, so the margins on both sides are equal
        let start = (a + b) * 0.5 - (n - 1) as f32 * LATTICE * 0.5;
        (0..n).map(|k| start + k as f32 * LATTICE).collect()
    };
    (axis(lo.x, hi.x), axis(lo.y, hi.y))
}

/// The exact standing test.
struct StandTest<'a> {
    index: SolidIndex<'a>,
    overhangs: Vec<(Pose, Cuboid, Aabb)>,
    cfg: SiteConfig,
    extent: Vec2,
}

impl<'a> StandTest<'a> {
    fn new(terrain: &'a Terrain, cfg: &SiteConfig) -> Self {
        let overhangs = terrain
            .solids_tagged(Tag::Overhang)
            .filter_map(|s| match &s.shape {
                Shape::Cuboid {
                    center,
                    half_extents,
                    rotation,
                } => Some(inflated(*center, *half_extents, *rotation, 0.0)),
                _ => None,
            })
            .collect();
        StandTest {
            index: SolidIndex::new(terrain),
            overhangs,
            cfg: *cfg,
            extent: terrain.extent(),
        }
    }

    fn stands(&self, p: Vec2) -> bool {
        let r = self.cfg.radius as f32;
        if p.x < r || p.y < r || p.x > self.extent.x - r || p.y > self.extent.y - r {
            return false;
        }
        // a 16-gon around the disc
        let out = r / (std::f32::consts::PI / 16.0).cos();
        let poly: Vec<Vec2> = (0..16)
            .map(|k| p + Vec2::from_angle(k as f32 * std::f32::consts::TAU / 16.0) * out)
            .collect();
        // the flatness test only needs the range up to its limit: stop once it is exceeded
        let limit = self.cfg.flatness as f32 + FLATNESS_SLACK;
        let Some((lo, hi)) = self.index.range_under_within(&poly, limit) else {
            return false;
        };
        if hi - lo > limit {
            return false;
        }
        let h = self.cfg.standing_clearance as f32;
        if h <= 0.0 {
            return true;
        }
        // parry's cylinder stands along its y axis: turn it upright
        let pose = Pose::from_parts(
            p.extend(hi + h * 0.5),
            Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        );
        let cylinder = Cylinder::new(h * 0.5, r);
        let (bmin, bmax) = ((p - r).extend(hi), (p + r).extend(hi + h));
        !self.overhangs.iter().any(|(q, c, b)| {
            b.min.cmple(bmax).all()
                && bmin.cmple(b.max).all()
                && parry3d::query::intersection_test(&pose, &cylinder, q, c)
                    .map_or(true, |i| i.intersecting)
        })
    }
}

/// Farthest-point sampling of up to `count` candidates, starting nearest `centre`.
fn pick(cands: &[Vec2], centre: Vec2, count: usize) -> Vec<Vec2> {
    let mut chosen: Vec<Vec2> = Vec::new();
    let Some(first) = (0..cands.len()).min_by(|&a, &b| {
        cands[a]
            .distance_squared(centre)
            .total_cmp(&cands[b].distance_squared(centre))
    }) else {
        return chosen;
    };
    let mut dist = vec![f32::INFINITY; cands.len()];
    let mut next = first;
    while chosen.len() < count {
        let p = cands[next];
        chosen.push(p);
        for (d, c) in dist.iter_mut().zip(cands) {
            *d = d.min(c.distance_squared(p));
        }
        // farthest from everything chosen; ties go to the lowest index
        let (k, d) = dist
            .iter()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |(bk, bd), (k, &d)| {
                if d > bd {
                    (k, d)
                } else {
                    (bk, bd)
                }
            });
        if d <= 0.0 {
            break;
        }
        next = k;
    }
    chosen
}

#[cfg(test)]
mod tests {
    //! [`first_sites`] against [`find_sites`] on generated terrains of every kind.

    use super::*;
    use crate::config::Config;
    use crate::overhangs::OverhangConfig;
    use crate::tiles::TileLibrary;

    /// The terrain and site config of case `(seed, …)`: a WFC terrain of `grid` tiles of
    /// `tile` metres (rough tiles included), a flat or a random spawn tile, overhangs of
    /// `density` (none at 0), difficulty `level` of 4 (3: full), and the site config.
    #[allow(clippy::too_many_arguments)]
    fn case(
        seed: u64,
        grid: (usize, usize),
        tile: f64,
        flat_spawn: bool,
        density: f64,
        level: usize,
        sites: SiteConfig,
    ) -> Option<Terrain> {
        let library = TileLibrary::default();
        let top = Config {
            grid,
            tile_size: tile,
            spawn: flat_spawn.then(|| crate::courses::FLAT_TILE.to_string()),
            overhangs: (density > 0.0).then(|| OverhangConfig {
                density,
                ..OverhangConfig::default()
            }),
            sites,
            ..Config::default()
        };
        let config = crate::levels::graded(&top, &library, level, 4);
        // an unsatisfiable combination is no case
        crate::generate::generate(&library, &config, seed).ok()
    }

    /// What [`first_sites`] must return: [`find_sites`]' first spawn and first goal.
    fn expected(t: &Terrain, cfg: &SiteConfig) -> (Option<Vec3>, Option<Vec3>) {
        let all = find_sites(t, cfg).unwrap();
        (all.spawns.first().copied(), all.goals.first().copied())
    }

    #[test]
    fn first_sites_are_find_sites_first_on_a_sweep_that_reaches_every_branch() {
        // (spawn not at the area's centre, goal west of the east column, no spawn, no goal)
        let mut seen = [0usize; 4];
        for seed in 0..40u64 {
            let sites = SiteConfig {
                radius: [0.3, 0.5, 0.4, 0.6, 1.1][seed as usize % 5],
                flatness: [0.02, 0.0, 0.08, 0.3][seed as usize % 4],
                standing_clearance: [0.8, 0.0, 1.6][seed as usize % 3],
                count: [8, 1, 3][seed as usize % 3],
            };
            let grid = (2 + seed as usize % 5, 2 + seed as usize % 3);
            let tile = [1.0, 2.0, 1.5, 3.0][seed as usize % 4];
            let density = [0.0, 0.3, 0.8][seed as usize % 3];
            let Some(t) = case(
                seed,
                grid,
                tile,
                seed % 2 == 0,
                density,
                seed as usize % 4,
                sites,
            ) else {
                continue;
            };
            let want = expected(&t, &sites);
            assert_eq!(first_sites(&t, &sites).unwrap(), want, "case {seed}");
            let [lo, hi] = t.spawn;
            match want.0 {
                Some(s) if s.truncate() != (lo + hi) * 0.5 => seen[0] += 1,
                None => seen[2] += 1,
                _ => {}
            }
            match want.1 {
                Some(g) if g.x < t.extent().x - t.grid.tile_size => seen[1] += 1,
                None => seen[3] += 1,
                _ => {}
            }
        }
        assert!(seen.iter().all(|&n| n > 0), "branches reached: {seen:?}");
    }

    #[test]
    fn no_count_no_sites_and_bad_configs_fail_alike() {
        let t = case(3, (3, 2), 1.0, true, 0.3, 3, SiteConfig::default()).unwrap();
        let none = SiteConfig {
            count: 0,
            ..SiteConfig::default()
        };
        assert_eq!(first_sites(&t, &none).unwrap(), (None, None));
        assert_eq!(expected(&t, &none), (None, None));
        let bad = SiteConfig {
            radius: -1.0,
            ..SiteConfig::default()
        };
        assert_eq!(
            first_sites(&t, &bad).unwrap_err().to_string(),
            find_sites(&t, &bad).unwrap_err().to_string()
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        #[test]
        fn first_sites_are_find_sites_first(
            seed in 0u64..1_000_000,
            grid in (2usize..7, 2usize..5),
            tile in 0.5f64..3.0,
            flat_spawn in proptest::bool::ANY,
            density in 0.0f64..1.0,
            level in 0usize..4,
            radius in 0.2f64..0.8,
            flatness in 0.0f64..0.2,
            standing_clearance in 0.0f64..1.8,
            count in 0usize..10,
        ) {
            let sites = SiteConfig { radius, flatness, standing_clearance, count };
            if let Some(t) = case(seed, grid, tile, flat_spawn, density, level, sites) {
                proptest::prop_assert_eq!(first_sites(&t, &sites).unwrap(), expected(&t, &sites));
            }
        }
    }
}
