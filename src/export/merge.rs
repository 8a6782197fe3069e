//! Fewer, larger boxes for the exporters whose consumers pay per geometry (MJCF): the
//! terrain's axis-aligned ground boxes merged, across tiles, into larger boxes covering
//! exactly the same volume.
//!
//! Two boxes merge when they have the same tag, the same bottom and top heights (bit for bit),
//! and share a whole side face: first along x (boxes with the same y extent that touch end to
//! end become strips), then along y (strips with the same x extent that touch side by side).
//! Solids never overlap and neighbours share bit-identical faces, so the merged boxes are
//! disjoint and their union is exactly the union of their sources: every surface point, ray
//! hit and contact is unchanged, and the internal faces between sources are gone. The merge is
//! not a minimal cover (that is NP-hard for rectilinear regions in general), but on our
//! terrains it removes most ground boxes (see [`BoxMerge`]'s counts in the README).
//!
//! Ramp corners, two triangular prisms that split a tile along its diagonal, are written as one
//! heightfield cell with the same surface ([`Written::Field`]): MuJoCo's `mj_ray` falls
//! through the vertical face the two prisms share. Rotated boxes, other prisms and
//! heightfields are left as they are.

use glam::Vec3;

use crate::solid::{Heightfield, Shape, Solid, Tag};

/// A box of the merge: its corners and the solids it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedBox {
    /// Tag of every source.
    pub tag: Tag,
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
    /// Indices of the solids it covers, ascending; the first is where it is written.
    pub sources: Vec<usize>,
}

/// The merged axis-aligned boxes of a list of solids.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxMerge {
    boxes: Vec<MergedBox>,
    /// For every solid: `Some(b)` if it is the first source of merged box `b`, `None`
    /// otherwise (not an axis box, or covered by a box written at an earlier solid).
    first: Vec<Option<usize>>,
    merged: Vec<bool>,
    /// Ramp corners: solid `k` → the heightfield cell written for it and solid `k + 1`.
    fields: std::collections::BTreeMap<usize, Heightfield>,
}

/// What a writer puts at a solid's place ([`BoxMerge::at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Written<'a> {
    /// The solid itself.
    Solid,
    /// A merged box (the solid is its first source).
    Box(&'a MergedBox),
    /// One heightfield cell for this prism and the next (a ramp corner).
    Field(&'a Heightfield),
    /// Nothing: covered by what an earlier solid's place holds.
    Nothing,
}

impl BoxMerge {
    /// Merges the [`Shape::AxisBox`] solids of `solids`.
    pub fn new(solids: &[Solid]) -> BoxMerge {
        let mut strips: Vec<MergedBox> = solids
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
        // along x: same tag, z range and y range, touching end to end
        strips = merge_runs(strips, Axis::X);
        // along y: same tag, z range and x range, touching side by side
        let mut boxes = merge_runs(strips, Axis::Y);
        for b in &mut boxes {
            b.sources.sort_unstable();
        }
        boxes.sort_by_key(|b| b.sources[0]);
        let mut first = vec![None; solids.len()];
        let mut merged = vec![false; solids.len()];
        for (i, b) in boxes.iter().enumerate() {
            first[b.sources[0]] = Some(i);
            for &k in &b.sources {
                merged[k] = true;
            }
        }
        let mut fields = std::collections::BTreeMap::new();
        let mut k = 0;
        while k + 1 < solids.len() {
            match corner_field(&solids[k], &solids[k + 1]) {
                Some(f) => {
                    fields.insert(k, f);
                    k += 2;
                }
                None => k += 1,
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

    /// Number of geoms a writer emits: one per solid, less the solids covered by a box
    /// written at an earlier one and the second prisms of ramp corners.
    pub fn geom_count(&self) -> usize {
        self.first.len()
            - self
                .boxes
                .iter()
                .map(|b| b.sources.len() - 1)
                .sum::<usize>()
            - self.fields.len()
    }

    /// What to write at solid `k`.
    pub fn at(&self, k: usize) -> Written<'_> {
        if let Some(f) = self.fields.get(&k) {
            return Written::Field(f);
        }
        if k > 0 && self.fields.contains_key(&(k - 1)) {
            return Written::Nothing;
        }
        if !self.merged.get(k).copied().unwrap_or(false) {
            return Written::Solid;
        }
        self.first[k].map_or(Written::Nothing, |b| Written::Box(&self.boxes[b]))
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
    let xs = distinct(points.iter().map(|(p, _)| p.x));
    let ys = distinct(points.iter().map(|(p, _)| p.y));
    let [x0, x1]: [f32; 2] = xs.as_slice().try_into().ok()?;
    let [y0, y1]: [f32; 2] = ys.as_slice().try_into().ok()?;
    // corner (i, j) of the rectangle: its height, and in how many triangles it is
    let mut heights = [None::<f32>; 4];
    let mut count = [0usize; 4];
    for (p, z) in &points {
        let i = usize::from(p.x == x1) + 2 * usize::from(p.y == y1);
        if heights[i].is_some_and(|h: f32| h.to_bits() != z.to_bits()) {
            return None;
        }
        heights[i] = Some(*z);
        count[i] += 1;
    }
    let flipped = match count {
        [2, 1, 1, 2] => false,
        [1, 2, 2, 1] => true,
        _ => return None,
    };
    let h = heights.map(|h| h.unwrap_or(f32::NAN));
    Heightfield::new(
        glam::Vec2::new(x0, y0),
        glam::Vec2::new(x1, y1),
        1,
        1,
        h.to_vec(),
        *ba,
        flipped,
    )
    .ok()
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

    fn volume(min: Vec3, max: Vec3) -> f64 {
        (max.as_dvec3() - min.as_dvec3()).element_product()
    }

    #[test]
    fn merged_boxes_cover_exactly_their_sources_and_are_disjoint() {
        let library = TileLibrary::default();
        for seed in [1, 2, 3] {
            let config = Config {
                grid: (12, 9),
                ..Config::default()
            };
            let terrain = generate(&library, &config, seed).unwrap();
            let solids = terrain.solids();
            let merge = BoxMerge::new(solids);
            let axis = solids
                .iter()
                .filter(|s| matches!(s.shape, Shape::AxisBox { .. }))
                .count();
            assert!(
                merge.boxes().len() < axis,
                "{} of {axis}",
                merge.boxes().len()
            );
            let mut seen = vec![0u32; solids.len()];
            for b in merge.boxes() {
                let mut sum = 0.0;
                for &k in &b.sources {
                    seen[k] += 1;
                    let Shape::AxisBox { min, max } = solids[k].shape else {
                        panic!("solid {k} is not an axis box");
                    };
                    assert_eq!(solids[k].tag, b.tag);
                    assert!(min.cmpge(b.min).all() && max.cmple(b.max).all());
                    assert_eq!((min.z, max.z), (b.min.z, b.max.z));
                    sum += volume(min, max);
                }
                // sources inside it, disjoint (solids never overlap): equal volume means
                // they fill it
                let v = volume(b.min, b.max);
                assert!((sum - v).abs() <= 1e-9 * v.max(1.0), "{sum} vs {v}");
            }
            for (k, s) in solids.iter().enumerate() {
                let axis_box = matches!(s.shape, Shape::AxisBox { .. });
                assert_eq!(seen[k], u32::from(axis_box), "solid {k}");
                if axis_box {
                    assert!(matches!(merge.at(k), Written::Box(_) | Written::Nothing));
                }
            }
            // merged boxes are disjoint: no two overlap with positive volume
            let boxes = merge.boxes();
            for (i, p) in boxes.iter().enumerate() {
                for q in &boxes[i + 1..] {
                    let lo = p.min.max(q.min);
                    let hi = p.max.min(q.max);
                    assert!(!(lo.cmplt(hi).all()), "{p:?} overlaps {q:?}");
                }
            }
        }
    }

    #[test]
    fn boxes_merge_only_when_they_share_a_whole_face() {
        let ground = |min: [f32; 3], max: [f32; 3]| Solid {
            tag: Tag::Ground,
            shape: Shape::AxisBox {
                min: Vec3::from(min),
                max: Vec3::from(max),
            },
        };
        let solids = vec![
            ground([0.0, 0.0, -1.0], [1.0, 1.0, 0.0]),
            ground([1.0, 0.0, -1.0], [2.0, 1.0, 0.0]), // merges with 0 along x
            ground([0.0, 1.0, -1.0], [2.0, 2.0, 0.0]), // then with the strip along y
            ground([2.0, 0.0, -1.0], [3.0, 1.0, 0.5]), // other top: alone
            ground([0.0, 2.0, -1.0], [1.0, 3.0, 0.0]), // half a face only: alone
        ];
        let merge = BoxMerge::new(&solids);
        let boxes = merge.boxes();
        assert_eq!(boxes.len(), 3);
        assert_eq!(boxes[0].sources, vec![0, 1, 2]);
        assert_eq!(
            (boxes[0].min, boxes[0].max),
            (Vec3::new(0.0, 0.0, -1.0), Vec3::new(2.0, 2.0, 0.0))
        );
        assert_eq!(boxes[1].sources, vec![3]);
        assert_eq!(boxes[2].sources, vec![4]);
        assert_eq!(merge.at(0), Written::Box(&boxes[0]));
        assert_eq!(merge.at(1), Written::Nothing);
        assert_eq!(merge.at(4), Written::Box(&boxes[2]));
    }

    #[test]
    fn ramp_corners_become_heightfield_cells_with_the_prisms_surface() {
        use crate::index::vertical_extent;
        let library = TileLibrary::default();
        let mut found = 0;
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
                found += 1;
                assert_eq!(merge.at(k + 1), Written::Nothing);
                let cell = Shape::Heightfield(f.clone());
                // the same top and bottom as the prism holding each sample point
                for a in 0..=8 {
                    for b in 0..=8 {
                        let p = f.min()
                            + (f.max() - f.min()) * glam::Vec2::new(a as f32, b as f32) / 8.0;
                        let want = [&solids[k].shape, &solids[k + 1].shape]
                            .iter()
                            .filter_map(|s| vertical_extent(s, p))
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
    }
}
