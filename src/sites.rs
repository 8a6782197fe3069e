//! Spawn and goal points: places on flat, free ground where the robot can stand, found exactly
//! from a terrain's solids (independent of any raster resolution).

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

/// Lattice points of `[lo, hi]` whose disc of radius `r` stays inside it.
fn lattice(lo: Vec2, hi: Vec2, r: f32) -> Vec<Vec2> {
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
    let (xs, ys) = (axis(lo.x, hi.x), axis(lo.y, hi.y));
    ys.iter()
        .flat_map(|&y| xs.iter().map(move |&x| Vec2::new(x, y)))
        .collect()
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
        let Some((lo, hi)) = self.index.range_under(&poly) else {
            return false;
        };
        if hi - lo > self.cfg.flatness as f32 + FLATNESS_SLACK {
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
