//! Fewer, larger boxes for the exporters whose consumers pay per geometry (MJCF): the
//! terrain's axis-aligned ground boxes merged, across tiles, into larger boxes whose union is
//! exactly the union of their sources.
//!
//! Ground boxes are merged by *stacking*: all of them stand on the same bottom (the ground's
//! `ground_bottom`; boxes with another bottom form their own group), so a box of top `t` may
//! reach under any neighbour that is at least as high without changing the union or any
//! surface. Per group, the boxes' x and y edges cut the plane into a grid of cells, each inside
//! one box or outside all; tops are taken in increasing order and, for each, the cells of that
//! top are covered greedily by rectangles of cells whose top is at least as high (from the
//! first uncovered cell in scan order, grown along y then x, or x then y, whichever covers more
//! cells of that top). A merged box is such a rectangle from the bottom up to the top: inside
//! the union of its group (every cell of it lies in a box at least as high, on the same
//! bottom), and together they cover every cell at its own top. Merged boxes may overlap, but
//! only inside the union: every surface point, ray hit from outside and contact is unchanged,
//! and the faces between sources are gone. A group whose cell grid would exceed
//! [`MAX_STACK_CELLS`] is merged as overhang boxes are.
//!
//! Overhang boxes (and such large groups) merge only when they have the same tag, the same
//! bottom and top heights (bit for bit), and share a whole side face: first along x (boxes
//! with the same y extent that touch end to end become strips), then along y (strips with the
//! same x extent that touch side by side); these merged boxes are disjoint. Neither merge is a
//! minimal cover (that is NP-hard for rectilinear regions in general); see [`BoxMerge`]'s
//! counts in the README.
//!
//! Ramp corners, two triangular prisms that split a tile along its diagonal, are written as one
//! heightfield cell with the same surface ([`Written::Field`]): MuJoCo's `mj_ray` falls
//! through the vertical face the two prisms share. So is every ramp, a prism over an
//! axis-aligned rectangle with a planar top: MuJoCo builds the convex hull of every mesh when
//! it compiles a model (about a tenth of a millisecond each), a heightfield cell needs none.
//! Rotated boxes, other prisms and heightfields are left as they are.

use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::solid::{Heightfield, Shape, Solid, Tag};

/// Most cells of one group's stacking grid (distinct x edges × distinct y edges of its boxes):
/// 16 million cells take about 220 MB while the merge runs (13 bytes a cell: its level, its
/// box, whether it is covered, its place in the scan order); larger groups are merged into
/// strips instead (module docs).
pub const MAX_STACK_CELLS: usize = 16 << 20;

/// A box of the merge: its corners and the solids whose top it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedBox {
    /// Tag of every source.
    pub tag: Tag,
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
    /// Indices of the solids whose top face it covers (wholly or in part; they have its
    /// bottom and top), ascending; the first is where it is written.
    pub sources: Vec<usize>,
}

/// The merged axis-aligned boxes of a list of solids.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxMerge {
    /// Ordered by first source.
    boxes: Vec<MergedBox>,
    /// For every solid: the range of `boxes` whose first source it is (empty if none).
    first: Vec<std::ops::Range<usize>>,
    merged: Vec<bool>,
    /// Ramps and ramp corners: solid `k` → the heightfield cell written for it and, for a
    /// corner (`true`), solid `k + 1`.
    fields: std::collections::BTreeMap<usize, (Heightfield, bool)>,
}

/// What a writer puts at a solid's place ([`BoxMerge::at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Written<'a> {
    /// The solid itself.
    Solid,
    /// Merged boxes (the solid is the first source of each; at least one).
    Boxes(&'a [MergedBox]),
    /// One heightfield cell for this prism (a ramp), or this prism and the next (a ramp
    /// corner).
    Field(&'a Heightfield),
    /// Nothing: covered by what other solids' places hold.
    Nothing,
}

impl BoxMerge {
    /// Merges the [`Shape::AxisBox`] solids of `solids` (module docs).
    pub fn new(solids: &[Solid]) -> BoxMerge {
        let axis: Vec<MergedBox> = solids
            .iter()
            .enumerate()
            .filter_map(|(k, s)| match s.shape {
                Shape::AxisBox { min, max } => Some(MergedBox {
                    tag: s.tag,
                    min,
                    max,
                    sources: vec![k],
                }),
                _ => None,
            })
            .collect();
        let (ground, overhangs): (Vec<_>, Vec<_>) =
            axis.into_iter().partition(|b| b.tag == Tag::Ground);
        // ground boxes by bottom (bit for bit, in order of first appearance)
        let mut groups: Vec<(u32, Vec<MergedBox>)> = Vec::new();
        for b in ground {
            let bottom = b.min.z.to_bits();
            match groups.iter_mut().find(|(z, _)| *z == bottom) {
                Some((_, g)) => g.push(b),
                None => groups.push((bottom, vec![b])),
            }
        }
        let mut boxes: Vec<MergedBox> = groups.into_iter().flat_map(|(_, g)| stack(g)).collect();
        boxes.extend(strips(overhangs));
        for b in &mut boxes {
            b.sources.sort_unstable();
            b.sources.dedup();
        }
        // stable: boxes of one first source keep the order they were made in
        boxes.sort_by_key(|b| b.sources[0]);
        let mut first = vec![0..0; solids.len()];
        let mut merged = vec![false; solids.len()];
        for (i, b) in boxes.iter().enumerate() {
            let r = &mut first[b.sources[0]];
            // sorted by first source: this solid's boxes are contiguous
            *r = if r.start == r.end {
                i..i + 1
            } else {
                r.start..i + 1
            };
            for &k in &b.sources {
                merged[k] = true;
            }
        }
        let mut fields = std::collections::BTreeMap::new();
        let mut k = 0;
        while k < solids.len() {
            let pair = solids.get(k + 1).and_then(|b| corner_field(&solids[k], b));
            match pair {
                Some(f) => {
                    fields.insert(k, (f, true));
                    k += 2;
                }
                None => {
                    if let Some(f) = ramp_field(&solids[k]) {
                        fields.insert(k, (f, false));
                    }
                    k += 1;
                }
            }
        }
        BoxMerge {
            boxes,
            first,
            merged,
            fields,
        }
    }

    /// The merged boxes, ordered by their first source.
    pub fn boxes(&self) -> &[MergedBox] {
        &self.boxes
    }

    /// Number of geoms a writer emits: the merged boxes, a heightfield cell per ramp and ramp
    /// corner, and every other solid that is not an axis box.
    pub fn geom_count(&self) -> usize {
        (0..self.first.len())
            .map(|k| match self.at(k) {
                Written::Solid | Written::Field(_) => 1,
                Written::Boxes(b) => b.len(),
                Written::Nothing => 0,
            })
            .sum()
    }

    /// Whether the heightfield cell written at solid `k` ([`Written::Field`]) stands for
    /// solid `k + 1` as well (a ramp corner; a ramp's cell stands for its own prism only).
    pub fn field_pairs_next(&self, k: usize) -> bool {
        self.fields.get(&k).is_some_and(|(_, pair)| *pair)
    }

    /// What to write at solid `k`.
    pub fn at(&self, k: usize) -> Written<'_> {
        if let Some((f, _)) = self.fields.get(&k) {
            return Written::Field(f);
        }
        if k > 0 && self.field_pairs_next(k - 1) {
            return Written::Nothing;
        }
        if !self.merged.get(k).copied().unwrap_or(false) {
            return Written::Solid;
        }
        match self.first.get(k) {
            Some(r) if !r.is_empty() => Written::Boxes(&self.boxes[r.clone()]),
            _ => Written::Nothing,
        }
    }
}

/// No box in this cell of a stacking grid.
const EMPTY: u32 = u32::MAX;

/// Merges boxes of one tag and one bottom by stacking (module docs); each input box has one
/// source.
fn stack(boxes: Vec<MergedBox>) -> Vec<MergedBox> {
    // +0.0 turns -0.0 into 0.0: one edge, not two a zero width apart
    let xs = distinct(boxes.iter().flat_map(|b| [b.min.x + 0.0, b.max.x + 0.0]));
    let ys = distinct(boxes.iter().flat_map(|b| [b.min.y + 0.0, b.max.y + 0.0]));
    let (nx, ny) = (xs.len().saturating_sub(1), ys.len().saturating_sub(1));
    if boxes.len() < 2 || nx.saturating_mul(ny) > MAX_STACK_CELLS {
        return strips(boxes);
    }
    let tops = distinct(boxes.iter().map(|b| b.max.z + 0.0));
    let at = |v: &[f32], x: f32| v.partition_point(|e| e.total_cmp(&(x + 0.0)).is_lt());
    let mut level = vec![EMPTY; nx * ny];
    let mut owner = vec![0u32; nx * ny];
    for (bi, b) in boxes.iter().enumerate() {
        let l = at(&tops, b.max.z) as u32;
        for i in at(&xs, b.min.x)..at(&xs, b.max.x) {
            for j in at(&ys, b.min.y)..at(&ys, b.max.y) {
                level[i * ny + j] = l;
                owner[i * ny + j] = bi as u32;
            }
        }
    }
    // the cells in increasing (level, index) order: a counting sort by level
    let mut next = vec![0usize; tops.len() + 1];
    for &l in level.iter().filter(|&&l| l != EMPTY) {
        next[l as usize + 1] += 1;
    }
    for l in 0..tops.len() {
        next[l + 1] += next[l];
    }
    let mut order = vec![0u32; next[tops.len()]];
    for (c, &l) in level.iter().enumerate().filter(|(_, &l)| l != EMPTY) {
        order[next[l as usize]] = c as u32;
        next[l as usize] += 1;
    }
    let (tag, bottom) = (boxes[0].tag, boxes[0].min.z);
    // Each level's rectangles read the levels and the covered marks of that level's cells
    // only, so the levels are covered independently, in parallel (a mark per cell, set by the
    // one level that owns the cell), and joined in level order.
    let covered: Vec<AtomicBool> = (0..nx * ny).map(|_| AtomicBool::new(false)).collect();
    let mut starts = vec![0usize; tops.len() + 1];
    for (l, s) in starts.iter_mut().enumerate().skip(1) {
        *s = next[l - 1];
    }
    let per_level: Vec<Vec<MergedBox>> = (0..tops.len())
        .into_par_iter()
        .map(|l| {
            let cells = &order[starts[l]..next[l]];
            let l = l as u32;
            let is_covered = |d: usize| covered[d].load(Ordering::Relaxed);
            let mut out = Vec::new();
            for &c in cells {
                let c = c as usize;
                if is_covered(c) {
                    continue;
                }
                let (i, j) = (c / ny, c % ny);
                let ok = |i: usize, j: usize| level[i * ny + j] != EMPTY && level[i * ny + j] >= l;
                let grow = |y_first: bool| {
                    let (mut i1, mut j1) = (i, j);
                    for pass in [y_first, !y_first] {
                        if pass {
                            while j1 + 1 < ny && (i..=i1).all(|a| ok(a, j1 + 1)) {
                                j1 += 1;
                            }
                        } else {
                            while i1 + 1 < nx && (j..=j1).all(|b| ok(i1 + 1, b)) {
                                i1 += 1;
                            }
                        }
                    }
                    let gain = (i..=i1)
                        .flat_map(|a| (j..=j1).map(move |b| a * ny + b))
                        .filter(|&d| level[d] == l && !is_covered(d))
                        .count();
                    (gain, i1, j1)
                };
                let (ga, ia, ja) = grow(true);
                let (gb, ib, jb) = grow(false);
                let (i1, j1) = if gb > ga { (ib, jb) } else { (ia, ja) };
                // each owner's sources once per run of its cells (the caller sorts and dedups)
                let (mut sources, mut last) = (Vec::new(), u32::MAX);
                for a in i..=i1 {
                    for b in j..=j1 {
                        let d = a * ny + b;
                        if level[d] == l {
                            covered[d].store(true, Ordering::Relaxed);
                            if owner[d] != last {
                                last = owner[d];
                                sources.extend_from_slice(&boxes[last as usize].sources);
                            }
                        }
                    }
                }
                out.push(MergedBox {
                    tag,
                    min: Vec3::new(xs[i], ys[j], bottom),
                    max: Vec3::new(xs[i1 + 1], ys[j1 + 1], tops[l as usize]),
                    sources,
                });
            }
            out
        })
        .collect();
    per_level.into_iter().flatten().collect()
}

/// Merges boxes that share whole side faces and agree on tag and heights, along x then y
/// (module docs); the results are disjoint.
fn strips(boxes: Vec<MergedBox>) -> Vec<MergedBox> {
    merge_runs(merge_runs(boxes, Axis::X), Axis::Y)
}

/// A prism over an axis-aligned rectangle whose top is planar (its corners' heights agree with
/// a plane to 1e-6 m: `h00 + h11 = h10 + h01`) as one heightfield cell with the same surface;
/// the cell's diagonal then makes no difference.
fn ramp_field(a: &Solid) -> Option<Heightfield> {
    let Shape::Prism {
        footprint,
        top,
        bottom,
    } = &a.shape
    else {
        return None;
    };
    if footprint.len() != 4 {
        return None;
    }
    let points: Vec<(glam::Vec2, f32)> =
        footprint.iter().copied().zip(top.iter().copied()).collect();
    let c = RectCorners::of(&points)?;
    if c.count != [1; 4] {
        return None;
    }
    let [Some(h00), Some(h10), Some(h01), Some(h11)] = c.heights else {
        return None;
    };
    let twist = (h00 as f64 + h11 as f64) - (h10 as f64 + h01 as f64);
    if twist.abs() > 1e-6 {
        return None;
    }
    c.cell([h00, h10, h01, h11], *bottom, false)
}

/// The corners of the axis-aligned rectangle that some points (xy and height) span: its x and
/// y ranges, each corner's height (corner `(i, j)`, `i`, `j` in 0..2, at `i + 2 j`) and how
/// many points lie on it.
struct RectCorners {
    x: [f32; 2],
    y: [f32; 2],
    heights: [Option<f32>; 4],
    count: [usize; 4],
}

impl RectCorners {
    /// The corners of `points`; `None` unless the points take exactly two x and two y values
    /// and the points on one corner agree on its height (to the bit).
    fn of(points: &[(glam::Vec2, f32)]) -> Option<RectCorners> {
        let xs = distinct(points.iter().map(|(p, _)| p.x));
        let ys = distinct(points.iter().map(|(p, _)| p.y));
        let mut c = RectCorners {
            x: xs.as_slice().try_into().ok()?,
            y: ys.as_slice().try_into().ok()?,
            heights: [None; 4],
            count: [0; 4],
        };
        for (p, z) in points {
            let i = usize::from(p.x == c.x[1]) + 2 * usize::from(p.y == c.y[1]);
            if c.heights[i].is_some_and(|h: f32| h.to_bits() != z.to_bits()) {
                return None;
            }
            c.heights[i] = Some(*z);
            c.count[i] += 1;
        }
        Some(c)
    }

    /// The rectangle as one heightfield cell with corner heights `h` (in corner order) over
    /// `bottom`, its diagonal flipped or not.
    fn cell(&self, h: [f32; 4], bottom: f32, flipped: bool) -> Option<Heightfield> {
        Heightfield::new(
            glam::Vec2::new(self.x[0], self.y[0]),
            glam::Vec2::new(self.x[1], self.y[1]),
            1,
            1,
            h.to_vec(),
            bottom,
            flipped,
        )
        .ok()
    }
}

/// Two consecutive prisms that are the two triangles of a ramp corner (same tag and bottom,
/// footprints splitting an axis-aligned rectangle along a diagonal, equal heights on it) as one
/// heightfield cell with the same surface. MuJoCo's `mj_ray` is wrong for a vertical ray
/// inside the vertical face the two prisms share (it enters through that face and reports a
/// point below the surface); a heightfield cell has no such face. Only the MJCF (and the
/// MjSpec path) write them so: the terrain's solids stay the two prisms.
fn corner_field(a: &Solid, b: &Solid) -> Option<Heightfield> {
    let (
        Shape::Prism {
            footprint: fa,
            top: ta,
            bottom: ba,
        },
        Shape::Prism {
            footprint: fb,
            top: tb,
            bottom: bb,
        },
    ) = (&a.shape, &b.shape)
    else {
        return None;
    };
    if a.tag != b.tag || ba.to_bits() != bb.to_bits() || fa.len() != 3 || fb.len() != 3 {
        return None;
    }
    let points: Vec<(glam::Vec2, f32)> = fa
        .iter()
        .zip(ta)
        .chain(fb.iter().zip(tb))
        .map(|(p, &z)| (*p, z))
        .collect();
    // corner (i, j) of the rectangle: its height, and in how many triangles it is
    let c = RectCorners::of(&points)?;
    let flipped = match c.count {
        [2, 1, 1, 2] => false,
        [1, 2, 2, 1] => true,
        _ => return None,
    };
    c.cell(c.heights.map(|h| h.unwrap_or(f32::NAN)), *ba, flipped)
}

/// The distinct values of `v`, ascending (bit-exact).
fn distinct(v: impl Iterator<Item = f32>) -> Vec<f32> {
    let mut out: Vec<f32> = v.collect();
    out.sort_by(f32::total_cmp);
    out.dedup_by(|a, b| a.to_bits() == b.to_bits());
    out
}

#[derive(Clone, Copy)]
enum Axis {
    X,
    Y,
}

/// Merges boxes that touch along `axis` and agree on everything else (tag, the other two
/// extents, bit for bit).
fn merge_runs(mut boxes: Vec<MergedBox>, axis: Axis) -> Vec<MergedBox> {
    let (a, o) = match axis {
        Axis::X => (0, 1),
        Axis::Y => (1, 0),
    };
    let key = |b: &MergedBox| {
        (
            b.tag == Tag::Overhang,
            b.min.z.to_bits(),
            b.max.z.to_bits(),
            b.min[o].to_bits(),
            b.max[o].to_bits(),
        )
    };
    boxes.sort_by(|p, q| {
        key(p)
            .cmp(&key(q))
            .then(p.min[a].total_cmp(&q.min[a]))
            .then(p.sources[0].cmp(&q.sources[0]))
    });
    let mut out: Vec<MergedBox> = Vec::with_capacity(boxes.len());
    for b in boxes {
        if let Some(last) = out.last_mut() {
            if key(last) == key(&b) && last.max[a].to_bits() == b.min[a].to_bits() {
                last.max[a] = b.max[a];
                last.sources.extend(b.sources);
                continue;
            }
        }
        out.push(b);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate, Config, TileLibrary};

    fn footprint_overlap(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> f64 {
        let lo = a.0.max(b.0).truncate().as_dvec2();
        let hi = a.1.min(b.1).truncate().as_dvec2();
        (hi - lo).max(glam::DVec2::ZERO).element_product()
    }

    fn axis_box(s: &Solid) -> Option<(Vec3, Vec3)> {
        match s.shape {
            Shape::AxisBox { min, max } => Some((min, max)),
            _ => None,
        }
    }

    #[test]
    fn merged_boxes_stay_inside_the_ground_and_cover_every_top() {
        let library = TileLibrary::default();
        for seed in [1, 2, 3] {
            let config = Config {
                grid: (12, 9),
                ..Config::default()
            };
            let terrain = generate(&library, &config, seed).unwrap();
            let solids = terrain.solids();
            let merge = BoxMerge::new(solids);
            let boxes = merge.boxes();
            let axis: Vec<(usize, Vec3, Vec3)> = solids
                .iter()
                .enumerate()
                .filter_map(|(k, s)| axis_box(s).map(|(a, b)| (k, a, b)))
                .collect();
            // stacking beats merging whole faces
            let ground: Vec<MergedBox> = axis
                .iter()
                .filter(|(k, ..)| solids[*k].tag == Tag::Ground)
                .map(|&(k, min, max)| MergedBox {
                    tag: Tag::Ground,
                    min,
                    max,
                    sources: vec![k],
                })
                .collect();
            let merged_ground = boxes.iter().filter(|b| b.tag == Tag::Ground).count();
            let stripped = strips(ground).len();
            assert!(
                merged_ground < stripped,
                "{merged_ground} vs {stripped} strips"
            );
            for b in boxes {
                // its sources: axis boxes of its tag, bottom and top, whose footprint it meets
                for &k in &b.sources {
                    let (min, max) = axis_box(&solids[k]).expect("an axis box");
                    assert_eq!(solids[k].tag, b.tag);
                    assert_eq!(
                        (min.z.to_bits(), max.z.to_bits()),
                        (b.min.z.to_bits(), b.max.z.to_bits())
                    );
                    assert!(footprint_overlap((min, max), (b.min, b.max)) > 0.0);
                }
                // inside the ground: its footprint is covered by boxes of its tag and bottom at
                // least as high (disjoint solids: the overlaps add up to its area)
                let inside: f64 = axis
                    .iter()
                    .filter(|(k, min, max)| {
                        solids[*k].tag == b.tag
                            && min.z.to_bits() == b.min.z.to_bits()
                            && max.z >= b.max.z
                    })
                    .map(|&(_, min, max)| footprint_overlap((min, max), (b.min, b.max)))
                    .sum();
                let area = footprint_overlap((b.min, b.max), (b.min, b.max));
                assert!(
                    (inside - area).abs() <= 1e-6 * area.max(1.0),
                    "{b:?}: {inside} of {area}"
                );
            }
            // every axis solid's top is covered at its own height, and nothing is higher
            for &(k, min, max) in &axis {
                for (u, v) in [(0.1, 0.1), (0.5, 0.5), (0.9, 0.2), (0.3, 0.9), (0.99, 0.99)] {
                    let p = min.truncate() + (max - min).truncate() * glam::Vec2::new(u, v);
                    let top = boxes
                        .iter()
                        .filter(|b| {
                            b.min.truncate().cmple(p).all() && b.max.truncate().cmpge(p).all()
                        })
                        .filter(|b| b.tag == solids[k].tag && b.min.z.to_bits() == min.z.to_bits())
                        .map(|b| b.max.z)
                        .fold(f32::NEG_INFINITY, f32::max);
                    assert_eq!(top, max.z, "solid {k} at {p}");
                }
            }
            // each box is written once, at its first source
            let mut written = 0;
            for (k, s) in solids.iter().enumerate() {
                match merge.at(k) {
                    Written::Boxes(bs) => {
                        assert!(bs.iter().all(|b| b.sources[0] == k));
                        written += bs.len();
                    }
                    Written::Solid => assert!(axis_box(s).is_none(), "solid {k}"),
                    _ => {}
                }
            }
            assert_eq!(written, boxes.len());
            // overhang boxes are merged by whole faces only: disjoint
            let over: Vec<_> = boxes.iter().filter(|b| b.tag == Tag::Overhang).collect();
            for (i, p) in over.iter().enumerate() {
                for q in &over[i + 1..] {
                    let lo = p.min.max(q.min);
                    let hi = p.max.min(q.max);
                    assert!(!(lo.cmplt(hi).all()), "{p:?} overlaps {q:?}");
                }
            }
        }
    }

    #[test]
    fn ground_boxes_stack_under_higher_neighbours_and_overhangs_merge_by_whole_faces() {
        let solid = |tag, min: [f32; 3], max: [f32; 3]| Solid {
            tag,
            shape: Shape::AxisBox {
                min: Vec3::from(min),
                max: Vec3::from(max),
            },
        };
        let ground = |min, max| solid(Tag::Ground, min, max);
        let over = |min, max| solid(Tag::Overhang, min, max);
        let solids = vec![
            ground([0.0, 0.0, -1.0], [1.0, 1.0, 0.0]),
            ground([1.0, 0.0, -1.0], [2.0, 1.0, 0.5]), // a step up: 0 reaches under it
            ground([2.0, 0.0, -1.0], [3.0, 1.0, 0.0]), // so 0 and 2 are one box
            ground([3.0, 0.0, -1.0], [4.0, 1.0, -0.5]), // lower: nothing reaches under it
            ground([4.0, 0.0, -2.0], [5.0, 1.0, 0.0]), // another bottom: alone
            over([0.0, 0.0, 1.0], [1.0, 1.0, 1.2]),
            over([1.0, 0.0, 1.0], [2.0, 1.0, 1.2]), // a whole face: merges with 5
            over([0.0, 1.0, 1.0], [1.0, 3.0, 1.2]), // half a face: alone
        ];
        let merge = BoxMerge::new(&solids);
        let got: Vec<_> = merge
            .boxes()
            .iter()
            .map(|b| (b.min.to_array(), b.max.to_array(), b.sources.clone()))
            .collect();
        assert_eq!(
            got,
            vec![
                ([0.0, 0.0, -1.0], [3.0, 1.0, 0.0], vec![0, 2]),
                ([1.0, 0.0, -1.0], [2.0, 1.0, 0.5], vec![1]),
                ([3.0, 0.0, -1.0], [4.0, 1.0, -0.5], vec![3]),
                ([4.0, 0.0, -2.0], [5.0, 1.0, 0.0], vec![4]),
                ([0.0, 0.0, 1.0], [2.0, 1.0, 1.2], vec![5, 6]),
                ([0.0, 1.0, 1.0], [1.0, 3.0, 1.2], vec![7]),
            ]
        );
        let b = merge.boxes();
        assert_eq!(merge.at(0), Written::Boxes(&b[0..1]));
        assert_eq!(merge.at(2), Written::Nothing);
        assert_eq!(merge.at(6), Written::Nothing);
        assert_eq!(merge.geom_count(), 6);
    }

    #[test]
    fn ramps_and_ramp_corners_become_heightfield_cells_with_the_prisms_surface() {
        use crate::index::vertical_extent;
        let library = TileLibrary::default();
        let (mut found, mut ramps) = (0, 0);
        for seed in 0..4 {
            let config = Config {
                grid: (10, 10),
                overhangs: None,
                ..Config::default()
            };
            let t = generate(&library, &config, seed).unwrap();
            let solids = t.solids();
            let merge = BoxMerge::new(solids);
            for k in 0..solids.len() {
                let Written::Field(f) = merge.at(k) else {
                    continue;
                };
                let sources = if merge.field_pairs_next(k) {
                    found += 1;
                    assert_eq!(merge.at(k + 1), Written::Nothing);
                    &solids[k..k + 2]
                } else {
                    ramps += 1;
                    &solids[k..k + 1]
                };
                assert!(sources
                    .iter()
                    .all(|s| matches!(s.shape, Shape::Prism { .. })));
                let cell = Shape::Heightfield(f.clone());
                // the same top and bottom as the prism holding each sample point
                for a in 0..=8 {
                    for b in 0..=8 {
                        let p = f.min()
                            + (f.max() - f.min()) * glam::Vec2::new(a as f32, b as f32) / 8.0;
                        let want = sources
                            .iter()
                            .filter_map(|s| vertical_extent(&s.shape, p))
                            .map(|(_, hi)| hi)
                            .fold(f32::NEG_INFINITY, f32::max);
                        let (lo, hi) = vertical_extent(&cell, p).unwrap();
                        assert!((hi - want).abs() < 1e-5, "{p}: {hi} vs {want}");
                        assert_eq!(lo, f.bottom());
                    }
                }
            }
        }
        assert!(found > 5, "only {found} ramp corners");
        assert!(ramps > 5, "only {ramps} ramps");
    }
}
