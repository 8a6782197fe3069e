//! Overhangs: boxes hanging above the solved ground, and the check that keeps the terrain
//! crossable.
//!
//! Each candidate (ceiling, beam, tilted plate, or a pair of slabs with an opening between them)
//! is drawn with a random pose and size, then lifted so that its lowest point sits exactly the
//! drawn clearance above the highest ground under its whole footprint (computed exactly by
//! clipping the footprint against every ground solid below it). A candidate is rejected when it
//! leaves the terrain's bounds, covers the spawn area, comes within `gap` of another overhang
//! (parry3d cuboid tests), or — with [`Passability`] on — cuts the last path a robot of the given
//! crouched clearance and width has from the spawn area to the far (+x) side. The check runs on
//! a clearance grid: per cell, the highest ground and the lowest overhang above it.

use glam::{Quat, Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::shape::Cuboid;
use rand::Rng;
use rayon::prelude::*;

use serde::{Deserialize, Serialize};

use crate::error::{at_most, non_negative, positive, range, Error, Result};
use crate::geometry::tolerance::{CELL_SNAP, ON_EDGE, SLIVER_AREA, SPAWN_OVERLAP_AREA};
use crate::geometry::{
    apart, area, bounds, clip_convex, contains_convex, convex_hull, rect, row_spans,
};
use crate::index::{prism_plane, SolidIndex};
use crate::rng;
use crate::solid::{Aabb, Shape, Solid};
use crate::terrain::{Overhang, OverhangKind, Terrain};

/// Relative frequencies of overhang kinds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KindWeights {
    /// Wide level slabs.
    pub ceiling: f64,
    /// Long narrow bars.
    pub beam: f64,
    /// Rolled/pitched slabs.
    pub tilted_plate: f64,
    /// Two slabs with a narrow opening between them.
    pub opening_pair: f64,
}

impl Default for KindWeights {
    fn default() -> Self {
        KindWeights {
            ceiling: 1.0,
            beam: 1.0,
            tilted_plate: 1.0,
            opening_pair: 0.5,
        }
    }
}

/// The robot that must still be able to cross the terrain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Passability {
    /// Free height the crouched robot needs, metres.
    pub clearance: f64,
    /// Robot width, metres (the path must be this wide).
    pub width: f64,
    /// Largest height difference it can step between neighbouring grid cells, metres.
    pub max_step: f64,
    /// Grid cell size of the check, metres.
    pub resolution: f64,
}

impl Default for Passability {
    fn default() -> Self {
        Passability {
            clearance: 0.35,
            width: 0.5,
            max_step: 0.3,
            resolution: 0.1,
        }
    }
}

/// How overhangs are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OverhangConfig {
    /// Overhangs per 100 m² of terrain (an opening pair counts once).
    pub density: f64,
    /// Range of the free height under an overhang, metres.
    pub clearance: (f64, f64),
    /// Range of slab thickness, metres.
    pub thickness: (f64, f64),
    /// Range of ceiling and opening-pair slab side lengths, metres.
    pub ceiling_size: (f64, f64),
    /// Range of beam lengths, metres.
    pub beam_length: (f64, f64),
    /// Range of beam widths, metres.
    pub beam_width: (f64, f64),
    /// Range of tilted plate side lengths, metres.
    pub plate_size: (f64, f64),
    /// Largest roll and pitch of a tilted plate, degrees.
    pub max_tilt_deg: f64,
    /// Range of the opening between the two slabs of a pair, metres.
    pub opening: (f64, f64),
    /// Smallest distance kept between two overhangs, metres.
    pub gap: f64,
    /// Candidates drawn per overhang before it is dropped.
    pub tries: u32,
    /// Frequencies of the kinds.
    pub kinds: KindWeights,
    /// Keep the terrain crossable for this robot; `None` to skip the check.
    pub passability: Option<Passability>,
}

impl Default for OverhangConfig {
    fn default() -> Self {
        OverhangConfig {
            density: 2.0,
            clearance: (0.3, 1.0),
            thickness: (0.05, 0.25),
            ceiling_size: (1.0, 4.0),
            beam_length: (1.5, 6.0),
            beam_width: (0.1, 0.4),
            plate_size: (1.0, 3.0),
            max_tilt_deg: 30.0,
            opening: (0.4, 0.9),
            gap: 0.05,
            tries: 30,
            kinds: KindWeights::default(),
            passability: Some(Passability::default()),
        }
    }
}

/// Most overhangs one terrain may ask for (density × area ÷ 100 m²); placement compares each
/// candidate with every placed box, so this bounds the work as well as the memory.
pub const MAX_OVERHANGS: usize = 10_000;

/// Most cells of the passability check's clearance grid (terrain extent ÷ resolution, per
/// axis, multiplied): about 20 bytes each, so 25 million cells is about 500 MB.
pub const MAX_PASSABILITY_CELLS: usize = 25_000_000;

/// Largest length in a [`Passability`] robot (clearance, width, step, resolution), metres.
pub const MAX_ROBOT_SIZE: f64 = 10.0;

/// Largest overhang size, clearance, thickness, opening or gap, metres.
pub const MAX_OVERHANG_SIZE: f64 = 100.0;

impl Passability {
    /// Checks every value: each length above 0 and at most [`MAX_ROBOT_SIZE`] metres, the
    /// resolution at least 0.02 m. `field` prefixes the names in errors
    /// (`overhangs.passability`).
    pub fn validate(&self, field: &str) -> Result<()> {
        for (name, x) in [
            ("clearance", self.clearance),
            ("width", self.width),
            ("max_step", self.max_step),
            ("resolution", self.resolution),
        ] {
            let f = format!("{field}.{name}");
            positive(&f, x)?;
            at_most(&f, x, MAX_ROBOT_SIZE, "m")?;
        }
        if self.resolution < 0.02 {
            return Err(Error::config(
                &format!("{field}.resolution"),
                self.resolution,
                "at least 0.02 m",
            ));
        }
        Ok(())
    }

    /// Cells of the clearance grid over a terrain of `extent` metres, checked against
    /// [`MAX_PASSABILITY_CELLS`] before anything is allocated.
    pub fn grid_cells(&self, extent: Vec2, field: &str) -> Result<(usize, usize)> {
        let res = self.resolution as f32;
        let axis = |len: f32| ((len / res).ceil() as f64).max(1.0);
        let (nx, ny) = (axis(extent.x), axis(extent.y));
        let cells = nx * ny;
        if cells.is_nan() || cells > MAX_PASSABILITY_CELLS as f64 {
            return Err(Error::too_large(
                &format!("{field}.resolution"),
                self.resolution,
                format!(
                    "{cells:.0} clearance cells ({nx:.0} x {ny:.0} over the {} x {} m terrain)",
                    extent.x, extent.y
                ),
                format!("{MAX_PASSABILITY_CELLS} cells"),
            ));
        }
        Ok((nx as usize, ny as usize))
    }
}

impl OverhangConfig {
    /// Checks every value's range (each length finite and at most [`MAX_OVERHANG_SIZE`]
    /// metres), naming the first offending field as `overhangs.FIELD`.
    pub fn validate(&self) -> Result<()> {
        non_negative("overhangs.density", self.density)?;
        if self.density > 1000.0 {
            return Err(Error::config(
                "overhangs.density",
                self.density,
                "at most 1000 per 100 m²",
            ));
        }
        if self.tries == 0 || self.tries > 10_000 {
            return Err(Error::config("overhangs.tries", self.tries, "1 to 10000"));
        }
        let m = MAX_OVERHANG_SIZE;
        range("overhangs.clearance", self.clearance, 0.01, m)?;
        range("overhangs.thickness", self.thickness, 0.01, m)?;
        range("overhangs.ceiling_size", self.ceiling_size, 0.05, m)?;
        range("overhangs.beam_length", self.beam_length, 0.05, m)?;
        range("overhangs.beam_width", self.beam_width, 0.01, m)?;
        range("overhangs.plate_size", self.plate_size, 0.05, m)?;
        range("overhangs.opening", self.opening, 0.0, m)?;
        non_negative("overhangs.gap", self.gap)?;
        at_most("overhangs.gap", self.gap, m, "m")?;
        if !(self.max_tilt_deg.is_finite() && (0.0..=80.0).contains(&self.max_tilt_deg)) {
            return Err(Error::config(
                "overhangs.max_tilt_deg",
                self.max_tilt_deg,
                "0 to 80 degrees",
            ));
        }
        self.kinds.validate(self.density)?;
        if let Some(p) = &self.passability {
            p.validate("overhangs.passability")?;
        }
        Ok(())
    }

    /// How many overhangs placement aims for on a terrain of `extent` metres (density × area
    /// ÷ 100 m², rounded), checked against [`MAX_OVERHANGS`]; with passability on, the
    /// clearance grid is checked against [`MAX_PASSABILITY_CELLS`] too.
    pub fn check_size(&self, extent: Vec2) -> Result<usize> {
        if let Some(p) = &self.passability {
            p.grid_cells(extent, "overhangs.passability")?;
        }
        let wanted = (self.density * (extent.x * extent.y) as f64 / 100.0).round();
        if wanted.is_nan() || wanted > MAX_OVERHANGS as f64 {
            return Err(Error::too_large(
                "overhangs.density",
                self.density,
                format!(
                    "{wanted:.0} overhangs on the {} x {} m terrain",
                    extent.x, extent.y
                ),
                format!("{MAX_OVERHANGS} overhangs"),
            ));
        }
        Ok(wanted as usize)
    }
}

impl KindWeights {
    /// Checks the weights: each finite, at least 0 and at most 1e9, and (when overhangs are
    /// drawn at all, `density > 0`) not all 0.
    fn validate(&self, density: f64) -> Result<()> {
        for (name, v) in [
            ("ceiling", self.ceiling),
            ("beam", self.beam),
            ("tilted_plate", self.tilted_plate),
            ("opening_pair", self.opening_pair),
        ] {
            let field = format!("overhangs.kinds.{name}");
            non_negative(&field, v)?;
            at_most(&field, v, 1e9, "")?;
        }
        if self.ceiling + self.beam + self.tilted_plate + self.opening_pair <= 0.0 && density > 0.0
        {
            return Err(Error::config(
                "overhangs.kinds",
                "all 0",
                "at least one kind with a weight above 0",
            ));
        }
        Ok(())
    }
}

/// Overhang counts from which placement prepares its draws in parallel batches.
const PARALLEL_TARGET: usize = 32;

/// Draws prepared per batch on large terrains (a few per thread; at most this many less one
/// are prepared and never used).
const PREPARE_BATCH: usize = 8;

/// A drawn box prepared for placement: its centre lifted above the ground under its
/// footprint (`None` if the footprint leaves the terrain, covers the spawn area or has no
/// ground under it) and, when prepared in a parallel batch, the clearance cells under its
/// footprint (`None` without a clearance grid or a centre, or when prepared one by one: then
/// placement finds them only for a draw that passes the collision tests).
struct Lift {
    c: Candidate,
    center: Option<Vec3>,
    cells: Option<Vec<usize>>,
}

/// A box candidate before lifting: kind, xy centre, size, rotation, roll-pitch-yaw.
struct Candidate {
    kind: OverhangKind,
    xy: Vec2,
    size: Vec3,
    rotation: Quat,
    rpy: Vec3,
    clearance: f32,
}

impl Candidate {
    fn half(&self) -> Vec3 {
        self.size * 0.5
    }
    /// Footprint: convex hull of the box's corners projected onto the ground.
    fn footprint(&self) -> Vec<Vec2> {
        let corners = Shape::cuboid_corners(self.xy.extend(0.0), self.half(), self.rotation);
        convex_hull(&corners.map(|c| c.truncate()))
    }
    /// Distance from the centre down to the box's lowest point.
    fn depth_below_center(&self) -> f32 {
        let m = glam::Mat3::from_quat(self.rotation);
        let h = self.half();
        m.row(2).abs().dot(h)
    }
}

fn uniform(rng: &mut impl Rng, r: (f64, f64)) -> f32 {
    if r.1 > r.0 {
        rng.random_range(r.0..=r.1) as f32
    } else {
        r.0 as f32
    }
}

/// Lifted boxes accepted so far plus the parry shapes for overlap tests.
struct Placed {
    boxes: Vec<(Pose, Cuboid, Aabb)>,
}

/// A box grown by half the gap on every side, as a parry pose and cuboid plus its bounding box.
pub(crate) fn inflated(center: Vec3, half: Vec3, rotation: Quat, gap: f32) -> (Pose, Cuboid, Aabb) {
    let half_extents = half + Vec3::splat(gap * 0.5);
    let bb = Shape::Cuboid {
        center,
        half_extents,
        rotation,
    }
    .aabb();
    (
        Pose::from_parts(center, rotation),
        Cuboid::new(half_extents),
        bb,
    )
}

impl Placed {
    fn collides(&self, center: Vec3, half: Vec3, rotation: Quat, gap: f32) -> bool {
        let (pose, me, bb) = inflated(center, half, rotation, gap);
        self.boxes.iter().any(|(p, c, b)| {
            let overlap = bb.min.cmple(b.max).all() && b.min.cmple(bb.max).all();
            overlap
                && parry3d::query::intersection_test(&pose, &me, p, c)
                    .map_or(true, |i| i.intersecting)
        })
    }
    fn add(&mut self, center: Vec3, half: Vec3, rotation: Quat, gap: f32) {
        self.boxes.push(inflated(center, half, rotation, gap));
    }
}

/// Adds overhangs to a terrain that has only ground so far. Deterministic in `seed`.
///
/// Fails, before any work, when `cfg` is out of range ([`OverhangConfig::validate`]) or the
/// terrain would need more than [`MAX_OVERHANGS`] overhangs or [`MAX_PASSABILITY_CELLS`]
/// clearance cells.
pub fn add_overhangs(terrain: &mut Terrain, cfg: &OverhangConfig, seed: u64) -> Result<()> {
    place(terrain, cfg, seed, None)
}

/// [`add_overhangs`], preparing `batch` draws at a time (by default [`PREPARE_BATCH`] from
/// [`PARALLEL_TARGET`] overhangs, else 1).
fn place(
    terrain: &mut Terrain,
    cfg: &OverhangConfig,
    seed: u64,
    batch: Option<usize>,
) -> Result<()> {
    cfg.validate()?;
    let extent = terrain.extent();
    let target = cfg.check_size(extent)?;
    let mut rng = rng::stream(seed, &[rng::tag::OVERHANGS]);
    let index = SolidIndex::new(terrain);
    let mut clear = cfg
        .passability
        .map(|p| ClearanceGrid::new(terrain, &index, p));
    let ground_passable = clear.as_ref().map(|c| c.path.is_some());
    let mut placed = Placed { boxes: Vec::new() };
    let mut accepted: Vec<Overhang> = Vec::new();
    let mut rejected = 0;
    let spawn = terrain.spawn;
    let gap = cfg.gap as f32;
    // Draws come from the stream alone, whatever became of the earlier ones, and lifting a
    // box and finding its clearance cells read only the ground: that part of each draw is
    // prepared ahead, a batch at a time (in parallel on large terrains), and the placement
    // below takes the draws in order, as if it had made them one by one.
    let raster = clear.as_ref().map(ClearanceGrid::raster);
    let batch = batch.unwrap_or(if target >= PARALLEL_TARGET {
        PREPARE_BATCH
    } else {
        1
    });
    let prepare = |c: Candidate| {
        let fp = c.footprint();
        let inside = fp
            .iter()
            .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= extent.x && p.y <= extent.y);
        let spawn_area = rect(spawn[0], spawn[1]);
        let over_spawn =
            !apart(&fp, &spawn_area) && area(&clip_convex(&fp, &spawn_area)) > SPAWN_OVERLAP_AREA;
        let ground = if inside && !over_spawn {
            index.max_under(&fp)
        } else {
            None
        };
        let cells = match (raster, ground) {
            (Some(r), Some(_)) if batch > 1 => Some(r.cells_under(&fp)),
            _ => None,
        };
        Lift {
            center: ground.map(|g| c.xy.extend(g + c.clearance + c.depth_below_center())),
            c,
            cells,
        }
    };
    let mut ready: std::collections::VecDeque<Vec<Lift>> = std::collections::VecDeque::new();
    for _ in 0..target {
        for _try in 0..cfg.tries.max(1) {
            if ready.is_empty() {
                let groups: Vec<Vec<Candidate>> =
                    (0..batch).map(|_| draw(&mut rng, cfg, extent)).collect();
                let prep = |g: Vec<Candidate>| g.into_iter().map(prepare).collect::<Vec<_>>();
                if batch > 1 {
                    ready.extend(groups.into_par_iter().map(prep).collect::<Vec<_>>());
                } else {
                    ready.extend(groups.into_iter().map(prep));
                }
            }
            let Some(group) = ready.pop_front() else {
                break;
            };
            // each box stands above the ground under its own footprint
            let mut lifted = Vec::new();
            let mut pending = Placed { boxes: Vec::new() };
            let mut ok = true;
            for lift in &group {
                let (c, Some(center)) = (&lift.c, lift.center) else {
                    ok = false;
                    break;
                };
                if placed.collides(center, c.half(), c.rotation, gap)
                    || pending.collides(center, c.half(), c.rotation, gap)
                {
                    ok = false;
                    break;
                }
                pending.add(center, c.half(), c.rotation, gap);
                lifted.push((c, center, &lift.cells));
            }
            if !ok {
                rejected += 1;
                continue;
            }
            if let Some(grid) = clear.as_mut() {
                let cells: Vec<std::borrow::Cow<[usize]>> = lifted
                    .iter()
                    .map(|(c, _, cells)| match cells {
                        Some(v) => v.as_slice().into(),
                        None => grid.cells_under(&c.footprint()).into(),
                    })
                    .collect();
                let lows: Vec<(&[usize], f32)> = lifted
                    .iter()
                    .zip(&cells)
                    .map(|((c, center, _), cells)| (&cells[..], center.z - c.depth_below_center()))
                    .collect();
                if !grid.try_add(&lows) {
                    rejected += 1;
                    continue;
                }
            }
            let first = accepted.len();
            let n = lifted.len();
            for (k, (c, center, _)) in lifted.into_iter().enumerate() {
                placed.add(center, c.half(), c.rotation, gap);
                accepted.push(Overhang {
                    kind: c.kind,
                    center,
                    size: c.size,
                    rotation: c.rotation,
                    rpy: c.rpy,
                    clearance: c.clearance,
                    solid: 0,
                    partner: (n == 2).then_some(first + 1 - k),
                });
            }
            break;
        }
    }
    for o in accepted {
        terrain.add_overhang(o);
    }
    terrain.stats.overhangs_rejected = rejected;
    terrain.stats.ground_passable = ground_passable;
    Ok(())
}

/// Whether a robot described by `p` can go from the spawn area to the far (+x) tile column of
/// the finished terrain, ground and overhangs together. Placement keeps this true whenever the
/// ground alone allows it; this function checks a terrain after the fact.
///
/// Fails when `p` is out of range or its clearance grid over the terrain would exceed
/// [`MAX_PASSABILITY_CELLS`].
pub fn crossable(terrain: &Terrain, p: &Passability) -> Result<bool> {
    p.validate("passability")?;
    p.grid_cells(terrain.extent(), "passability")?;
    let index = SolidIndex::new(terrain);
    let mut grid = ClearanceGrid::new(terrain, &index, *p);
    for o in terrain.overhangs() {
        let c = Candidate {
            kind: o.kind,
            xy: o.center.truncate(),
            size: o.size,
            rotation: o.rotation,
            rpy: o.rpy,
            clearance: o.clearance,
        };
        let low = o.center.z - c.depth_below_center();
        let cells: Vec<(usize, f32)> = grid
            .cells_under(&c.footprint())
            .into_iter()
            .map(|cell| (cell, low))
            .collect();
        grid.lower(&cells);
    }
    Ok(grid.find_path().is_some())
}

/// Draws one overhang (two boxes for an opening pair), not yet lifted.
fn draw(rng: &mut impl Rng, cfg: &OverhangConfig, extent: Vec2) -> Vec<Candidate> {
    let k = cfg.kinds;
    let weights = [k.ceiling, k.beam, k.tilted_plate, k.opening_pair];
    let total: f64 = weights.iter().sum();
    let mut r = rng.random::<f64>() * total;
    let mut kind = OverhangKind::Ceiling;
    for (w, kd) in weights.iter().zip([
        OverhangKind::Ceiling,
        OverhangKind::Beam,
        OverhangKind::TiltedPlate,
        OverhangKind::OpeningPair,
    ]) {
        if *w > 0.0 {
            kind = kd;
            r -= w;
            if r < 0.0 {
                break;
            }
        }
    }
    let xy = Vec2::new(
        rng.random_range(0.0..=extent.x),
        rng.random_range(0.0..=extent.y),
    );
    let yaw = rng.random_range(0.0..std::f32::consts::PI);
    let thick = uniform(rng, cfg.thickness);
    let clearance = uniform(rng, cfg.clearance);
    let level = |kind, xy, size: Vec3, clearance| Candidate {
        kind,
        xy,
        size,
        rotation: Quat::from_rotation_z(yaw),
        rpy: Vec3::new(0.0, 0.0, yaw),
        clearance,
    };
    match kind {
        OverhangKind::Ceiling => {
            let size = Vec3::new(
                uniform(rng, cfg.ceiling_size),
                uniform(rng, cfg.ceiling_size),
                thick,
            );
            vec![level(kind, xy, size, clearance)]
        }
        OverhangKind::Beam => {
            let w = uniform(rng, cfg.beam_width);
            let size = Vec3::new(uniform(rng, cfg.beam_length), w, thick.max(w.min(0.3)));
            vec![level(kind, xy, size, clearance)]
        }
        OverhangKind::TiltedPlate => {
            let max = (cfg.max_tilt_deg as f32).to_radians();
            let min = max.min(5f32.to_radians());
            let mut tilt = || {
                let a = rng.random_range(min..=max.max(min));
                if rng.random::<bool>() {
                    a
                } else {
                    -a
                }
            };
            let (roll, pitch) = (tilt(), tilt());
            let (roll, pitch) = match rng.random_range(0..3) {
                0 => (roll, 0.0),
                1 => (0.0, pitch),
                _ => (roll, pitch),
            };
            let size = Vec3::new(
                uniform(rng, cfg.plate_size),
                uniform(rng, cfg.plate_size),
                thick,
            );
            vec![Candidate {
                kind,
                xy,
                size,
                rotation: Quat::from_rotation_z(yaw)
                    * Quat::from_rotation_y(pitch)
                    * Quat::from_rotation_x(roll),
                rpy: Vec3::new(roll, pitch, yaw),
                clearance,
            }]
        }
        OverhangKind::OpeningPair => {
            let opening = uniform(rng, cfg.opening);
            let len = uniform(rng, cfg.ceiling_size);
            let widths = [
                uniform(rng, cfg.ceiling_size),
                uniform(rng, cfg.ceiling_size),
            ];
            let side = Quat::from_rotation_z(yaw) * Vec3::Y;
            let c2 = uniform(rng, cfg.clearance);
            [(-1.0, widths[0], clearance), (1.0, widths[1], c2)]
                .into_iter()
                .map(|(sign, w, c)| {
                    let offset = side.truncate() * sign * (opening + w) * 0.5;
                    level(kind, xy + offset, Vec3::new(len, w, thick), c)
                })
                .collect()
        }
    }
}

/// Rows of the ground raster one task fills ([`ground_raster`]).
const RASTER_BAND: usize = 16;

/// The highest ground top over each `res`-square cell of an `nx × ny` raster (`−∞` where no
/// ground solid covers the cell), filled in bands of [`RASTER_BAND`] rows in parallel: each
/// cell takes the maximum over the same solids whatever the band, so the raster is the same
/// on any number of threads.
fn ground_raster(index: &SolidIndex, nx: usize, ny: usize, res: f32) -> Vec<f32> {
    let mut ground = vec![f32::NEG_INFINITY; nx * ny];
    if nx == 0 {
        return ground;
    }
    // each solid's cell range, once: [i0, i1) × [j0, j1), listed in every band it meets
    let solids: Vec<(&Solid, &Aabb, [usize; 4])> = index
        .ground()
        .map(|(solid, bb)| {
            let span = cell_span(bb.min.truncate(), bb.max.truncate(), res, nx, ny);
            (solid, bb, span)
        })
        .collect();
    let mut in_band = vec![Vec::new(); ny.div_ceil(RASTER_BAND)];
    for (k, &(_, _, [i0, i1, j0, j1])) in solids.iter().enumerate() {
        if i0 < i1 && j0 < j1 {
            for list in &mut in_band[j0 / RASTER_BAND..=(j1 - 1) / RASTER_BAND] {
                list.push(k);
            }
        }
    }
    ground
        .par_chunks_mut(nx * RASTER_BAND)
        .zip(&in_band)
        .enumerate()
        .for_each(|(band, (rows, listed))| {
            let b0 = band * RASTER_BAND;
            let b1 = b0 + rows.len() / nx;
            for &k in listed {
                let (solid, bb, [i0, i1, j0, j1]) = solids[k];
                let (j0, j1) = (j0.max(b0), j1.min(b1));
                if j0 < j1 {
                    raster_solid(solid, bb, res, (i0..i1, j0..j1), |i, j, z| {
                        let g = &mut rows[(j - b0) * nx + i];
                        *g = g.max(z);
                    });
                }
            }
        });
    ground
}

/// The cells `[i0, i1) × [j0, j1)` of an `nx × ny` grid of `res`-square cells that the
/// rectangle `[lo, hi]` reaches into, clamped to the grid.
fn cell_span(lo: Vec2, hi: Vec2, res: f32, nx: usize, ny: usize) -> [usize; 4] {
    [
        (lo.x / res).floor().max(0.0) as usize,
        ((hi.x / res).ceil() as usize).min(nx),
        (lo.y / res).floor().max(0.0) as usize,
        ((hi.y / res).ceil() as usize).min(ny),
    ]
}

/// Calls `put(i, j, z)` with the highest top `z` of ground `solid` (bounding box `bb`) over
/// each `res`-square cell `(i, j)`, `i` in `is` and `j` in `js`, that it covers by more than a
/// touch.
fn raster_solid(
    solid: &Solid,
    bb: &Aabb,
    res: f32,
    (is, js): (std::ops::Range<usize>, std::ops::Range<usize>),
    mut put: impl FnMut(usize, usize, f32),
) {
    let corner = |i: usize, j: usize| Vec2::new(i as f32, j as f32) * res;
    match &solid.shape {
        Shape::Prism { footprint, top, .. } => {
            let pl = prism_plane(footprint, top);
            let plane = |q: &Vec2| pl.x * q.x + pl.y * q.y + pl.z;
            for j in js {
                // the cells of the row certainly apart are skipped, and those certainly inside
                // need no corner tests: the same cells and heights
                let y0 = corner(0, j).y;
                let (maybe, inside) = row_spans(footprint, res, (y0, y0 + res), is.clone());
                for i in maybe {
                    let cmin = corner(i, j);
                    let cell = rect(cmin, cmin + Vec2::splat(res));
                    let z = if inside.contains(&i)
                        || cell.iter().all(|&q| contains_convex(footprint, q))
                    {
                        cell.iter().map(plane).fold(f32::NEG_INFINITY, f32::max)
                    } else if apart(&cell, footprint) {
                        continue;
                    } else {
                        let clipped = clip_convex(&cell, footprint);
                        if area(&clipped) <= SLIVER_AREA {
                            continue;
                        }
                        clipped.iter().map(plane).fold(f32::NEG_INFINITY, f32::max)
                    };
                    put(i, j, z);
                }
            }
        }
        Shape::AxisBox { .. } | Shape::Cuboid { .. } => {
            // the overlap test is one per axis, so the covered cells are a rectangle
            let over = |c: f32, lo: f32, hi: f32| c < hi - ON_EDGE && c + res > lo + ON_EDGE;
            let cols: Vec<usize> = is
                .filter(|&i| over(corner(i, 0).x, bb.min.x, bb.max.x))
                .collect();
            for j in js.filter(|&j| over(corner(0, j).y, bb.min.y, bb.max.y)) {
                for &i in &cols {
                    put(i, j, bb.max.z);
                }
            }
        }
        Shape::Heightfield(hf) => {
            // highest vertex of the heightfield cells overlapping this cell: exact when the
            // grids align, an upper bound otherwise
            let (min, hx, hy) = (hf.min(), hf.nx(), hf.ny());
            let size = hf.cell_size();
            for j in js {
                for i in is.clone() {
                    let cmin = corner(i, j);
                    let lo = ((cmin - min) / size + Vec2::splat(CELL_SNAP))
                        .floor()
                        .max(Vec2::ZERO);
                    let hi =
                        ((cmin + Vec2::splat(res) - min) / size - Vec2::splat(CELL_SNAP)).ceil();
                    let (i0, j0) = ((lo.x as usize).min(hx), (lo.y as usize).min(hy));
                    let (i1, j1) = (
                        (hi.x.max(0.0) as usize).min(hx),
                        (hi.y.max(0.0) as usize).min(hy),
                    );
                    let mut z = f32::NEG_INFINITY;
                    for vj in j0..=j1 {
                        for vi in i0..=i1 {
                            z = z.max(hf.height(vi, vj));
                        }
                    }
                    put(i, j, z);
                }
            }
        }
    }
}

/// Highest ground and lowest overhang per cell, and a current spawn-to-far-side path.
struct ClearanceGrid {
    p: Passability,
    nx: usize,
    ny: usize,
    ground: Vec<f32>,
    ceiling: Vec<f32>,
    start: Vec<usize>,
    goal_x: usize,
    radius: usize,
    /// per cell, the blocked cells (free height under the clearance) within `radius` along
    /// each axis: the robot fits on the cell iff it is 0. Kept up to date as ceilings lower.
    blocked_near: Vec<u32>,
    /// per cell, the number of the last search that reached it, and from where
    seen: Vec<u32>,
    parent: Vec<u32>,
    search: u32,
    /// cells within `radius` of the current path hold `path_mark`
    near_path: Vec<u32>,
    path_mark: u32,
    path: Option<Vec<usize>>,
}

impl ClearanceGrid {
    fn new(terrain: &Terrain, index: &SolidIndex, p: Passability) -> Self {
        let ext = terrain.extent();
        let res = p.resolution as f32;
        let (nx, ny) = ((ext.x / res).ceil() as usize, (ext.y / res).ceil() as usize);
        let ground = ground_raster(index, nx, ny, res);
        let cell_of = |v: Vec2| {
            (
                ((v.x / res) as usize).min(nx - 1),
                ((v.y / res) as usize).min(ny - 1),
            )
        };
        let (s0, s1) = (
            cell_of(terrain.spawn[0]),
            cell_of(terrain.spawn[1] - Vec2::splat(CELL_SNAP)),
        );
        let start = (s0.1..=s1.1)
            .flat_map(|j| (s0.0..=s1.0).map(move |i| j * nx + i))
            .collect();
        let goal_x = nx.saturating_sub((terrain.grid.tile_size / res).round() as usize);
        let radius = ((p.width as f32 * 0.5) / res).ceil() as usize;
        // no ceiling yet: nothing is blocked (`∞ − ground` is never under the clearance)
        let mut g = ClearanceGrid {
            p,
            nx,
            ny,
            ground,
            ceiling: vec![f32::INFINITY; nx * ny],
            start,
            goal_x,
            radius,
            blocked_near: vec![0; nx * ny],
            seen: vec![0; nx * ny],
            parent: vec![0; nx * ny],
            search: 0,
            near_path: vec![0; nx * ny],
            path_mark: 0,
            path: None,
        };
        g.path = g.find_path();
        g.mark_path();
        g
    }

    /// Whether the free height over cell `c` is under the robot's clearance.
    fn blocked(&self, c: usize) -> bool {
        self.ceiling[c] - self.ground[c] < self.p.clearance as f32
    }

    /// Adds `delta` to `blocked_near` over the cells within `radius` of cell `c`.
    fn count_near(&mut self, c: usize, delta: i32) {
        let r = self.radius;
        let (i, j) = (c % self.nx, c / self.nx);
        let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(self.nx));
        for jj in j.saturating_sub(r)..(j + r + 1).min(self.ny) {
            for n in &mut self.blocked_near[jj * self.nx + i0..jj * self.nx + i1] {
                *n = n.wrapping_add_signed(delta);
            }
        }
    }

    /// Lowers each cell's ceiling to the given height where that is lower; returns what
    /// [`ClearanceGrid::restore`] needs to undo it.
    fn lower(&mut self, changes: &[(usize, f32)]) -> Lowered {
        let mut undo = Lowered::default();
        for &(c, low) in changes {
            if low < self.ceiling[c] {
                let was = self.blocked(c);
                undo.ceilings.push((c, self.ceiling[c]));
                self.ceiling[c] = low;
                if !was && self.blocked(c) {
                    self.count_near(c, 1);
                    undo.blocked.push(c);
                }
            }
        }
        undo
    }

    /// Undoes one [`ClearanceGrid::lower`] (the last one).
    fn restore(&mut self, undo: Lowered) {
        for c in undo.blocked {
            self.count_near(c, -1);
        }
        for (c, old) in undo.ceilings.into_iter().rev() {
            self.ceiling[c] = old;
        }
    }

    fn mark_path(&mut self) {
        self.path_mark += 1;
        let Some(path) = &self.path else { return };
        let r = self.radius;
        for &c in path {
            let (i, j) = (c % self.nx, c / self.nx);
            let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(self.nx));
            for jj in j.saturating_sub(r)..(j + r + 1).min(self.ny) {
                self.near_path[jj * self.nx + i0..jj * self.nx + i1].fill(self.path_mark);
            }
        }
    }

    /// A path of cells where the robot fits (with its width), stepping at most `max_step`,
    /// from a start cell to the goal column; `None` if there is none. Only whether a path
    /// exists decides anything (a candidate is kept iff one exists with it), so the search is
    /// depth-first, trying +x first, which on open ground walks straight to the goal instead
    /// of visiting the whole grid as a breadth-first search does.
    fn find_path(&mut self) -> Option<Vec<usize>> {
        let nx = self.nx;
        if self.search == u32::MAX {
            self.seen.fill(0);
            self.search = 0;
        }
        self.search += 1;
        let mark = self.search;
        let mut stack = Vec::new();
        for k in 0..self.start.len() {
            let s = self.start[k];
            if self.blocked_near[s] == 0 && self.seen[s] != mark {
                self.seen[s] = mark;
                self.parent[s] = s as u32;
                stack.push(s);
            }
        }
        let max_step = self.p.max_step as f32;
        while let Some(c) = stack.pop() {
            let (i, j) = (c % nx, c / nx);
            if i >= self.goal_x {
                let mut path = vec![c];
                let mut k = c;
                while self.parent[k] as usize != k {
                    k = self.parent[k] as usize;
                    path.push(k);
                }
                return Some(path);
            }
            // pushed last, popped first: +x
            let nbrs = [
                (i > 0).then(|| c - 1),
                (j > 0).then(|| c - nx),
                (j + 1 < self.ny).then(|| c + nx),
                (i + 1 < nx).then(|| c + 1),
            ];
            for n in nbrs.into_iter().flatten() {
                if self.seen[n] != mark
                    && (self.ground[n] - self.ground[c]).abs() <= max_step
                    && self.blocked_near[n] == 0
                {
                    self.seen[n] = mark;
                    self.parent[n] = c as u32;
                    stack.push(n);
                }
            }
        }
        None
    }

    /// The grid's cells, for [`CellRaster::cells_under`].
    fn raster(&self) -> CellRaster {
        CellRaster {
            res: self.p.resolution as f32,
            nx: self.nx,
            ny: self.ny,
        }
    }

    /// [`CellRaster::cells_under`] of this grid.
    fn cells_under(&self, poly: &[Vec2]) -> Vec<usize> {
        self.raster().cells_under(poly)
    }
}

/// The `nx × ny` cells of a clearance grid, `res` metres square.
#[derive(Clone, Copy)]
struct CellRaster {
    res: f32,
    nx: usize,
    ny: usize,
}

impl CellRaster {
    /// Cells of which any part lies under the polygon (its centre, or more than a sliver).
    fn cells_under(&self, poly: &[Vec2]) -> Vec<usize> {
        let res = self.res;
        let (lo, hi) = bounds(poly);
        let [i0, i1, j0, j1] = cell_span(lo, hi, res, self.nx, self.ny);
        let mut out = Vec::new();
        for j in j0..j1 {
            // cells certainly apart are not under it, cells certainly inside are (their
            // centres are inside): only the others need the tests
            let y0 = (Vec2::new(0.0, j as f32) * res).y;
            let (maybe, inside) = row_spans(poly, res, (y0, y0 + res), i0..i1);
            for i in maybe {
                // conservative: a cell counts if any part of it lies under the polygon
                let cmin = Vec2::new(i as f32, j as f32) * res;
                let cell = rect(cmin, cmin + Vec2::splat(res));
                if inside.contains(&i)
                    || contains_convex(poly, cmin + Vec2::splat(res * 0.5))
                    || (!apart(&cell, poly) && area(&clip_convex(&cell, poly)) > SLIVER_AREA)
                {
                    out.push(j * self.nx + i);
                }
            }
        }
        out
    }
}

impl ClearanceGrid {
    /// Adds the overhangs (the cells under each, [`ClearanceGrid::cells_under`] of its
    /// footprint, and its lowest height) if the robot can still cross; returns whether they
    /// were added.
    fn try_add(&mut self, lows: &[(&[usize], f32)]) -> bool {
        let need = self.p.clearance as f32;
        let mut changes = Vec::new();
        for &(cells, low) in lows {
            for &c in cells {
                if low < self.ceiling[c] {
                    changes.push((c, low));
                }
            }
        }
        // the current path survives unless a cell near it becomes blocked
        let hits_path = changes
            .iter()
            .any(|&(c, low)| low - self.ground[c] < need && self.near_path[c] == self.path_mark);
        let undo = self.lower(&changes);
        if self.path.is_some() && hits_path {
            match self.find_path() {
                Some(p) => {
                    self.path = Some(p);
                    self.mark_path();
                }
                None => {
                    self.restore(undo);
                    return false;
                }
            }
        }
        true
    }
}

/// What one [`ClearanceGrid::lower`] changed: the ceilings it lowered (cell, old height) and
/// the cells it blocked.
#[derive(Default)]
struct Lowered {
    ceilings: Vec<(usize, f32)>,
    blocked: Vec<usize>,
}

#[cfg(test)]
mod tests {
    use std::collections::VecDeque;

    use super::*;
    use crate::{generate, Config, TileLibrary};
    use rand::SeedableRng;

    /// Whether a path exists, by a breadth-first search over a from-scratch blocked map (the
    /// search this module used before the counts were incremental).
    fn oracle_path_exists(g: &ClearanceGrid) -> bool {
        let (nx, ny, r) = (g.nx, g.ny, g.radius);
        let fits = |c: usize| {
            let (i, j) = (c % nx, c / nx);
            (j.saturating_sub(r)..(j + r + 1).min(ny)).all(|jj| {
                (i.saturating_sub(r)..(i + r + 1).min(nx)).all(|ii| !g.blocked(jj * nx + ii))
            })
        };
        let mut seen = vec![false; nx * ny];
        let mut queue: VecDeque<usize> = g.start.iter().copied().filter(|&s| fits(s)).collect();
        queue.iter().for_each(|&s| seen[s] = true);
        while let Some(c) = queue.pop_front() {
            let (i, j) = (c % nx, c / nx);
            if i >= g.goal_x {
                return true;
            }
            let nbrs = [
                (i + 1 < nx).then(|| c + 1),
                (i > 0).then(|| c - 1),
                (j + 1 < ny).then(|| c + nx),
                (j > 0).then(|| c - nx),
            ];
            for n in nbrs.into_iter().flatten() {
                if !seen[n] && (g.ground[n] - g.ground[c]).abs() <= g.p.max_step as f32 && fits(n) {
                    seen[n] = true;
                    queue.push_back(n);
                }
            }
        }
        false
    }

    #[test]
    fn incremental_counts_and_the_depth_first_search_agree_with_a_fresh_breadth_first_one() {
        let config = Config {
            grid: (6, 4),
            overhangs: None,
            ..Config::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut kept, mut refused) = (0, 0);
        for seed in 0..3 {
            let terrain = generate(&TileLibrary::default(), &config, seed).unwrap();
            let index = SolidIndex::new(&terrain);
            let mut g = ClearanceGrid::new(&terrain, &index, Passability::default());
            assert_eq!(g.path.is_some(), oracle_path_exists(&g));
            let ext = terrain.extent();
            for _ in 0..150 {
                // a random low rectangle somewhere
                let c = Vec2::new(rng.random_range(0.0..ext.x), rng.random_range(0.0..ext.y));
                let h = Vec2::new(rng.random_range(0.1..2.5), rng.random_range(0.1..1.5));
                let low = rng.random_range(-0.5f32..1.5);
                let before = (g.ceiling.clone(), g.blocked_near.clone());
                let exists_before = g.path.is_some();
                let cells = g.cells_under(&rect(c - h, c + h));
                let added = g.try_add(&[(&cells, low)]);
                if added {
                    kept += 1;
                } else {
                    refused += 1;
                    // refusing restores the ceilings and the counts exactly
                    assert!(g.ceiling == before.0 && g.blocked_near == before.1);
                }
                // the counts are the from-scratch counts
                for k in 0..g.nx * g.ny {
                    let (i, j) = (k % g.nx, k / g.nx);
                    let r = g.radius;
                    let n = (j.saturating_sub(r)..(j + r + 1).min(g.ny))
                        .flat_map(|jj| {
                            (i.saturating_sub(r)..(i + r + 1).min(g.nx)).map(move |ii| (ii, jj))
                        })
                        .filter(|&(ii, jj)| g.blocked(jj * g.nx + ii))
                        .count();
                    assert_eq!(g.blocked_near[k] as usize, n, "cell {k}");
                }
                // a path is kept whenever one existed: it still exists, by the oracle
                if exists_before {
                    assert!(g.path.is_some() && oracle_path_exists(&g));
                    // and the path is one: contiguous, fitting, from a start to the goal
                    let p = g.path.as_ref().unwrap();
                    assert!(p[0] % g.nx >= g.goal_x && g.start.contains(p.last().unwrap()));
                    for w in p.windows(2) {
                        let d = w[0].abs_diff(w[1]);
                        assert!(d == 1 || d == g.nx);
                        assert_eq!(g.blocked_near[w[0]], 0);
                    }
                }
            }
        }
        assert!(kept > 50 && refused > 20, "{kept} kept, {refused} refused");
    }

    /// Preparing the draws in batches (in parallel) places the same overhangs as preparing
    /// them one by one, on terrains above and below the batching threshold.
    #[test]
    fn batched_placement_is_the_one_by_one_placement() {
        let library = TileLibrary::default();
        for (seed, grid) in [(1, (24, 16)), (2, (30, 20)), (3, (6, 4))] {
            let config = Config {
                grid,
                overhangs: None,
                ..Config::default()
            };
            let ground = generate(&library, &config, seed).unwrap();
            let cfg = OverhangConfig::default();
            let placed = |batch| {
                let mut t = ground.clone();
                place(&mut t, &cfg, seed, batch).unwrap();
                t
            };
            let one = placed(Some(1));
            assert!(
                one.overhangs().len() > 2,
                "{seed}: {}",
                one.overhangs().len()
            );
            assert!(one.stats.overhangs_rejected > 0);
            for batch in [None, Some(3), Some(8)] {
                let t = placed(batch);
                assert_eq!(t.overhangs(), one.overhangs(), "{seed} {batch:?}");
                assert_eq!(t.solids(), one.solids());
                assert_eq!(t.stats.overhangs_rejected, one.stats.overhangs_rejected);
            }
        }
    }

    /// The banded, parallel ground raster is, bit for bit and on 1 or 2 threads, the raster
    /// of a cell-by-cell pass over every ground solid (the pass this module made before: each
    /// cell's overlap tested and, off a prism's interior, clipped), on rough and stepped
    /// terrains whose extent is not a whole number of bands.
    #[test]
    fn the_banded_ground_raster_is_the_cell_by_cell_one_on_any_thread_count() {
        let library = TileLibrary::default();
        let mut prisms = 0;
        for (seed, grid, tile, res) in [
            (1, (7, 5), 2.0, 0.1),
            (2, (6, 9), 1.5, 0.07),
            (3, (3, 3), 2.0, 0.13),
        ] {
            let config = Config {
                grid,
                tile_size: tile,
                overhangs: None,
                ..Config::default()
            };
            let terrain = generate(&library, &config, seed).unwrap();
            let index = SolidIndex::new(&terrain);
            let ext = terrain.extent();
            let (nx, ny) = ((ext.x / res).ceil() as usize, (ext.y / res).ceil() as usize);
            assert!(ny % RASTER_BAND != 0);
            let mut want = vec![f32::NEG_INFINITY; nx * ny];
            for (solid, bb) in index.ground() {
                let i0 = (bb.min.x / res).floor().max(0.0) as usize;
                let i1 = ((bb.max.x / res).ceil() as usize).min(nx);
                let j0 = (bb.min.y / res).floor().max(0.0) as usize;
                let j1 = ((bb.max.y / res).ceil() as usize).min(ny);
                for j in j0..j1 {
                    for i in i0..i1 {
                        let cmin = Vec2::new(i as f32, j as f32) * res;
                        let cell = rect(cmin, cmin + Vec2::splat(res));
                        let z = match &solid.shape {
                            Shape::Prism { footprint, top, .. } => {
                                prisms += 1;
                                let pl = prism_plane(footprint, top);
                                let inside = cell.iter().all(|&q| contains_convex(footprint, q));
                                let part = if inside {
                                    cell.to_vec()
                                } else {
                                    clip_convex(&cell, footprint)
                                };
                                if !inside && area(&part) <= SLIVER_AREA {
                                    continue;
                                }
                                part.iter()
                                    .map(|q| pl.x * q.x + pl.y * q.y + pl.z)
                                    .fold(f32::NEG_INFINITY, f32::max)
                            }
                            Shape::AxisBox { .. } | Shape::Cuboid { .. } => {
                                let ov = cmin.x < bb.max.x - ON_EDGE
                                    && cmin.x + res > bb.min.x + ON_EDGE
                                    && cmin.y < bb.max.y - ON_EDGE
                                    && cmin.y + res > bb.min.y + ON_EDGE;
                                if !ov {
                                    continue;
                                }
                                bb.max.z
                            }
                            // unchanged by the banding: the same per-cell code
                            Shape::Heightfield(_) => {
                                let mut z = f32::NEG_INFINITY;
                                raster_solid(solid, bb, res, (i..i + 1, j..j + 1), |_, _, h| z = h);
                                z
                            }
                        };
                        want[j * nx + i] = want[j * nx + i].max(z);
                    }
                }
            }
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let got = pool.install(|| ground_raster(&index, nx, ny, res));
                let same = got
                    .iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "seed {seed}, {threads} threads");
            }
        }
        assert!(prisms > 1000, "{prisms} prism cells");
    }
}
