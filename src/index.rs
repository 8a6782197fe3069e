//! The spatial index over a terrain's solids, and the exact vertical-line query it serves.
//!
//! [`SolidIndex`] buckets every solid by the tiles its bounding box covers. Overhang placement
//! asks it for the ground under a footprint ([`SolidIndex::range_under`], exact for every solid
//! kind), the site search for the ground under a robot's disc, and the maps, the voxel grid and
//! the evaluation world for the solids a vertical line enters ([`SolidIndex::column`], through
//! [`vertical_extent`]).

use glam::{Vec2, Vec3};

use crate::geometry::tolerance::{DEGENERATE, FLOOR_CONTACT, ON_EDGE, OVERLAP_AREA, SLIVER_AREA};
use crate::geometry::{apart, area, bounds, clip_convex, contains_convex, rect};
use crate::solid::{Aabb, Shape, Solid, Tag};
use crate::terrain::Terrain;

/// The closed height interval `[low, high]` where the vertical line through `p` is inside
/// `shape`, or `None` if it misses. Points on the boundary count as inside.
pub fn vertical_extent(shape: &Shape, p: Vec2) -> Option<(f32, f32)> {
    match shape {
        Shape::AxisBox { min, max } => {
            (p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y).then_some((min.z, max.z))
        }
        Shape::Prism {
            footprint,
            top,
            bottom,
        } => {
            // fan triangles from vertex 0; the top is planar, so any triangle holding p gives
            // the exact height by barycentric interpolation
            let a = footprint[0];
            (1..footprint.len() - 1).find_map(|i| {
                let (b, c) = (footprint[i], footprint[i + 1]);
                let w = barycentric(a, b, c, p)?;
                Some((*bottom, w[0] * top[0] + w[1] * top[i] + w[2] * top[i + 1]))
            })
        }
        Shape::Heightfield(hf) => hf.height_at(p).map(|h| (hf.bottom(), h)),
        Shape::Cuboid {
            center,
            half_extents,
            rotation,
        } => {
            // slab test of the line p + t·z in the box frame
            let inv = rotation.inverse();
            let o = inv * (p.extend(0.0) - *center);
            let d = inv * Vec3::Z;
            let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
            for k in 0..3 {
                let (ok, dk, h) = (o[k], d[k], half_extents[k]);
                if dk.abs() < DEGENERATE {
                    if ok.abs() > h {
                        return None;
                    }
                } else {
                    let (t0, t1) = ((-h - ok) / dk, (h - ok) / dk);
                    lo = lo.max(t0.min(t1));
                    hi = hi.min(t0.max(t1));
                }
            }
            (lo <= hi).then_some((lo, hi))
        }
    }
}

/// Barycentric weights of `p` in triangle `abc`, if `p` lies inside it (with a relative
/// tolerance of [`ON_EDGE`] so that points on shared edges are found).
pub(crate) fn barycentric(a: Vec2, b: Vec2, c: Vec2, p: Vec2) -> Option<[f32; 3]> {
    let area = (b - a).perp_dot(c - a);
    if area.abs() < DEGENERATE {
        return None;
    }
    let wa = (b - p).perp_dot(c - p) / area;
    let wb = (c - p).perp_dot(a - p) / area;
    let wc = 1.0 - wa - wb;
    let eps = -ON_EDGE;
    (wa >= eps && wb >= eps && wc >= eps).then_some([wa, wb, wc])
}

/// A uniform 2D bucket grid over a terrain's solids, for vertical-line queries.
#[derive(Debug, Clone)]
pub struct SolidIndex<'a> {
    solids: &'a [Solid],
    cell: f32,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<u32>>,
    /// bounding box per solid, for a cheap rejection before the exact test
    bounds: Vec<Aabb>,
}

/// Most (solid, bucket) entries a [`SolidIndex`] holds: 32 million (128 MB). Where solids
/// spanning many tiles would need more, the buckets grow (2, 4, 8, ... tiles wide) until the
/// entries fit; queries give the same answers at any bucket size.
pub const MAX_INDEX_ENTRIES: usize = 32_000_000;

/// The bucket (of `n` along an axis, each `cell` wide) that holds coordinate `v`, clamped into
/// the grid.
fn bucket(v: f32, cell: f32, n: usize) -> usize {
    ((v / cell).floor().max(0.0) as usize).min(n - 1)
}

impl<'a> SolidIndex<'a> {
    /// Indexes every solid of `terrain` into buckets one tile wide (wider when that would
    /// exceed [`MAX_INDEX_ENTRIES`]).
    pub fn new(terrain: &'a Terrain) -> Self {
        let tile = terrain.grid.tile_size;
        let (w, h) = (terrain.grid.width.max(1), terrain.grid.height.max(1));
        let boxes: Vec<Aabb> = terrain.solids().iter().map(|s| s.shape.aabb()).collect();
        let mut factor = 1usize;
        let (cell, nx, ny) = loop {
            let (cell, nx, ny) = (tile * factor as f32, w.div_ceil(factor), h.div_ceil(factor));
            let clampi = |v: f32, n: usize| bucket(v, cell, n);
            let entries = boxes.iter().fold(0usize, |sum, b| {
                let cols = clampi(b.max.x, nx) - clampi(b.min.x, nx).min(clampi(b.max.x, nx)) + 1;
                let rows = clampi(b.max.y, ny) - clampi(b.min.y, ny).min(clampi(b.max.y, ny)) + 1;
                sum.saturating_add(cols.saturating_mul(rows))
            });
            if entries <= MAX_INDEX_ENTRIES || (nx == 1 && ny == 1) {
                break (cell, nx, ny);
            }
            factor *= 2;
        };
        let mut buckets = vec![Vec::new(); nx * ny];
        let clampi = |v: f32, n: usize| bucket(v, cell, n);
        for (k, b) in boxes.iter().enumerate() {
            for j in clampi(b.min.y, ny)..=clampi(b.max.y, ny) {
                for i in clampi(b.min.x, nx)..=clampi(b.max.x, nx) {
                    buckets[j * nx + i].push(k as u32);
                }
            }
        }
        SolidIndex {
            solids: terrain.solids(),
            cell,
            nx,
            ny,
            buckets,
            bounds: boxes,
        }
    }

    /// Calls `f(tag, low, high)` for every solid that the vertical line through `p` enters.
    pub fn column(&self, p: Vec2, mut f: impl FnMut(Tag, f32, f32)) {
        let clampi = |v: f32, n: usize| bucket(v, self.cell, n);
        let (i, j) = (clampi(p.x, self.nx), clampi(p.y, self.ny));
        for &k in &self.buckets[j * self.nx + i] {
            let b = &self.bounds[k as usize];
            if p.x < b.min.x || p.x > b.max.x || p.y < b.min.y || p.y > b.max.y {
                continue;
            }
            let s = &self.solids[k as usize];
            if let Some((lo, hi)) = vertical_extent(&s.shape, p) {
                f(s.tag, lo, hi);
            }
        }
    }

    /// Top of the ground at `p` (ignoring overhangs), or `None` off the terrain.
    pub fn floor(&self, p: Vec2) -> Option<f32> {
        let mut top: Option<f32> = None;
        self.column(p, |tag, _, hi| {
            if tag == Tag::Ground {
                top = Some(top.map_or(hi, |t| t.max(hi)));
            }
        });
        top
    }

    /// Lowest overhang bottom at or above `floor` at `p`; `+∞` if nothing hangs above.
    pub fn ceiling(&self, p: Vec2, floor: f32) -> f32 {
        let mut c = f32::INFINITY;
        self.column(p, |tag, lo, _| {
            if tag == Tag::Overhang && lo >= floor - FLOOR_CONTACT {
                c = c.min(lo);
            }
        });
        c
    }

    /// The ground solids (with their bounding boxes) in the buckets that `[lo, hi]` touches,
    /// in solid order; a solid spanning several buckets may come more than once.
    pub(crate) fn ground_in(
        &self,
        lo: Vec2,
        hi: Vec2,
    ) -> impl Iterator<Item = (&'a Solid, &Aabb)> + '_ {
        let solids: &'a [Solid] = self.solids;
        self.buckets_over(lo, hi)
            .flatten()
            .map(move |&k| (&solids[k as usize], &self.bounds[k as usize]))
            .filter(|(s, _)| s.tag == Tag::Ground)
    }

    /// The buckets that the rectangle `[lo, hi]` touches, row by row.
    fn buckets_over(&self, lo: Vec2, hi: Vec2) -> impl Iterator<Item = &Vec<u32>> + '_ {
        let clampi = |v: f32, n: usize| bucket(v, self.cell, n);
        let (i0, i1) = (clampi(lo.x, self.nx), clampi(hi.x, self.nx));
        let (j0, j1) = (clampi(lo.y, self.ny), clampi(hi.y, self.ny));
        (j0..=j1).flat_map(move |j| (i0..=i1).map(move |i| &self.buckets[j * self.nx + i]))
    }

    /// Every solid, ground and overhang, whose bounding box meets the rectangle `[lo, hi]`,
    /// with its box: each once, in solid order (for samplers that go solid by solid).
    /// Every solid whose box holds a point `p` of the rectangle is among them, so a query
    /// at `p` over these solids sees what [`SolidIndex::column`] at `p` sees.
    pub fn solids_in(&self, lo: Vec2, hi: Vec2) -> impl Iterator<Item = (&'a Solid, &Aabb)> + '_ {
        let mut ks: Vec<u32> = self.buckets_over(lo, hi).flatten().copied().collect();
        ks.sort_unstable();
        ks.dedup();
        let solids: &'a [Solid] = self.solids;
        ks.into_iter()
            .map(move |k| (&solids[k as usize], &self.bounds[k as usize]))
            .filter(move |(_, b)| {
                b.min.x <= hi.x && b.max.x >= lo.x && b.min.y <= hi.y && b.max.y >= lo.y
            })
    }

    /// Every ground solid of the terrain with its bounding box, in solid order.
    pub(crate) fn ground(&self) -> impl Iterator<Item = (&'a Solid, &Aabb)> + '_ {
        let solids: &'a [Solid] = self.solids;
        solids
            .iter()
            .zip(&self.bounds)
            .filter(|(s, _)| s.tag == Tag::Ground)
    }

    /// Highest ground top over the convex polygon `poly`: bit for bit the high end of
    /// [`SolidIndex::range_under`], found with less clipping. The pieces are taken from the
    /// highest bounding-box top down, and none is clipped once the highest top found so far
    /// is above every remaining piece's box top by more than [`top_slack`] (a piece's clipped
    /// tops exceed its box top by rounding only); a maximum does not depend on the order in
    /// which its values come.
    pub(crate) fn max_under(&self, poly: &[Vec2]) -> Option<f32> {
        let (lo, hi) = bounds(poly);
        let mut pieces: Vec<(&Solid, &Aabb)> = self
            .ground_in(lo, hi)
            .filter(|(_, bb)| overlaps(bb, lo, hi))
            .collect();
        pieces.sort_by(|a, b| b.1.max.z.total_cmp(&a.1.max.z));
        let slack = top_slack(lo, hi);
        let mut best: Option<(f32, f32)> = None;
        for (solid, bb) in pieces {
            if best.is_some_and(|(_, m)| bb.max.z + slack <= m) {
                break;
            }
            piece_range(poly, solid, bb, &mut best, Fold::Max(slack));
        }
        best.map(|r| r.1)
    }

    /// Lowest and highest ground top over the convex polygon `poly`, exact for every solid
    /// kind (the polygon is clipped against each box, prism footprint and heightfield triangle
    /// under it; a planar piece takes its extremes at the clipped vertices). `None` if no
    /// ground lies under it.
    pub fn range_under(&self, poly: &[Vec2]) -> Option<(f32, f32)> {
        self.range_under_within(poly, f32::INFINITY)
    }

    /// [`SolidIndex::range_under`] that stops early once the range grows wider than `limit`:
    /// the exact `(low, high)` (bit for bit the same) while `high − low <= limit`; otherwise
    /// the range of the pieces clipped until it first exceeded `limit` (so still
    /// `high − low > limit`, but a sub-range of the exact one). `None` if no ground lies
    /// under `poly`. The site search's flatness test only needs to know which side of its
    /// limit the range falls, and rough ground exceeds it within the first few triangles.
    pub fn range_under_within(&self, poly: &[Vec2], limit: f32) -> Option<(f32, f32)> {
        // every piece under the polygon, with a check after each (never true for an
        // infinite limit: range_under)
        let (lo, hi) = bounds(poly);
        let mut best: Option<(f32, f32)> = None;
        for (solid, bb) in self.ground_in(lo, hi) {
            if overlaps(bb, lo, hi) && piece_range(poly, solid, bb, &mut best, Fold::Within(limit))
            {
                return best;
            }
        }
        best
    }
}

/// How far, metres, a piece's clipped top over the rectangle `[lo, hi]` may exceed its
/// bounding box's top through `f32` rounding (a prism's or heightfield triangle's plane
/// evaluated at a clipped vertex: a few units of `f32::EPSILON` times the coordinates for
/// slopes up to 1, here a centimetre plus `1e-5` times the largest coordinate, a margin for
/// slopes up to about 20): [`SolidIndex::max_under`] clips no piece whose box top is this far
/// below the highest top found.
fn top_slack(lo: Vec2, hi: Vec2) -> f32 {
    0.01 + 1e-5 * lo.abs().max(hi.abs()).max_element()
}

/// Whether a bounding box overlaps the open rectangle `(lo, hi)` in x and y.
fn overlaps(bb: &Aabb, lo: Vec2, hi: Vec2) -> bool {
    !(bb.max.x <= lo.x || bb.min.x >= hi.x || bb.max.y <= lo.y || bb.min.y >= hi.y)
}

/// What a query folds the ground tops under a polygon into.
#[derive(Clone, Copy)]
enum Fold {
    /// The range, stopping once it is wider than the limit.
    Within(f32),
    /// Only its high end: a value that cannot raise it need not be computed (a heightfield
    /// triangle whose vertices are this slack below it is skipped).
    Max(f32),
}

/// Folds the tops of ground `solid` (bounding box `bb`) over the convex polygon `poly` into
/// the range `best`; true once the range is wider than a [`Fold::Within`] limit (the query
/// stops).
fn piece_range(
    poly: &[Vec2],
    solid: &Solid,
    bb: &Aabb,
    best: &mut Option<(f32, f32)>,
    fold: Fold,
) -> bool {
    let wide = |best: &Option<(f32, f32)>| match fold {
        Fold::Within(limit) => best.is_some_and(|(a, b)| b - a > limit),
        Fold::Max(_) => false,
    };
    // a value inside the range (or, for the maximum, not above it) cannot change it
    let changes = |best: &Option<(f32, f32)>, z: f32| match (fold, *best) {
        (_, None) => true,
        (Fold::Within(_), Some((a, b))) => z < a || z > b,
        (Fold::Max(_), Some((_, b))) => z > b,
    };
    let raise = |best: &mut Option<(f32, f32)>, z: f32| {
        *best = Some(best.map_or((z, z), |(a, b)| (a.min(z), b.max(z))));
    };
    // for the maximum, a heightfield triangle whose vertices are all `slack` below it
    let below = |best: &Option<(f32, f32)>, z: [f32; 3]| match fold {
        Fold::Max(slack) => !changes(best, z[0].max(z[1]).max(z[2]) + slack),
        Fold::Within(_) => false,
    };
    match &solid.shape {
        Shape::AxisBox { .. } | Shape::Cuboid { .. } => {
            // a top already inside the range cannot change it: no clip needed
            if !changes(best, bb.max.z) {
                return false;
            }
            let r = rect(bb.min.truncate(), bb.max.truncate());
            if !apart(poly, &r) && area(&clip_convex(poly, &r)) > OVERLAP_AREA {
                raise(best, bb.max.z);
            }
        }
        Shape::Prism { footprint, top, .. } => {
            if apart(poly, footprint) {
                return false;
            }
            let clipped = clip_convex(poly, footprint);
            if area(&clipped) > OVERLAP_AREA {
                let plane = prism_plane(footprint, top);
                for p in clipped {
                    raise(best, plane.x * p.x + plane.y * p.y + plane.z);
                }
            }
        }
        Shape::Heightfield(hf) => {
            let (min, nx, ny) = (hf.min(), hf.nx(), hf.ny());
            let clipped = clip_convex(poly, &rect(bb.min.truncate(), bb.max.truncate()));
            if area(&clipped) <= OVERLAP_AREA {
                return false;
            }
            let (clo, chi) = bounds(&clipped);
            let cell = hf.cell_size();
            let idx = |x: f32, c: f32, n: usize| ((x / c).floor().max(0.0) as usize).min(n - 1);
            let (i0, i1) = (
                idx(clo.x - min.x, cell.x, nx),
                idx(chi.x - min.x, cell.x, nx),
            );
            let (j0, j1) = (
                idx(clo.y - min.y, cell.y, ny),
                idx(chi.y - min.y, cell.y, ny),
            );
            // the triangles wholly under the polygon first (their vertices are their
            // extremes), then the clipped ones: rough ground is found too wide by the cheap
            // ones, mostly, and the range does not depend on the order
            let mut partial = Vec::new();
            // whether each grid vertex of the cells lies under the polygon, tested once,
            // when first asked (0 not yet, 1 outside, 2 inside)
            let (vi, vj) = (i1 - i0 + 2, j1 - j0 + 2);
            let mut seen = vec![0u8; vi * vj];
            let mut inside = |(a, b): (usize, usize)| {
                let v = &mut seen[(b - j0) * vi + a - i0];
                if *v == 0 {
                    *v = 1 + u8::from(contains_convex(poly, hf.point(a, b)));
                }
                *v == 2
            };
            for j in j0..=j1 {
                for i in i0..=i1 {
                    for tri in hf.cell_triangles(i, j) {
                        let z = tri.map(|(a, b)| hf.height(a, b));
                        if below(best, z) {
                            continue;
                        }
                        if tri.iter().all(|&v| inside(v)) {
                            z.iter().for_each(|&h| raise(best, h));
                            if wide(best) {
                                return true;
                            }
                        } else {
                            partial.push((tri.map(|(a, b)| hf.point(a, b)), z));
                        }
                    }
                }
            }
            for (fp, z) in partial {
                if below(best, z) {
                    continue;
                }
                if !apart(&clipped, &fp) {
                    let part = clip_convex(&clipped, &fp);
                    if area(&part) > SLIVER_AREA {
                        let pl = prism_plane(&fp, &z);
                        for q in part {
                            raise(best, pl.x * q.x + pl.y * q.y + pl.z);
                        }
                    }
                }
                if wide(best) {
                    return true;
                }
            }
        }
    }
    wide(best)
}

/// Plane `z = a x + b y + c` through a prism's top, as `(a, b, c)`.
pub(crate) fn prism_plane(footprint: &[Vec2], top: &[f32]) -> Vec3 {
    let (p0, p1, p2) = (footprint[0], footprint[1], footprint[2]);
    let (e1, e2) = (p1 - p0, p2 - p0);
    let (d1, d2) = (top[1] - top[0], top[2] - top[0]);
    let det = e1.perp_dot(e2);
    let a = (d1 * e2.y - d2 * e1.y) / det;
    let b = (e1.x * d2 - e2.x * d1) / det;
    Vec3::new(a, b, top[0] - a * p0.x - b * p0.y)
}

#[cfg(test)]
mod range_within_tests {
    //! [`SolidIndex::range_under_within`] against [`SolidIndex::range_under`].

    use super::*;
    use crate::config::Config;
    use crate::tiles::TileLibrary;

    #[test]
    fn range_under_within_is_exact_inside_its_limit_and_wide_beyond_it() {
        let library = TileLibrary::default();
        let config = Config {
            grid: (5, 4),
            tile_size: 1.5,
            spawn: None,
            ..Config::default()
        };
        let (mut exact, mut cut) = (0, 0);
        for seed in 0..6 {
            let t = crate::generate::generate(&library, &config, seed).unwrap();
            let index = SolidIndex::new(&t);
            let ext = t.extent();
            for k in 0..150 {
                let p = lattice_point(k, (15, 10), ext);
                let poly: Vec<Vec2> = (0..16)
                    .map(|i| p + Vec2::from_angle(i as f32 * std::f32::consts::TAU / 16.0) * 0.5)
                    .collect();
                let full = index.range_under(&poly);
                for limit in [0.0, 0.02, 0.1] {
                    let got = index.range_under_within(&poly, limit);
                    match (full, got) {
                        (Some((lo, hi)), Some((a, b))) if hi - lo <= limit => {
                            assert_eq!((a, b), (lo, hi));
                            exact += 1;
                        }
                        (Some((lo, hi)), Some((a, b))) => {
                            assert!(b - a > limit && a >= lo && b <= hi, "{p} {limit}");
                            cut += 1;
                        }
                        (f, g) => assert_eq!(f, g),
                    }
                }
            }
        }
        assert!(exact > 0 && cut > 0, "exact {exact}, cut {cut}");
    }

    /// Point `k` of a `cols × rows` lattice spanning `[0, ext]` corner to corner, row by row.
    fn lattice_point(k: usize, (cols, rows): (usize, usize), ext: Vec2) -> Vec2 {
        Vec2::new(
            (k % cols) as f32 / (cols - 1) as f32 * ext.x,
            (k / cols) as f32 / (rows - 1) as f32 * ext.y,
        )
    }

    #[test]
    fn max_under_is_the_high_end_of_range_under_bit_for_bit() {
        let library = TileLibrary::default();
        let (mut some, mut pruned) = (0, 0);
        for seed in 0..6 {
            let config = Config {
                grid: (6, 5),
                tile_size: [1.5, 2.0, 3.0][seed as usize % 3],
                spawn: None,
                ..Config::default()
            };
            let t = crate::generate::generate(&library, &config, seed).unwrap();
            let index = SolidIndex::new(&t);
            let ext = t.extent();
            for k in 0..400 {
                // rotated rectangles from 0.1 m to several tiles, as overhang footprints are
                let c = lattice_point(k, (20, 20), ext);
                let half = Vec2::new(0.05 + (k % 7) as f32 * 0.6, 0.05 + (k % 5) as f32 * 0.9);
                let (s, co) = (k as f32 * 0.37).sin_cos();
                let poly: Vec<Vec2> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|&(a, b)| {
                        let q = Vec2::new(a * half.x, b * half.y);
                        c + Vec2::new(co * q.x - s * q.y, s * q.x + co * q.y)
                    })
                    .collect();
                let want = index.range_under(&poly).map(|r| r.1);
                let got = index.max_under(&poly);
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{poly:?}");
                some += usize::from(got.is_some());
                // the pruning had something to skip: pieces with lower box tops
                let (lo, hi) = bounds(&poly);
                pruned += usize::from(
                    got.is_some_and(|m| index.ground_in(lo, hi).any(|(_, bb)| bb.max.z < m)),
                );
            }
        }
        assert!(
            some > 1000 && pruned > 500,
            "{some} with ground, {pruned} prunable"
        );
    }
}
