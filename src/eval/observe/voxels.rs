//! The occupancy voxel grid in the robot's yaw-aligned frame, sampled exactly from the solids.
//!
//! **Frame.** The grid lives in the robot's yaw-aligned frame at the trunk centre: x forward
//! along the heading, y to the left, z straight up (world up). Roll and pitch are *not*
//! applied, as on the real robot's gravity-aligned elevation/voxel map.
//!
//! **Geometry.** `dims = [nx, ny, nz]` cells of edge `size` metres. `origin` is the minimum
//! corner of cell `(0, 0, 0)` relative to the trunk centre, in the yaw frame, so cell
//! `(ix, iy, iz)` spans `origin + [ix, ix + 1) · size` along x (likewise y, z). The defaults are
//! 32 × 32 × 32 cells of 0.08 m with origin (−0.96, −1.28, −1.0): x ∈ [−0.96, 1.60) (mostly
//! forward), y ∈ [−1.28, 1.28), z ∈ [−1.00, 1.56) relative to the trunk centre.
//!
//! **Occupancy (exact).** Cell `(ix, iy, iz)` is 1 iff the vertical segment through the centre
//! of its column, `x = origin.x + (ix + ½)·size`, `y = origin.y + (iy + ½)·size`, over the open
//! z range of the cell `(z₀, z₁)`, intersects a solid (ground or overhang; solids are closed):
//! for some solid interval `[lo, hi]` of that vertical line, `lo < z₁` and `hi > z₀`. A surface
//! lying exactly on a cell boundary therefore marks only the cell below it. Each step makes one
//! [`SolidIndex::column`] query per column (`nx · ny` in all) and fills the z ranges of the
//! returned intervals; nothing is ray-cast and nothing is allocated once the buffers exist.
//!
//! **Layout.** [`Observation::voxels`](super::Observation::voxels) holds `f32` 0/1 values at
//! index `(ix · ny + iy) · nz + iz` (z fastest). Internally the grid is an
//! [`OccupancyGrid`] bit set, one run of 64-bit words per column.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::eval::robot::RobotState;
use crate::index::vertical_extent;
use crate::maps::SolidIndex;

/// Voxel grid parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoxelConfig {
    /// Cells along x (forward), y (left), z (up). Default 32 × 32 × 32.
    pub dims: [usize; 3],
    /// Cell edge, metres. Default 0.08.
    pub size: f32,
    /// Minimum corner of cell (0, 0, 0) relative to the trunk centre, in the yaw frame,
    /// metres. Default (−0.96, −1.28, −1.0).
    pub origin: Vec3,
}

impl Default for VoxelConfig {
    fn default() -> Self {
        VoxelConfig {
            dims: [32, 32, 32],
            size: 0.08,
            origin: Vec3::new(-0.96, -1.28, -1.0),
        }
    }
}

/// Most cells a voxel grid may have.
pub const MAX_VOXELS: usize = 1 << 24;

impl VoxelConfig {
    /// Checks the cell size and the number of cells.
    pub fn validate(&self) -> crate::Result<()> {
        crate::config::positive("observations.voxels.size", self.size)?;
        let cells = self.dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
        if cells.is_none_or(|n| n > MAX_VOXELS) {
            return Err(crate::Error::TooLarge {
                what: "observations.voxels.dims".into(),
                value: format!("{:?}", self.dims),
                needed: cells
                    .map_or_else(|| "more than 2^64 cells".into(), |n| format!("{n} cells")),
                limit: format!("{MAX_VOXELS} cells"),
            });
        }
        if !self.origin.is_finite() {
            return Err(crate::Error::config(
                "observations.voxels.origin",
                self.origin,
                "finite numbers",
            ));
        }
        Ok(())
    }

    /// Centre of cell `(ix, iy, iz)` relative to the trunk centre, in the yaw frame.
    pub fn cell_center(&self, ix: usize, iy: usize, iz: usize) -> Vec3 {
        self.origin + (Vec3::new(ix as f32, iy as f32, iz as f32) + 0.5) * self.size
    }
}

/// A voxel grid as a bit set: column `(ix, iy)` is the run of `words` 64-bit words starting at
/// `(ix · ny + iy) · words`; bit `iz % 64` of word `iz / 64` is cell `iz`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct OccupancyGrid {
    dims: [usize; 3],
    words: usize,
    bits: Vec<u64>,
}

impl OccupancyGrid {
    /// An empty grid of `dims` cells.
    pub fn new(dims: [usize; 3]) -> OccupancyGrid {
        let mut g = OccupancyGrid::default();
        g.reset(dims);
        g
    }

    /// Empties the grid and sets its size, reusing the buffer.
    pub fn reset(&mut self, dims: [usize; 3]) {
        self.dims = dims;
        self.words = dims[2].div_ceil(64);
        self.bits.clear();
        self.bits.resize(dims[0] * dims[1] * self.words, 0);
    }

    /// Makes this grid a copy of `other`, reusing the buffer.
    pub fn copy_from(&mut self, other: &OccupancyGrid) {
        self.dims = other.dims;
        self.words = other.words;
        self.bits.clear();
        self.bits.extend_from_slice(&other.bits);
    }

    /// Cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Words per column.
    pub(crate) fn words(&self) -> usize {
        self.words
    }

    /// The raw words, column by column.
    pub(crate) fn bits(&self) -> &[u64] {
        &self.bits
    }

    /// The raw words, column by column.
    pub(crate) fn bits_mut(&mut self) -> &mut [u64] {
        &mut self.bits
    }

    /// Whether cell `(ix, iy, iz)` is occupied; cells outside the grid are free.
    #[inline]
    pub fn get(&self, ix: usize, iy: usize, iz: usize) -> bool {
        let [nx, ny, nz] = self.dims;
        if ix >= nx || iy >= ny || iz >= nz {
            return false;
        }
        self.bits[(ix * ny + iy) * self.words + iz / 64] >> (iz % 64) & 1 == 1
    }

    /// Sets cell `(ix, iy, iz)` (which must be inside the grid) to `on`.
    pub fn set(&mut self, ix: usize, iy: usize, iz: usize, on: bool) {
        let w = &mut self.bits[(ix * self.dims[1] + iy) * self.words + iz / 64];
        let m = 1u64 << (iz % 64);
        if on {
            *w |= m;
        } else {
            *w &= !m;
        }
    }

    /// Number of occupied cells.
    pub fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Sets cells `lo..=hi` of column `col` (`ix · ny + iy`).
    fn fill(&mut self, col: usize, lo: usize, hi: usize) {
        let base = col * self.words;
        for w in lo / 64..=hi / 64 {
            let a = if w == lo / 64 { lo % 64 } else { 0 };
            let b = if w == hi / 64 { hi % 64 } else { 63 };
            self.bits[base + w] |= (u64::MAX >> (63 - b)) & (u64::MAX << a);
        }
    }

    /// Writes the grid as 0/1 values at `(ix · ny + iy) · nz + iz` into `out` (resized).
    pub fn write_f32(&self, out: &mut Vec<f32>) {
        let nz = self.dims[2];
        out.clear();
        out.resize(self.dims[0] * self.dims[1] * nz, 0.0);
        for (col, words) in self.bits.chunks_exact(self.words.max(1)).enumerate() {
            for (w, &word) in words.iter().enumerate() {
                let mut word = word;
                while word != 0 {
                    let iz = w * 64 + word.trailing_zeros() as usize;
                    out[col * nz + iz] = 1.0;
                    word &= word - 1;
                }
            }
        }
    }
}

/// Samples the exact grid of a robot in `state` into `grid`, with the whole grid displaced by
/// `offset` (yaw frame, metres; zero for the exact grid): the solids are read at the cell
/// positions plus `offset`.
pub fn sample(
    index: &SolidIndex,
    state: &RobotState,
    cfg: &VoxelConfig,
    offset: Vec3,
    grid: &mut OccupancyGrid,
) {
    grid.reset(cfg.dims);
    let [nx, ny, nz] = cfg.dims;
    if nz == 0 {
        return;
    }
    let s = cfg.size;
    let (sin, cos) = state.yaw.sin_cos();
    let corner = cfg.origin + offset;
    let base = state.position.z + corner.z;
    let top = nz as f32;
    let centre = state.position.truncate();
    // the column centres, exactly as a column-by-column walk computes them
    let xs: Vec<f32> = (0..nx).map(|ix| corner.x + (ix as f32 + 0.5) * s).collect();
    let ys: Vec<f32> = (0..ny).map(|iy| corner.y + (iy as f32 + 0.5) * s).collect();
    let at = |ix: usize, iy: usize| {
        let (x, y) = (xs[ix], ys[iy]);
        centre + Vec2::new(cos * x - sin * y, sin * x + cos * y)
    };
    if nx == 0 || ny == 0 {
        return;
    }
    // solid by solid over the columns whose centres may lie in its box (a cell of margin
    // around the box's extent in the grid frame); each column tests the solids whose box
    // holds its centre, as `SolidIndex::column` does, so the cells are the same
    let ends = [at(0, 0), at(nx - 1, 0), at(0, ny - 1), at(nx - 1, ny - 1)];
    let lo = ends
        .iter()
        .fold(Vec2::splat(f32::INFINITY), |m, p| m.min(*p));
    let hi = ends
        .iter()
        .fold(Vec2::splat(f32::NEG_INFINITY), |m, p| m.max(*p));
    let pad = Vec2::splat(s);
    // the direction of a row of column centres (x fixed, y growing), for `row_in_box`
    let dir = Vec2::new(-sin, cos);
    for (solid, b) in index.solids_in(lo - pad, hi + pad) {
        // the box's corners in the grid frame
        let (mut gx, mut gy) = (
            (f32::INFINITY, f32::NEG_INFINITY),
            (f32::INFINITY, f32::NEG_INFINITY),
        );
        for (cx, cy) in [
            (b.min.x, b.min.y),
            (b.max.x, b.min.y),
            (b.min.x, b.max.y),
            (b.max.x, b.max.y),
        ] {
            let d = Vec2::new(cx, cy) - centre;
            let (x, y) = (cos * d.x + sin * d.y, -sin * d.x + cos * d.y);
            gx = (gx.0.min(x), gx.1.max(x));
            gy = (gy.0.min(y), gy.1.max(y));
        }
        let range = |(a, b): (f32, f32), c: f32, n: usize| {
            let first = ((a - c) / s - 1.5).floor().max(0.0);
            let last = ((b - c) / s + 0.5).ceil();
            if !(first.is_finite() && last.is_finite()) || last < 0.0 || first >= n as f32 {
                return 0..0;
            }
            first as usize..(last as usize + 1).min(n)
        };
        let (rx, ry) = (range(gx, corner.x, nx), range(gy, corner.y, ny));
        for ix in rx {
            // the columns of this row whose centres may lie in the box, and among them those
            // that certainly do (the others are tested as before)
            let (maybe, sure) = row_in_box(
                centre + Vec2::new(cos * xs[ix], sin * xs[ix]),
                dir,
                (corner.y, s),
                (b.min.truncate(), b.max.truncate()),
                ry.clone(),
            );
            for iy in maybe {
                let p = at(ix, iy);
                if !sure.contains(&iy)
                    && (p.x < b.min.x || p.x > b.max.x || p.y < b.min.y || p.y > b.max.y)
                {
                    continue;
                }
                let Some((lo, hi)) = vertical_extent(&solid.shape, p) else {
                    continue;
                };
                // cells iz with iz·s < hi − base and (iz + 1)·s > lo − base
                let (a, b) = ((lo - base) / s, (hi - base) / s);
                if b <= 0.0 || a >= top || a.is_nan() || b.is_nan() {
                    continue;
                }
                // floor(a) clamped at 0 and ceil(b) clamped at nz without the libm calls: the
                // saturating cast of a negative `a` is 0, of a non-negative one its floor;
                // for 0 < b < top the cast truncates, and one more where b was not whole
                let first = a as usize;
                let last = if b >= top {
                    nz
                } else {
                    let t = b as usize;
                    (t + usize::from((t as f32) < b)).min(nz)
                }
                .saturating_sub(1);
                if first <= last {
                    grid.fill(ix * ny + iy, first, last);
                }
            }
        }
    }
}

/// How far (m) a column centre computed in f32 may be from the exact affine value the row
/// test below uses, with a wide safety factor (rounding is about 1e-5 m at 100 m from the
/// origin).
const ROW_MARGIN: f32 = 1e-3;

/// For the row of column centres `q(iy) = origin + dir · (y0 + (iy + ½)·s)`, `iy` in `all`:
/// the `iy` whose centre may lie in the closed box `(min, max)` and those whose centre lies
/// in it by more than [`ROW_MARGIN`] (so certainly, whatever the rounding of the centre),
/// both as ranges within `all`. If a number is NaN, every column
/// may lie in the box and none certainly does.
fn row_in_box(
    origin: Vec2,
    dir: Vec2,
    (y0, s): (f32, f32),
    (min, max): (Vec2, Vec2),
    all: std::ops::Range<usize>,
) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    // per axis, the u (real iy) where min ± m ≤ a + b·u ≤ max ∓ m
    let a = origin + dir * (y0 + 0.5 * s);
    let b = dir * s;
    let interval = |m: f32| {
        let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
        for k in 0..2 {
            let (lo_k, hi_k) = (min[k] - m - a[k], max[k] + m - a[k]);
            if b[k].abs() < 1e-9 {
                if !(lo_k <= 0.0 && 0.0 <= hi_k) {
                    return (1.0, 0.0);
                }
            } else {
                let (u0, u1) = (lo_k / b[k], hi_k / b[k]);
                lo = lo.max(u0.min(u1));
                hi = hi.min(u0.max(u1));
            }
        }
        (lo, hi)
    };
    let to_range = |(lo, hi): (f32, f32)| {
        let first = lo.ceil().max(all.start as f32);
        let last = hi.floor().min(all.end as f32 - 1.0);
        if first <= last {
            first as usize..last as usize + 1
        } else {
            all.start..all.start
        }
    };
    if a.is_nan() || b.is_nan() || min.is_nan() || max.is_nan() {
        return (all.clone(), all.start..all.start);
    }
    (
        to_range(interval(ROW_MARGIN)),
        to_range(interval(-ROW_MARGIN)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::courses::{self, CourseKind, CourseParams, CourseSpec};
    use crate::eval::robot::{Robot, RobotConfig};
    use crate::eval::world::World;
    use rand::Rng;

    /// The column-by-column walk the solid-major sampler replaced: one index column per cell
    /// column.
    fn by_columns(
        index: &SolidIndex,
        state: &RobotState,
        cfg: &VoxelConfig,
        offset: Vec3,
    ) -> OccupancyGrid {
        let mut grid = OccupancyGrid::default();
        grid.reset(cfg.dims);
        let [nx, ny, nz] = cfg.dims;
        let s = cfg.size;
        let (sin, cos) = state.yaw.sin_cos();
        let corner = cfg.origin + offset;
        let base = state.position.z + corner.z;
        for ix in 0..nx {
            let x = corner.x + (ix as f32 + 0.5) * s;
            for iy in 0..ny {
                let y = corner.y + (iy as f32 + 0.5) * s;
                let p = state.position.truncate() + Vec2::new(cos * x - sin * y, sin * x + cos * y);
                index.column(p, |_, lo, hi| {
                    let first = ((lo - base) / s).floor().max(0.0);
                    let last = ((hi - base) / s).ceil().min(nz as f32) - 1.0;
                    if (hi - base) / s > 0.0 && first <= last && first < nz as f32 {
                        grid.fill(ix * ny + iy, first as usize, last as usize);
                    }
                });
            }
        }
        grid
    }

    /// On courses with overhangs (tilted plates, a procedural terrain), at random positions,
    /// yaws and offsets, the solid-major sampler sets exactly the cells of the column walk.
    #[test]
    fn the_solid_major_sampler_sets_the_cells_of_the_column_walk() {
        let lib = crate::TileLibrary::default();
        let params = CourseParams::default();
        let robot = RobotConfig::default();
        let cfg = VoxelConfig::default();
        let mut rng = crate::rng::stream(7, &[0x0056_4f58]);
        let mut occupied = 0;
        for spec in [
            CourseSpec::with_second(CourseKind::TiltedRoll, 0.20, 0.25),
            CourseSpec::with_second(CourseKind::TiltedPitch, 0.30, 0.20),
            courses::all(&params)
                .into_iter()
                .find(|s| s.kind == CourseKind::Procedural)
                .unwrap(),
        ] {
            let c = courses::build(&lib, &params, &spec).unwrap();
            let world = World::new(&c.terrain).unwrap();
            let ext = c.terrain.extent();
            for _ in 0..40 {
                let p = Vec2::new(rng.random_range(0.0..ext.x), rng.random_range(0.0..ext.y));
                let yaw = rng.random_range(-3.2f32..3.2);
                let Ok(r) = Robot::spawn(&robot, &world, p, yaw) else {
                    continue;
                };
                let offset = Vec3::new(
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                );
                for off in [Vec3::ZERO, offset] {
                    let mut g = OccupancyGrid::default();
                    sample(world.index(), &r.state, &cfg, off, &mut g);
                    let want = by_columns(world.index(), &r.state, &cfg, off);
                    assert_eq!(g.bits(), want.bits(), "{spec:?} at {p} yaw {yaw}");
                    occupied += g.count();
                }
            }
        }
        assert!(occupied > 0);
    }
}
