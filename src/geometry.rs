//! Small 2D polygon helpers shared by the stages that reason about footprints: convex hulls,
//! convex clipping and areas, and the named [`tolerance`]s of the geometry code.

use glam::Vec2;

use tolerance::{COINCIDENT, COLLINEAR, ON_EDGE};

/// A side of a grid cell or tile, counter-clockwise from +x. Its [`index`](Side::index) (0 to
/// 3) orders per-side arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// The +x side (east).
    PosX,
    /// The +y side (north).
    PosY,
    /// The −x side (west).
    NegX,
    /// The −y side (south).
    NegY,
}

impl Side {
    /// All four, in index order.
    pub const ALL: [Side; 4] = [Side::PosX, Side::PosY, Side::NegX, Side::NegY];

    /// 0 = +x, 1 = +y, 2 = −x, 3 = −y.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The side facing this one across a shared edge.
    pub fn opposite(self) -> Side {
        Side::ALL[(self.index() + 2) % 4]
    }

    /// The next side counter-clockwise (where this side goes under a 90° rotation).
    pub fn next_ccw(self) -> Side {
        Side::ALL[(self.index() + 1) % 4]
    }
}

/// The tolerances of the geometry code, named by what they decide. Lengths in metres, areas in
/// m², in the `f32` of the solids unless noted.
pub mod tolerance {
    /// Clipped overlap area above which a footprint really lies over a solid (not only along a
    /// shared edge).
    pub const OVERLAP_AREA: f32 = 1e-7;
    /// Clipped area below which a cell or triangle part is a rounding sliver.
    pub const SLIVER_AREA: f32 = 1e-9;
    /// Overlap with the spawn area above which an overhang candidate covers it.
    pub const SPAWN_OVERLAP_AREA: f32 = 1e-6;
    /// Distance outside an edge at which a point still counts as on it (point in polygon,
    /// barycentric weights, box overlaps on a grid).
    pub const ON_EDGE: f32 = 1e-6;
    /// Distance beyond an edge of a convex polygon at which points are certainly apart from
    /// it ([`super::apart`]): a thousand times the rounding of `f32` coordinates on the
    /// largest terrains (about 1e-5 m at 160 m).
    pub const APART: f32 = 1e-2;
    /// Fraction of a cell by which a coordinate is nudged before rounding it to a cell count or
    /// index, so that a value on a cell boundary does not round into the next cell.
    pub const CELL_SNAP: f32 = 1e-4;
    /// Height by which an overhang's bottom may lie under a floor and still hang above it.
    pub const FLOOR_CONTACT: f32 = 1e-4;
    /// Slack on a flatness limit for float noise in the ground heights.
    pub const FLATNESS_SLACK: f32 = 1e-5;
    /// Squared distance under which two hull points are the same point.
    pub const COINCIDENT: f32 = 1e-12;
    /// Cross product under which three hull points are collinear.
    pub const COLLINEAR: f32 = 1e-9;
    /// Magnitude under which a triangle area or a direction component is zero.
    pub const DEGENERATE: f32 = 1e-12;
    /// Slack on a height limit in metres (`f64`, tile data), e.g. `max_riser`.
    pub const HEIGHT_SLACK: f64 = 1e-9;
}

/// Signed area of a polygon (positive when counter-clockwise).
pub fn area(poly: &[Vec2]) -> f32 {
    let n = poly.len();
    (0..n)
        .map(|i| poly[i].perp_dot(poly[(i + 1) % n]))
        .sum::<f32>()
        * 0.5
}

/// Minimum and maximum corner of a set of points.
pub fn bounds<'a>(points: impl IntoIterator<Item = &'a Vec2>) -> (Vec2, Vec2) {
    points.into_iter().fold(
        (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// Convex hull, counter-clockwise, without collinear points (Andrew's monotone chain).
pub fn convex_hull(points: &[Vec2]) -> Vec<Vec2> {
    let mut pts: Vec<Vec2> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup_by(|a, b| (*a - *b).length_squared() < COINCIDENT);
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<Vec2> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= COLLINEAR
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Clips `subject` by the convex counter-clockwise polygon `clip` (Sutherland–Hodgman).
pub fn clip_convex(subject: &[Vec2], clip: &[Vec2]) -> Vec<Vec2> {
    let mut out = subject.to_vec();
    let mut input = Vec::with_capacity(subject.len() + clip.len());
    let n = clip.len();
    for i in 0..n {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        let inside = |p: Vec2| (b - a).perp_dot(p - a) >= 0.0;
        std::mem::swap(&mut out, &mut input);
        out.clear();
        let m = input.len();
        for k in 0..m {
            let (p, q) = (input[k], input[(k + 1) % m]);
            let (ip, iq) = (inside(p), inside(q));
            if ip {
                out.push(p);
            }
            if ip != iq {
                let dp = (b - a).perp_dot(p - a);
                let dq = (b - a).perp_dot(q - a);
                out.push(p + (q - p) * (dp / (dp - dq)));
            }
        }
    }
    out
}

/// Whether all of `points` lie beyond one edge of the convex counter-clockwise polygon `clip`
/// by more than [`tolerance::APART`]. Then [`clip_convex`] of a polygon with these vertices by
/// `clip` is empty, rounding included (every vertex it makes lies between the subject's
/// vertices), and neither it nor its area needs computing.
pub fn apart(points: &[Vec2], clip: &[Vec2]) -> bool {
    let n = clip.len();
    (0..n).any(|i| {
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        let limit = -tolerance::APART * (b - a).length();
        points.iter().all(|&p| (b - a).perp_dot(p - a) < limit)
    })
}

/// The axis-aligned rectangle `[min, max]` as a counter-clockwise polygon.
pub fn rect(min: Vec2, max: Vec2) -> [Vec2; 4] {
    [min, Vec2::new(max.x, min.y), max, Vec2::new(min.x, max.y)]
}

/// Whether `p` lies inside the convex counter-clockwise polygon (boundary included).
pub fn contains_convex(poly: &[Vec2], p: Vec2) -> bool {
    let n = poly.len();
    (0..n).all(|i| (poly[(i + 1) % n] - poly[i]).perp_dot(p - poly[i]) >= -ON_EDGE)
}

/// Coordinates beyond which [`row_spans`] leaves every cell to the exact tests, metres.
const MAX_SPAN_COORDINATE: f64 = 1e6;

/// For the row of square cells `[x, x + res] × [y0, y1]`, `x = i · res` (in `f32`, as
/// `Vec2::new(i as f32, j as f32) * res` and [`rect`] make them), `i` in `cells`: the cells
/// that may not be [`apart`] from `poly` (every other cell of `cells` is: some edge of `poly`
/// has the cell's four corners beyond its limit), and among those the cells whose four
/// corners [`contains_convex`] certainly holds for. Both are ranges within `cells`.
///
/// Both follow from the same per-edge tests as those functions, solved along the row in
/// `f64` with a margin of `|e| · (1e-4 + 1e-6 · D)` for an edge `e`, `D` bounding the
/// coordinates (ten times the rounding of the tests in `f32`), and widened (or narrowed) by
/// one more cell: a cell outside the first range is apart, and a cell in the second has its
/// corners inside, whatever the rounding. Cells in neither need the exact tests. A number
/// that is not finite, or coordinates beyond 1 000 km, give every cell as maybe and none as
/// certain.
pub fn row_spans(
    poly: &[Vec2],
    res: f32,
    (y0, y1): (f32, f32),
    cells: std::ops::Range<usize>,
) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    let none = cells.start..cells.start;
    let r = f64::from(res);
    let (y0, y1) = (f64::from(y0), f64::from(y1));
    // a bound on |corner − vertex|: the largest coordinate either may have, twice
    let far = poly
        .iter()
        .map(|p| f64::from(p.x.abs().max(p.y.abs())))
        .fold(y0.abs().max(y1.abs()), f64::max)
        .max(cells.end as f64 * r + r);
    let d = 2.0 * far + r;
    if d.is_nan() || d > MAX_SPAN_COORDINATE {
        // far beyond any terrain (or not a number): the f32 tests could overflow
        return (cells, none);
    }
    let (mut may, mut inside) = (
        (f64::NEG_INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::INFINITY),
    );
    let n = poly.len();
    for k in 0..n {
        let (a, b) = (poly[k].as_dvec2(), poly[(k + 1) % n].as_dvec2());
        let e = b - a;
        let len = e.length();
        let margin = len * (1e-4 + 1e-6 * d);
        // f(x, y) = e.x (y − a.y) − e.y (x − a.x) at the corners, along the row: c − e.y r i
        let at = |y: f64, off: f64| e.x * (y - a.y) - e.y * (off - a.x);
        let slope = e.y * r;
        // contains_convex at every corner: the least f at least −ON_EDGE, with the margin
        let need = -f64::from(ON_EDGE) + margin;
        let c = at(
            if e.x >= 0.0 { y0 } else { y1 },
            if e.y > 0.0 { r } else { 0.0 },
        );
        // apart along this edge: the greatest f under its limit, with the margin
        let limit = (-f64::from(tolerance::APART) * len).min(-f64::from(ON_EDGE)) - margin;
        let c2 = at(
            if e.x >= 0.0 { y1 } else { y0 },
            if e.y > 0.0 { 0.0 } else { r },
        );
        if ![c, c2, slope, need, limit].iter().all(|v| v.is_finite()) {
            return (cells, none);
        }
        if slope == 0.0 {
            if c2 <= limit {
                // the whole row lies beyond this edge
                return (none.clone(), none);
            }
            if c < need {
                inside = (f64::INFINITY, f64::NEG_INFINITY);
            }
        } else {
            // c − slope · i ≥ need, and c2 − slope · i ≤ limit (apart)
            let (bi, ba) = ((c - need) / slope, (c2 - limit) / slope);
            if slope > 0.0 {
                inside.1 = inside.1.min(bi);
                may.1 = may.1.min(ba);
            } else {
                inside.0 = inside.0.max(bi);
                may.0 = may.0.max(ba);
            }
        }
    }
    let clamp = |lo: f64, hi: f64, within: &std::ops::Range<usize>| {
        let lo = lo.max(within.start as f64);
        let hi = hi.min(within.end as f64 - 1.0);
        if lo <= hi {
            lo as usize..hi as usize + 1
        } else {
            within.start..within.start
        }
    };
    let maybe = clamp(may.0.floor() - 1.0, may.1.ceil() + 1.0, &cells);
    let certain = clamp(inside.0.ceil() + 1.0, inside.1.floor() - 1.0, &maybe);
    (maybe, certain)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_clip_and_area() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(2.0, 2.0),
            Vec2::new(0.0, 2.0),
            Vec2::new(1.0, 0.0),
        ];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!((area(&h) - 4.0).abs() < 1e-6);
        let r = rect(Vec2::new(1.0, 1.0), Vec2::new(3.0, 3.0));
        let c = clip_convex(&h, &r);
        assert!((area(&c) - 1.0).abs() < 1e-6);
        let far = rect(Vec2::new(5.0, 5.0), Vec2::new(6.0, 6.0));
        assert!(area(&clip_convex(&h, &far)).abs() < 1e-9);
        assert!(contains_convex(&h, Vec2::new(1.0, 1.5)));
        assert!(!contains_convex(&h, Vec2::new(2.5, 1.0)));
    }

    /// Whenever [`apart`] says a cell is apart from a convex polygon, clipping it by that
    /// polygon leaves nothing (so skipping the clip changes no result), on cells around random
    /// triangles and rotated rectangles, at coordinates up to 200 m; and it says so for most
    /// cells that are clearly away.
    #[test]
    fn apart_cells_clip_to_nothing() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut apart_n, mut far) = (0, 0);
        for _ in 0..400 {
            let o = Vec2::new(rng.random_range(0.0..200.0), rng.random_range(0.0..200.0));
            let poly: Vec<Vec2> = if rng.random_bool(0.5) {
                convex_hull(
                    &(0..3)
                        .map(|_| {
                            o + Vec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                        })
                        .collect::<Vec<_>>(),
                )
            } else {
                let (h, a) = (
                    Vec2::new(rng.random_range(0.05..2.0), rng.random_range(0.05..2.0)),
                    rng.random_range(0.0..6.3f32),
                );
                rect(-h, h)
                    .iter()
                    .map(|&p| o + Vec2::from_angle(a).rotate(p))
                    .collect()
            };
            if poly.len() < 3 {
                continue;
            }
            for _ in 0..50 {
                let res = rng.random_range(0.02..0.3);
                let cmin = o + Vec2::new(rng.random_range(-2.5..2.5), rng.random_range(-2.5..2.5));
                let cell = rect(cmin, cmin + Vec2::splat(res));
                let clipped = clip_convex(&cell, &poly);
                if apart(&cell, &poly) {
                    apart_n += 1;
                    assert!(clipped.is_empty(), "{cell:?} by {poly:?}: {clipped:?}");
                }
                if clipped.is_empty()
                    && cell
                        .iter()
                        .all(|&c| poly.iter().all(|&p| p.distance(c) > 0.5))
                {
                    far += 1;
                }
            }
        }
        assert!(
            apart_n > 2000 && apart_n >= far,
            "{apart_n} apart, {far} far"
        );
    }

    /// `row_spans` never skips a cell that is not [`apart`] and never takes a cell as inside
    /// whose corners [`contains_convex`] does not all hold for: on random convex polygons and
    /// rotated rectangles, near and far (up to 2 km) from the origin, at several cell sizes,
    /// against both tests on every cell of the rows. It must also skip and take many cells,
    /// or it would be no faster.
    #[test]
    fn row_spans_agree_with_the_cell_tests() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut cells, mut skipped, mut taken) = (0usize, 0usize, 0usize);
        for case in 0..600 {
            let res = [0.1f32, 0.07, 0.13, 0.5][case % 4];
            let far = [0.0f32, 37.0, 160.0, 2000.0][case / 4 % 4];
            let centre = Vec2::new(
                far + rng.random_range(0.0..5.0),
                far * 0.5 + rng.random_range(0.0..5.0),
            );
            let poly: Vec<Vec2> = if case % 3 == 0 {
                // a rotated rectangle, as overhang footprints are
                let (h, a) = (
                    Vec2::new(rng.random_range(0.05..3.0), rng.random_range(0.05..3.0)),
                    rng.random_range(-3.2f32..3.2),
                );
                let (s, c) = a.sin_cos();
                [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|&(x, y)| {
                        let p = Vec2::new(x * h.x, y * h.y);
                        centre + Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
                    })
                    .collect()
            } else {
                let pts: Vec<Vec2> = (0..rng.random_range(3..8))
                    .map(|_| {
                        centre + Vec2::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0))
                    })
                    .collect();
                convex_hull(&pts)
            };
            if poly.len() < 3 {
                continue;
            }
            let (lo, hi) = bounds(&poly);
            let i0 = ((lo.x / res).floor() as usize).saturating_sub(2);
            let i1 = (hi.x / res).ceil() as usize + 2;
            for j in
                ((lo.y / res).floor() as usize).saturating_sub(2)..(hi.y / res).ceil() as usize + 2
            {
                let y0 = (Vec2::new(0.0, j as f32) * res).y;
                let (maybe, inside) = row_spans(&poly, res, (y0, y0 + res), i0..i1);
                assert!(
                    inside.is_empty() || (maybe.start <= inside.start && inside.end <= maybe.end)
                );
                for i in i0..i1 {
                    let cmin = Vec2::new(i as f32, j as f32) * res;
                    let cell = rect(cmin, cmin + Vec2::splat(res));
                    cells += 1;
                    if !maybe.contains(&i) {
                        skipped += 1;
                        assert!(
                            apart(&cell, &poly),
                            "case {case}: cell ({i}, {j}) skipped, not apart"
                        );
                    }
                    if inside.contains(&i) {
                        taken += 1;
                        assert!(
                            cell.iter().all(|&q| contains_convex(&poly, q)),
                            "case {case}: cell ({i}, {j}) taken, not inside"
                        );
                    }
                }
            }
        }
        assert!(
            skipped * 5 > cells && taken * 5 > cells,
            "{cells} cells: {skipped} skipped, {taken} taken"
        );
        // hostile polygons: not finite, past f32's range for products, degenerate
        let v = |x: f32, y: f32| Vec2::new(x, y);
        for poly in [
            vec![v(0.0, 0.0), v(f32::NAN, 0.0), v(1.0, 1.0)],
            vec![v(0.0, 0.0), v(f32::INFINITY, 0.0), v(1.0, 1.0)],
            vec![v(0.0, 0.0), v(3e38, 0.0), v(3e38, 3e38), v(0.0, 3e38)],
            vec![v(0.0, 0.0), v(1e20, 0.0), v(0.0, 1e20)],
            vec![v(1.0, 1.0), v(1.0, 1.0), v(1.0, 1.0)],
            vec![v(0.0, 0.0), v(1.0, 1.0), v(2.0, 2.0)],
            vec![v(2.0, 0.5), v(0.0, 0.5)],
        ] {
            for res in [0.1f32, 0.5] {
                for j in 0..30usize {
                    let y0 = (Vec2::new(0.0, j as f32) * res).y;
                    let (maybe, inside) = row_spans(&poly, res, (y0, y0 + res), 0..30);
                    for i in 0..30usize {
                        let cmin = Vec2::new(i as f32, j as f32) * res;
                        let cell = rect(cmin, cmin + Vec2::splat(res));
                        assert!(
                            maybe.contains(&i) || apart(&cell, &poly),
                            "{poly:?} ({i}, {j})"
                        );
                        assert!(
                            !inside.contains(&i) || cell.iter().all(|&q| contains_convex(&poly, q)),
                            "{poly:?} ({i}, {j})"
                        );
                    }
                }
            }
        }
    }
}
