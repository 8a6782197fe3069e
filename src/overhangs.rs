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

use std::collections::VecDeque;

use glam::{Quat, Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::shape::Cuboid;
use rand::Rng;

use crate::config::{OverhangConfig, Passability};
use crate::geometry::{area, bounds, clip_convex, contains_convex, convex_hull, rect};
use crate::rng;
use crate::solid::{cell_triangles, grid_point, Aabb, Shape, Solid, Tag};
use crate::terrain::{Overhang, OverhangKind, Terrain};

/// Ground solids bucketed by tile, for footprint queries.
pub(crate) struct GroundIndex<'a> {
    solids: Vec<(&'a Solid, Aabb)>,
    /// per tile: indices into `solids`
    buckets: Vec<Vec<u32>>,
    width: usize,
    height: usize,
    tile: f32,
}

impl<'a> GroundIndex<'a> {
    pub(crate) fn new(terrain: &'a Terrain) -> Self {
        let (width, height, tile) = (
            terrain.grid.width,
            terrain.grid.height,
            terrain.grid.tile_size,
        );
        let solids: Vec<_> = terrain
            .solids_tagged(Tag::Ground)
            .map(|s| (s, s.shape.aabb()))
            .collect();
        let mut buckets = vec![Vec::new(); width * height];
        for (k, (_, b)) in solids.iter().enumerate() {
            let c = (b.min.truncate() + b.max.truncate()) * 0.5 / tile;
            let (i, j) = (
                (c.x.max(0.0) as usize).min(width - 1),
                (c.y.max(0.0) as usize).min(height - 1),
            );
            buckets[j * width + i].push(k as u32);
        }
        GroundIndex {
            solids,
            buckets,
            width,
            height,
            tile,
        }
    }

    fn candidates(&self, lo: Vec2, hi: Vec2) -> impl Iterator<Item = &(&'a Solid, Aabb)> + '_ {
        let cell = |x: f32, n: usize| ((x / self.tile).floor().max(0.0) as usize).min(n - 1);
        let (i0, i1) = (cell(lo.x, self.width), cell(hi.x, self.width));
        let (j0, j1) = (cell(lo.y, self.height), cell(hi.y, self.height));
        (j0..=j1).flat_map(move |j| {
            (i0..=i1).flat_map(move |i| {
                self.buckets[j * self.width + i]
                    .iter()
                    .map(|&k| &self.solids[k as usize])
            })
        })
    }

    /// Highest ground top over the convex polygon `poly` (see [`GroundIndex::range_under`]).
    fn max_under(&self, poly: &[Vec2]) -> Option<f32> {
        self.range_under(poly).map(|r| r.1)
    }

    /// Lowest and highest ground top over the convex polygon `poly`, exact for every solid
    /// kind (the polygon is clipped against each box, prism footprint and heightfield triangle
    /// under it; a planar piece takes its extremes at the clipped vertices). `None` if no
    /// ground lies under it.
    pub(crate) fn range_under(&self, poly: &[Vec2]) -> Option<(f32, f32)> {
        let (lo, hi) = bounds(poly);
        let mut best: Option<(f32, f32)> = None;
        let mut raise = |z: f32| best = Some(best.map_or((z, z), |(a, b)| (a.min(z), b.max(z))));
        for (solid, bb) in self.candidates(lo, hi) {
            if bb.max.x <= lo.x || bb.min.x >= hi.x || bb.max.y <= lo.y || bb.min.y >= hi.y {
                continue;
            }
            match &solid.shape {
                Shape::AxisBox { .. } | Shape::Cuboid { .. } => {
                    let clipped = clip_convex(poly, &rect(bb.min.truncate(), bb.max.truncate()));
                    if area(&clipped) > 1e-7 {
                        raise(bb.max.z);
                    }
                }
                Shape::Prism { footprint, top, .. } => {
                    let clipped = clip_convex(poly, footprint);
                    if area(&clipped) > 1e-7 {
                        let plane = prism_plane(footprint, top);
                        for p in clipped {
                            raise(plane.x * p.x + plane.y * p.y + plane.z);
                        }
                    }
                }
                Shape::Heightfield {
                    min,
                    max,
                    nx,
                    ny,
                    heights,
                    flipped,
                    ..
                } => {
                    let clipped = clip_convex(poly, &rect(bb.min.truncate(), bb.max.truncate()));
                    if area(&clipped) <= 1e-7 {
                        continue;
                    }
                    let (clo, chi) = bounds(&clipped);
                    let cell = (*max - *min) / Vec2::new(*nx as f32, *ny as f32);
                    let idx =
                        |x: f32, c: f32, n: usize| ((x / c).floor().max(0.0) as usize).min(n - 1);
                    let (i0, i1) = (
                        idx(clo.x - min.x, cell.x, *nx),
                        idx(chi.x - min.x, cell.x, *nx),
                    );
                    let (j0, j1) = (
                        idx(clo.y - min.y, cell.y, *ny),
                        idx(chi.y - min.y, cell.y, *ny),
                    );
                    for j in j0..=j1 {
                        for i in i0..=i1 {
                            for tri in cell_triangles(i, j, *flipped) {
                                let fp = tri.map(|(a, b)| grid_point(*min, *max, *nx, *ny, a, b));
                                let z = tri.map(|(a, b)| heights[b * (nx + 1) + a]);
                                if fp.iter().all(|&q| contains_convex(poly, q)) {
                                    // wholly under the footprint: its highest point is a vertex
                                    z.iter().for_each(|&h| raise(h));
                                    continue;
                                }
                                let part = clip_convex(&clipped, &fp);
                                if area(&part) > 1e-9 {
                                    let pl = prism_plane(&fp, &z);
                                    for q in part {
                                        raise(pl.x * q.x + pl.y * q.y + pl.z);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        best
    }
}

/// Plane `z = a x + b y + c` through a prism's top, as `(a, b, c)`.
fn prism_plane(footprint: &[Vec2], top: &[f32]) -> Vec3 {
    let (p0, p1, p2) = (footprint[0], footprint[1], footprint[2]);
    let (e1, e2) = (p1 - p0, p2 - p0);
    let (d1, d2) = (top[1] - top[0], top[2] - top[0]);
    let det = e1.perp_dot(e2);
    let a = (d1 * e2.y - d2 * e1.y) / det;
    let b = (e1.x * d2 - e2.x * d1) / det;
    Vec3::new(a, b, top[0] - a * p0.x - b * p0.y)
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
pub fn add_overhangs(terrain: &mut Terrain, cfg: &OverhangConfig, seed: u64) {
    let extent = terrain.extent();
    let target = (cfg.density * (extent.x * extent.y) as f64 / 100.0).round() as usize;
    let mut rng = rng::stream(seed, &[rng::tag::OVERHANGS]);
    let index = GroundIndex::new(terrain);
    let mut clear = cfg
        .passability
        .map(|p| ClearanceGrid::new(terrain, &index, p));
    let ground_passable = clear.as_ref().map(|c| c.path.is_some());
    let mut placed = Placed { boxes: Vec::new() };
    let mut accepted: Vec<Overhang> = Vec::new();
    let mut rejected = 0;
    let spawn = terrain.spawn;
    let gap = cfg.gap as f32;
    for _ in 0..target {
        for _try in 0..cfg.tries.max(1) {
            let group = draw(&mut rng, cfg, extent);
            // lift each box above the ground under its own footprint
            let mut lifted = Vec::new();
            let mut pending = Placed { boxes: Vec::new() };
            let mut ok = true;
            for c in &group {
                let fp = c.footprint();
                let inside = fp
                    .iter()
                    .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= extent.x && p.y <= extent.y);
                let over_spawn = area(&clip_convex(&fp, &rect(spawn[0], spawn[1]))) > 1e-6;
                let ground = if inside && !over_spawn {
                    index.max_under(&fp)
                } else {
                    None
                };
                let Some(g) = ground else {
                    ok = false;
                    break;
                };
                let z = g + c.clearance + c.depth_below_center();
                let center = c.xy.extend(z);
                if placed.collides(center, c.half(), c.rotation, gap)
                    || pending.collides(center, c.half(), c.rotation, gap)
                {
                    ok = false;
                    break;
                }
                pending.add(center, c.half(), c.rotation, gap);
                lifted.push((c, center, fp));
            }
            if !ok {
                rejected += 1;
                continue;
            }
            if let Some(grid) = clear.as_mut() {
                let lows: Vec<(Vec<Vec2>, f32)> = lifted
                    .iter()
                    .map(|(c, center, fp)| (fp.clone(), center.z - c.depth_below_center()))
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
    for o in &mut accepted {
        o.solid = terrain.solids.len();
        terrain.solids.push(Solid {
            tag: Tag::Overhang,
            shape: o.shape(),
        });
    }
    terrain.overhangs = accepted;
    terrain.stats.overhangs_rejected = rejected;
    terrain.stats.ground_passable = ground_passable;
}

/// Whether a robot described by `p` can go from the spawn area to the far (+x) tile column of
/// the finished terrain, ground and overhangs together. Placement keeps this true whenever the
/// ground alone allows it; this function checks a terrain after the fact.
pub fn crossable(terrain: &Terrain, p: &Passability) -> bool {
    let index = GroundIndex::new(terrain);
    let mut grid = ClearanceGrid::new(terrain, &index, *p);
    for o in &terrain.overhangs {
        let c = Candidate {
            kind: o.kind,
            xy: o.center.truncate(),
            size: o.size,
            rotation: o.rotation,
            rpy: o.rpy,
            clearance: o.clearance,
        };
        let low = o.center.z - c.depth_below_center();
        for cell in grid.cells_under(&c.footprint()) {
            grid.ceiling[cell] = grid.ceiling[cell].min(low);
        }
    }
    grid.find_path(&grid.ceiling).is_some()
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
    /// cells within `radius` of the current path
    near_path: Vec<bool>,
    path: Option<Vec<usize>>,
}

impl ClearanceGrid {
    fn new(terrain: &Terrain, index: &GroundIndex, p: Passability) -> Self {
        let ext = terrain.extent();
        let res = p.resolution as f32;
        let (nx, ny) = ((ext.x / res).ceil() as usize, (ext.y / res).ceil() as usize);
        let mut ground = vec![f32::NEG_INFINITY; nx * ny];
        for (solid, bb) in &index.solids {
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
                            let pl = prism_plane(footprint, top);
                            let plane = |q: &Vec2| pl.x * q.x + pl.y * q.y + pl.z;
                            if cell.iter().all(|&q| contains_convex(footprint, q)) {
                                cell.iter().map(plane).fold(f32::NEG_INFINITY, f32::max)
                            } else {
                                let clipped = clip_convex(&cell, footprint);
                                if area(&clipped) <= 1e-9 {
                                    continue;
                                }
                                clipped.iter().map(plane).fold(f32::NEG_INFINITY, f32::max)
                            }
                        }
                        Shape::AxisBox { .. } | Shape::Cuboid { .. } => {
                            let ov = cmin.x < bb.max.x - 1e-6
                                && cmin.x + res > bb.min.x + 1e-6
                                && cmin.y < bb.max.y - 1e-6
                                && cmin.y + res > bb.min.y + 1e-6;
                            if !ov {
                                continue;
                            }
                            bb.max.z
                        }
                        Shape::Heightfield {
                            min,
                            max,
                            nx: hx,
                            ny: hy,
                            heights,
                            ..
                        } => {
                            // highest vertex of the heightfield cells overlapping this cell:
                            // exact when the grids align, an upper bound otherwise
                            let size = (*max - *min) / Vec2::new(*hx as f32, *hy as f32);
                            let lo = ((cmin - *min) / size + Vec2::splat(1e-4))
                                .floor()
                                .max(Vec2::ZERO);
                            let hi = ((cmin + Vec2::splat(res) - *min) / size - Vec2::splat(1e-4))
                                .ceil();
                            let (i0, j0) = ((lo.x as usize).min(*hx), (lo.y as usize).min(*hy));
                            let (i1, j1) = (
                                (hi.x.max(0.0) as usize).min(*hx),
                                (hi.y.max(0.0) as usize).min(*hy),
                            );
                            let mut z = f32::NEG_INFINITY;
                            for vj in j0..=j1 {
                                for vi in i0..=i1 {
                                    z = z.max(heights[vj * (hx + 1) + vi]);
                                }
                            }
                            z
                        }
                    };
                    let g = &mut ground[j * nx + i];
                    *g = g.max(z);
                }
            }
        }
        let cell_of = |v: Vec2| {
            (
                ((v.x / res) as usize).min(nx - 1),
                ((v.y / res) as usize).min(ny - 1),
            )
        };
        let (s0, s1) = (
            cell_of(terrain.spawn[0]),
            cell_of(terrain.spawn[1] - Vec2::splat(1e-4)),
        );
        let start = (s0.1..=s1.1)
            .flat_map(|j| (s0.0..=s1.0).map(move |i| j * nx + i))
            .collect();
        let goal_x = nx.saturating_sub((terrain.grid.tile_size / res).round() as usize);
        let radius = ((p.width as f32 * 0.5) / res).ceil() as usize;
        let mut g = ClearanceGrid {
            p,
            nx,
            ny,
            ground,
            ceiling: vec![f32::INFINITY; nx * ny],
            start,
            goal_x,
            radius,
            near_path: vec![false; nx * ny],
            path: None,
        };
        g.path = g.find_path(&g.ceiling);
        g.mark_path();
        g
    }

    fn mark_path(&mut self) {
        self.near_path.iter_mut().for_each(|b| *b = false);
        let Some(path) = &self.path else { return };
        let r = self.radius as isize;
        for &c in path {
            let (x, y) = ((c % self.nx) as isize, (c / self.nx) as isize);
            for dy in -r..=r {
                for dx in -r..=r {
                    let (i, j) = (x + dx, y + dy);
                    if i >= 0 && j >= 0 && (i as usize) < self.nx && (j as usize) < self.ny {
                        self.near_path[j as usize * self.nx + i as usize] = true;
                    }
                }
            }
        }
    }

    /// BFS over cells where the robot fits (with its width), stepping at most `max_step`.
    fn find_path(&self, ceiling: &[f32]) -> Option<Vec<usize>> {
        let (nx, ny) = (self.nx, self.ny);
        let need = self.p.clearance as f32;
        // prefix sums of blocked cells for the width test
        let mut pre = vec![0u32; (nx + 1) * (ny + 1)];
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                let blocked = (ceiling[k] - self.ground[k] < need) as u32;
                pre[(j + 1) * (nx + 1) + i + 1] =
                    blocked + pre[j * (nx + 1) + i + 1] + pre[(j + 1) * (nx + 1) + i]
                        - pre[j * (nx + 1) + i];
            }
        }
        let r = self.radius;
        let fits = |i: usize, j: usize| {
            let (i0, j0) = (i.saturating_sub(r), j.saturating_sub(r));
            let (i1, j1) = ((i + r + 1).min(nx), (j + r + 1).min(ny));
            pre[j1 * (nx + 1) + i1] + pre[j0 * (nx + 1) + i0]
                == pre[j0 * (nx + 1) + i1] + pre[j1 * (nx + 1) + i0]
        };
        let mut parent = vec![u32::MAX; nx * ny];
        let mut queue = VecDeque::new();
        for &s in &self.start {
            if fits(s % nx, s / nx) && parent[s] == u32::MAX {
                parent[s] = s as u32;
                queue.push_back(s);
            }
        }
        let max_step = self.p.max_step as f32;
        while let Some(c) = queue.pop_front() {
            let (i, j) = (c % nx, c / nx);
            if i >= self.goal_x {
                let mut path = vec![c];
                let mut k = c;
                while parent[k] as usize != k {
                    k = parent[k] as usize;
                    path.push(k);
                }
                return Some(path);
            }
            let nbrs = [
                (i + 1 < nx).then(|| c + 1),
                (i > 0).then(|| c - 1),
                (j + 1 < ny).then(|| c + nx),
                (j > 0).then(|| c - nx),
            ];
            for n in nbrs.into_iter().flatten() {
                if parent[n] == u32::MAX
                    && (self.ground[n] - self.ground[c]).abs() <= max_step
                    && fits(n % nx, n / nx)
                {
                    parent[n] = c as u32;
                    queue.push_back(n);
                }
            }
        }
        None
    }

    /// Cells whose centre lies under the polygon, with the overhang's lowest height.
    fn cells_under(&self, poly: &[Vec2]) -> Vec<usize> {
        let res = self.p.resolution as f32;
        let (lo, hi) = bounds(poly);
        let i0 = (lo.x / res).floor().max(0.0) as usize;
        let i1 = ((hi.x / res).ceil() as usize).min(self.nx);
        let j0 = (lo.y / res).floor().max(0.0) as usize;
        let j1 = ((hi.y / res).ceil() as usize).min(self.ny);
        let mut out = Vec::new();
        for j in j0..j1 {
            for i in i0..i1 {
                // conservative: a cell counts if any part of it lies under the polygon
                let cmin = Vec2::new(i as f32, j as f32) * res;
                let cell = rect(cmin, cmin + Vec2::splat(res));
                if contains_convex(poly, cmin + Vec2::splat(res * 0.5))
                    || area(&clip_convex(&cell, poly)) > 1e-9
                {
                    out.push(j * self.nx + i);
                }
            }
        }
        out
    }

    /// Adds the overhangs (footprint, lowest height) if the robot can still cross; returns
    /// whether they were added.
    fn try_add(&mut self, lows: &[(Vec<Vec2>, f32)]) -> bool {
        let need = self.p.clearance as f32;
        let mut changes = Vec::new();
        for (fp, low) in lows {
            for c in self.cells_under(fp) {
                if *low < self.ceiling[c] {
                    changes.push((c, *low));
                }
            }
        }
        let hits_path = changes
            .iter()
            .any(|&(c, low)| low - self.ground[c] < need && self.near_path[c]);
        if self.path.is_some() && hits_path {
            let mut trial = self.ceiling.clone();
            for &(c, low) in &changes {
                trial[c] = trial[c].min(low);
            }
            match self.find_path(&trial) {
                Some(p) => {
                    self.ceiling = trial;
                    self.path = Some(p);
                    self.mark_path();
                    true
                }
                None => false,
            }
        } else {
            for (c, low) in changes {
                self.ceiling[c] = self.ceiling[c].min(low);
            }
            true
        }
    }
}
