//! The depth-sensor noise model of the voxel grid.
//!
//! The noisy grid is made from the exact one (see [`voxels`](super::voxels)) in this order,
//! each step:
//! 1. **Offset.** The grid is sampled with every cell displaced by `e + j` metres in the yaw
//!    frame: `e` is drawn once per episode (when the [`Observer`](super::Observer) is made),
//!    uniform in `[−offset, offset]` per axis; `j` is drawn each step, uniform in
//!    `[−jitter, jitter]` per axis. The solids are read at the displaced positions, so the
//!    whole map appears shifted by `−(e + j)` (a misregistered map).
//! 2. **Occlusion** (if `occlusion`). An occupied cell is kept only if it is visible from the
//!    sensor point (`sensor`, yaw frame relative to the trunk centre; by default the front top
//!    of the trunk, `(length/2, 0, height/2)`; fixed relative to the grid, so the offset moves
//!    the world, not the sensor). All of it is computed on the offset exact grid in grid units
//!    (cell `c` spans `[c, c + 1)` per axis); the sensor's own cell and cells outside the grid
//!    count as free. Cell `t` has up to three faces towards the sensor cell `sc` (the face
//!    along axis `a` when `t_a ≠ sc_a`, shared with the neighbour `t − sign(t_a − sc_a)·e_a`);
//!    a face is *exposed* when that neighbour is free. Under `visibility: faces` (default) `t`
//!    is visible iff for some exposed face, the segment from the sensor to the face's centre
//!    crosses no occupied cell before reaching the face. Under `visibility: centres` `t` is
//!    visible iff the segment from the sensor to `t`'s centre crosses no occupied cell before
//!    reaching `t`; with 8 cm cells this hides most of a flat floor seen at less than 45° below
//!    the sensor (the segment to a floor cell's centre runs through the neighbouring floor
//!    cells), which is why faces is the default. The sensor's cell is always visible. Segments
//!    are walked cell by cell with a 3D DDA (Amanatides–Woo) that takes exactly the
//!    Manhattan number of steps and stops at the first occupied cell; a cell with no exposed
//!    face is hidden without a walk (exact under both rules: any segment from the sensor enters
//!    it through an occupied neighbour), so only surface cells are walked. A segment's steps do
//!    not depend on the occupancy and the sensor is fixed in the grid, so the column tests of
//!    a walk are recorded once per thread and repeated on later steps (same answers, to the
//!    bit). Hidden and free cells both read 0 (unknown = free).
//! 3. **Dropout.** Each cell still occupied becomes free with probability `dropout`.
//! 4. **Flips.** Each cell of the grid toggles (0 ↔ 1) with probability `flip`.
//!
//! Steps 3 and 4 are independent Bernoulli trials per cell, drawn as geometric gaps between
//! hits (so the cost is per hit, not per cell), in cell index order. All randomness comes from
//! the observer's ChaCha8 generator seeded per episode, in the order: episode offset (x, y, z,
//! at creation), then each step jitter (x, y, z), dropout gaps, flip gaps; axes or stages whose
//! parameter is 0 draw nothing. The same seed and the same calls give identical grids.
//! [`NoiseConfig::none`] (all zero, no occlusion) gives the exact grid.

use glam::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::voxels::OccupancyGrid;

/// Noise parameters (defaults: moderate noise, on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Largest per-episode offset of the grid per axis (x, y, z), metres. Default
    /// (0.03, 0.03, 0.03).
    pub offset: Vec3,
    /// Largest per-step jitter of the grid per axis, metres. Default (0.01, 0.01, 0.01).
    pub jitter: Vec3,
    /// Probability that a cell toggles. Default 0.002.
    pub flip: f32,
    /// Probability that an occupied cell reads free. Default 0.05.
    pub dropout: f32,
    /// Whether cells not visible from the sensor read free. Default true.
    pub occlusion: bool,
    /// Which point of a cell the sensor must see. Default `faces`.
    pub visibility: Visibility,
    /// Sensor point in the yaw frame relative to the trunk centre, metres; `None` (default):
    /// the front top of the trunk, `(length/2, 0, height/2)`.
    pub sensor: Option<Vec3>,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            offset: Vec3::splat(0.03),
            jitter: Vec3::splat(0.01),
            flip: 0.002,
            dropout: 0.05,
            occlusion: true,
            visibility: Visibility::Faces,
            sensor: None,
        }
    }
}

impl NoiseConfig {
    /// No noise at all: the exact grid.
    pub fn none() -> NoiseConfig {
        NoiseConfig {
            offset: Vec3::ZERO,
            jitter: Vec3::ZERO,
            flip: 0.0,
            dropout: 0.0,
            occlusion: false,
            visibility: Visibility::Faces,
            sensor: None,
        }
    }

    /// Whether this config leaves the exact grid unchanged.
    pub fn is_none(&self) -> bool {
        self.offset == Vec3::ZERO
            && self.jitter == Vec3::ZERO
            && self.flip == 0.0
            && self.dropout == 0.0
            && !self.occlusion
    }

    /// Checks the ranges: offsets and jitter finite and ≥ 0, probabilities in [0, 1].
    pub fn validate(&self) -> crate::Result<()> {
        for (field, v) in [
            ("observations.noise.offset", self.offset),
            ("observations.noise.jitter", self.jitter),
        ] {
            if !(v.is_finite() && v.min_element() >= 0.0) {
                return Err(crate::Error::config(field, v, "finite metres, at least 0"));
            }
        }
        for (field, p) in [
            ("observations.noise.flip", self.flip),
            ("observations.noise.dropout", self.dropout),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(crate::Error::config(field, p, "a probability in [0, 1]"));
            }
        }
        if self.sensor.is_some_and(|s| !s.is_finite()) {
            return Err(crate::Error::config(
                "observations.noise.sensor",
                format!("{:?}", self.sensor),
                "finite numbers",
            ));
        }
        Ok(())
    }

    /// The sensor point for a trunk of half extents `half`.
    pub fn sensor_point(&self, half: Vec3) -> Vec3 {
        self.sensor.unwrap_or(Vec3::new(half.x, 0.0, half.z))
    }
}

/// The occlusion rule: what of a cell must be seen from the sensor for the cell to be visible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Visibility {
    /// The centre of one of its exposed faces towards the sensor (the default).
    #[default]
    Faces,
    /// Its centre (hides most of a flat floor seen at less than 45° below the sensor).
    Centres,
}

/// A uniform draw in `[−m, m]` per axis; axes with `m = 0` draw nothing and give 0.
pub fn uniform_offset(m: Vec3, rng: &mut ChaCha8Rng) -> Vec3 {
    let mut one = |m: f32| {
        if m > 0.0 && m.is_finite() {
            rng.random_range(-m..=m)
        } else {
            0.0
        }
    };
    let x = one(m.x);
    let y = one(m.y);
    let z = one(m.z);
    Vec3::new(x, y, z)
}

/// Geometric gaps between successes of independent Bernoulli(`p`) trials.
struct Gaps {
    ln_q: f64,
}

impl Gaps {
    /// `None` when `p` is 0 (or not a number): no trial succeeds.
    fn new(p: f32) -> Option<Gaps> {
        (p > 0.0).then(|| Gaps {
            ln_q: (1.0 - f64::from(p.min(1.0))).ln(),
        })
    }

    /// Failures before the next success.
    fn next(&self, rng: &mut ChaCha8Rng) -> usize {
        let u: f64 = rng.random();
        // ln(1 − u) ∈ (−∞, 0]; ln_q < 0 (−∞ for p = 1, giving 0); the cast saturates
        ((1.0 - u).ln() / self.ln_q).floor() as usize
    }
}

/// Clears each occupied cell with probability `p`, visiting occupied cells in index order.
pub fn dropout(grid: &mut OccupancyGrid, p: f32, rng: &mut ChaCha8Rng) {
    let Some(gaps) = Gaps::new(p) else { return };
    let mut skip = gaps.next(rng);
    for word in grid.bits_mut() {
        let n = word.count_ones() as usize;
        if skip >= n {
            skip -= n;
            continue;
        }
        let mut rest = *word;
        while rest != 0 {
            let bit = rest & rest.wrapping_neg();
            if skip == 0 {
                *word &= !bit;
                skip = gaps.next(rng);
            } else {
                skip -= 1;
            }
            rest &= rest - 1;
        }
    }
}

/// Toggles each cell with probability `p`, visiting cells in index order
/// (`(ix · ny + iy) · nz + iz`).
pub fn flip(grid: &mut OccupancyGrid, p: f32, rng: &mut ChaCha8Rng) {
    let Some(gaps) = Gaps::new(p) else { return };
    let [nx, ny, nz] = grid.dims();
    let (cells, words) = (nx * ny * nz, grid.words());
    let bits = grid.bits_mut();
    let mut k = gaps.next(rng);
    while k < cells {
        let (col, iz) = (k / nz, k % nz);
        bits[col * words + iz / 64] ^= 1 << (iz % 64);
        k = k.saturating_add(gaps.next(rng)).saturating_add(1);
    }
}

/// Writes into `out` the occupied cells of `grid` visible from `sensor` (grid units: the
/// sensor's offset from the grid's minimum corner divided by the cell size) under `rule`. See
/// the module docs.
///
/// The work goes by 64-bit column words: the cells with an exposed face are found with shifts
/// and masks of each column and its neighbours towards the sensor (so buried cells cost
/// nothing), a segment whose bounding box of cells holds nothing occupied is clear without a
/// walk (a running OR of the columns from the sensor's column outwards answers that in one
/// word test), and a walk tests the z run it takes through each column with one mask instead
/// of cell by cell. The walk takes the same steps as the cell-by-cell DDA, so the result is
/// the same to the bit. Where columns are one word and the sensor is in the grid, each
/// thread records the column tests of each segment's first walk and later repeats the tests
/// without the DDA (see [`Paths`]): the sensor is fixed in the grid, so the segments of one
/// step are those of the next.
pub fn occlude(grid: &OccupancyGrid, sensor: Vec3, rule: Visibility, out: &mut OccupancyGrid) {
    thread_local! {
        /// The occupancy without the sensor's cell, the running ORs and the recorded walks,
        /// reused between calls on one thread so that a step allocates nothing.
        static SCRATCH: std::cell::RefCell<Scratch> = Default::default();
    }
    SCRATCH.with(|scratch| {
        let Scratch { occ, reach, paths } = &mut *scratch.borrow_mut();
        occlude_with(grid, sensor, rule, out, occ, reach, paths);
    });
}

/// The buffers of [`occlude`] on one thread.
#[derive(Default)]
struct Scratch {
    occ: Vec<u64>,
    reach: Vec<u64>,
    paths: std::cell::RefCell<Paths>,
}

/// Most column tests [`Paths`] keeps (8 bytes each, 32 MiB): past it, the recorded walks are
/// dropped and recorded again as they are needed.
const MAX_PATH_STEPS: usize = 1 << 22;

/// Most cells of a grid whose walks [`Paths`] records (its slots take 32 bytes a cell: 8 MiB).
const MAX_RECORDED_CELLS: usize = 1 << 18;

/// The walks of [`Walk::clear`] recorded for one sensor point and grid size, where columns
/// are one word and the sensor's cell is in the grid.
///
/// A walk's steps depend only on the sensor point, the end cell and the aim point, not on
/// the occupancy, and the sensor point is fixed relative to the grid (see the module docs):
/// every step of an episode, and every episode of one robot and noise config, walks the same
/// segments through different occupancies. The first walk of a segment records the column
/// tests it makes, as `(column << nz) | z mask`; later walks of it are those tests, in the
/// same order, without the DDA. The answers are the walk's, to the bit.
#[derive(Default)]
struct Paths {
    /// The sensor point's bits and the grid's dims the recorded walks are for.
    key: Option<([u32; 3], [usize; 3])>,
    /// Per segment slot ([`slot`]): the range of its tests in `steps`, `(u32::MAX, 0)` when
    /// not recorded yet.
    slots: Vec<(u32, u32)>,
    steps: Vec<u64>,
}

/// The segment slot of target cell `cell` (its index in the grid) aiming at the centre of
/// its face along axis `a` (0, 1, 2) or, with `a = 3`, at its centre.
fn slot(cell: usize, a: usize) -> usize {
    cell * 4 + a
}

impl Paths {
    /// Makes the recorded walks those for `sensor` in a grid of `dims`; whether walks can be
    /// recorded there: a column test packs into one word (`nz < 64` bits of mask and the column
    /// index above them, which holds as the grid has at most [`MAX_RECORDED_CELLS`] cells).
    fn prepare(&mut self, sensor: Vec3, dims: [usize; 3]) -> bool {
        let [nx, ny, nz] = dims;
        let cells = nx.saturating_mul(ny).saturating_mul(nz);
        if nz >= 64 || cells > MAX_RECORDED_CELLS {
            return false;
        }
        let key = Some((sensor.to_array().map(f32::to_bits), dims));
        if self.key != key || self.steps.len() > MAX_PATH_STEPS {
            self.key = key;
            self.slots.clear();
            self.slots.resize(nx * ny * nz * 4, (u32::MAX, 0));
            self.steps.clear();
        }
        true
    }
}

/// [`occlude`] with its scratch buffers.
fn occlude_with(
    grid: &OccupancyGrid,
    sensor: Vec3,
    rule: Visibility,
    out: &mut OccupancyGrid,
    occ: &mut Vec<u64>,
    reach: &mut Vec<u64>,
    paths: &std::cell::RefCell<Paths>,
) {
    let [nx, ny, nz] = grid.dims();
    out.reset([nx, ny, nz]);
    let words = grid.words();
    if nx == 0 || ny == 0 || words == 0 {
        return;
    }
    let bits = grid.bits();
    let sc = sensor.floor().as_ivec3().to_array();
    let n = [nx as i32, ny as i32, nz as i32];
    let inside = (0..3).all(|a| sc[a] >= 0 && sc[a] < n[a]);
    let stride = [(ny * words) as isize, words as isize];
    // what neighbours and segments see: the sensor's own cell is free
    occ.clear();
    occ.extend_from_slice(bits);
    if inside {
        let w = (sc[0] as usize * ny + sc[1] as usize) * words + sc[2] as usize / 64;
        let m = 1u64 << (sc[2] % 64);
        if bits[w] & m != 0 {
            // the sensor's cell is always visible
            out.bits_mut()[w] |= m;
            occ[w] &= !m;
        }
    }
    // reach[c]: the OR of the columns of the rectangle from the anchor (the sensor's column,
    // clamped into the grid) to column c, per word
    let anchor = [sc[0].clamp(0, n[0] - 1), sc[1].clamp(0, n[1] - 1)];
    // every word is written below before it is read
    reach.clear();
    reach.resize(occ.len(), 0);
    let order = |a: i32, n: i32| (a..n).chain((0..a).rev());
    for ix in order(anchor[0], n[0]) {
        for iy in order(anchor[1], n[1]) {
            let col = (ix as usize * ny + iy as usize) * words;
            let bx = (ix != anchor[0])
                .then(|| col as isize - (ix - anchor[0]).signum() as isize * stride[0]);
            let by = (iy != anchor[1])
                .then(|| col as isize - (iy - anchor[1]).signum() as isize * stride[1]);
            for w in 0..words {
                let mut r = occ[col + w];
                if let Some(b) = bx {
                    r |= reach[b as usize + w];
                }
                if let Some(b) = by {
                    r |= reach[b as usize + w];
                }
                reach[col + w] = r;
            }
        }
    }
    let one_word = words == 1 && inside;
    let recorded = one_word && paths.borrow_mut().prepare(sensor, [nx, ny, nz]);
    let walk = Walk {
        bits: occ,
        reach,
        sensor,
        sc,
        n,
        stride,
        words,
        one_word,
        paths: recorded.then_some(paths),
    };
    for ix in 0..nx {
        for iy in 0..ny {
            let col = (ix * ny + iy) * words;
            let t = [ix as i32, iy as i32];
            // the neighbour columns towards the sensor along x and y (None: no such face, or
            // the neighbour is outside the grid, i.e. free)
            let side = |a: usize| -> (bool, Option<usize>) {
                let s = (t[a] - sc[a]).signum();
                if s == 0 {
                    return (false, None);
                }
                let nb = t[a] - s;
                if nb < 0 || nb >= n[a] {
                    return (true, None);
                }
                (true, Some((col as isize - s as isize * stride[a]) as usize))
            };
            let (xs, xcol) = side(0);
            let (ys, ycol) = side(1);
            for w in 0..words {
                let o = occ[col + w];
                if o == 0 {
                    continue;
                }
                let next = if w + 1 < words { occ[col + w + 1] } else { 0 };
                let prev = if w > 0 { occ[col + w - 1] } else { 0 };
                let up = (o >> 1) | (next << 63);
                let down = (o << 1) | (prev >> 63);
                let (below, above) = z_sides(sc[2], w);
                let zfree = (below & !up) | (above & !down);
                let free_side = |has: bool, c: Option<usize>| match (has, c) {
                    (false, _) => 0,
                    (true, None) => u64::MAX,
                    (true, Some(c)) => !occ[c + w],
                };
                let xfree = free_side(xs, xcol);
                let yfree = free_side(ys, ycol);
                let mut rest = o & (zfree | xfree | yfree);
                while rest != 0 {
                    let b = rest.trailing_zeros();
                    rest &= rest - 1;
                    let iz = w * 64 + b as usize;
                    let target = [t[0], t[1], iz as i32];
                    let faces = [(2, zfree), (0, xfree), (1, yfree)];
                    let exposed = faces.map(|(a, m)| (a, m >> b & 1 == 1));
                    if walk.visible(target, (ix * ny + iy) * nz + iz, rule, exposed) {
                        out.bits_mut()[col + w] |= 1 << b;
                    }
                }
            }
        }
    }
}

/// The cells of z word `w` below and above the sensor's z cell `scz`, as masks.
fn z_sides(scz: i32, w: usize) -> (u64, u64) {
    let k = scz as i64 - 64 * w as i64;
    let below = if k <= 0 {
        0
    } else if k >= 64 {
        u64::MAX
    } else {
        (1u64 << k) - 1
    };
    let above = if k < 0 {
        u64::MAX
    } else if k >= 63 {
        0
    } else {
        !((2u64 << k) - 1)
    };
    (below, above)
}

/// The start of a 3D DDA (Amanatides–Woo) from the sensor point (in cell `sc`) towards `aim`
/// in cell `end`: per axis the step sign, the steps left, the parameter of the next cell
/// boundary and the parameter per cell.
struct Dda {
    step: [i32; 3],
    left: [i32; 3],
    t_max: [f32; 3],
    t_delta: [f32; 3],
}

impl Dda {
    fn new(sensor: Vec3, sc: [i32; 3], end: [i32; 3], aim: Vec3) -> Dda {
        let s = sensor.to_array();
        let d = (aim - sensor).to_array();
        let mut dda = Dda {
            step: [0; 3],
            left: [0; 3],
            t_max: [f32::INFINITY; 3],
            t_delta: [0.0; 3],
        };
        for a in 0..3 {
            dda.step[a] = (end[a] - sc[a]).signum();
            dda.left[a] = (end[a] - sc[a]).abs();
            if dda.left[a] > 0 {
                // |d[a]| ≥ 0.5 here: `aim` is at least half a cell beyond the sensor's cell
                let next = (sc[a] + i32::from(dda.step[a] > 0)) as f32;
                dda.t_max[a] = (next - s[a]) / d[a];
                dda.t_delta[a] = 1.0 / d[a].abs();
            }
        }
        dda
    }
}

/// Segment walks through one grid from one sensor point.
struct Walk<'g> {
    /// The occupancy with the sensor's cell cleared.
    bits: &'g [u64],
    /// Running ORs of the columns from the anchor (see [`occlude`]).
    reach: &'g [u64],
    /// Sensor point and cell, grid units.
    sensor: Vec3,
    sc: [i32; 3],
    n: [i32; 3],
    /// Words between neighbouring cells along x and y.
    stride: [isize; 2],
    /// Words per column.
    words: usize,
    /// Columns of one word and the sensor's cell in the grid: every cell a walk visits is
    /// then in the grid (it lies in the box of cells from the sensor's to one in the grid),
    /// so [`Walk::clear`] tests a column as one word without clamping.
    one_word: bool,
    /// The recorded walks, where they can be kept (then `one_word` holds).
    paths: Option<&'g std::cell::RefCell<Paths>>,
}

/// The cells `lo..=hi` (0 ≤ lo ≤ hi ≤ 63) of a one-word column, as a mask.
fn z_mask(lo: i32, hi: i32) -> u64 {
    (u64::MAX >> (63 - hi as u32)) & (u64::MAX << lo as u32)
}

impl Walk<'_> {
    /// Whether occupied cell `t` (not the sensor's) is visible under `rule`; `faces` says, per
    /// axis (z, x, y), whether `t` has a face towards the sensor along it whose neighbour is
    /// free. A cell with none is hidden (any segment from the sensor enters it through an
    /// occupied cell).
    fn visible(
        &self,
        t: [i32; 3],
        cell: usize,
        rule: Visibility,
        faces: [(usize, bool); 3],
    ) -> bool {
        let centre = Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) + 0.5;
        match rule {
            Visibility::Faces => faces.iter().any(|&(a, exposed)| {
                if !exposed {
                    return false;
                }
                let s = (t[a] - self.sc[a]).signum();
                let mut neighbour = t;
                neighbour[a] -= s;
                let mut aim = centre;
                aim[a] = (t[a] + i32::from(s < 0)) as f32;
                self.clear(neighbour, aim, slot(cell, a))
            }),
            Visibility::Centres => {
                faces.iter().any(|f| f.1) && self.clear(t, centre, slot(cell, 3))
            }
        }
    }

    /// Whether any cell of column `(x, y)` (possibly outside the grid: free) with z in `lo..=hi`
    /// is occupied in `words` (the occupancy or the running ORs).
    fn any(&self, words: &[u64], x: i32, y: i32, lo: i32, hi: i32) -> bool {
        let (lo, hi) = (lo.max(0), hi.min(self.n[2] - 1));
        if lo > hi || x < 0 || y < 0 || x >= self.n[0] || y >= self.n[1] {
            return false;
        }
        let col = x as usize * self.stride[0] as usize + y as usize * self.words;
        let (wl, wh) = (lo as usize / 64, hi as usize / 64);
        (wl..=wh).any(|w| {
            let a = if w == wl { lo as u32 % 64 } else { 0 };
            let b = if w == wh { hi as u32 % 64 } else { 63 };
            words[col + w] & (u64::MAX >> (63 - b)) & (u64::MAX << a) != 0
        })
    }

    /// Whether the segment from the sensor towards `aim` crosses no occupied cell between the
    /// sensor's cell and cell `end` (both excluded), where `aim` lies in the closed box of
    /// `end`. The walk (a 3D DDA) takes exactly `|end − sc|₁` unit steps, never stepping past
    /// `end` along any axis, so it always ends in `end`, and every cell it visits lies in the
    /// box of cells from the sensor's to `end`: when that box holds nothing occupied (but
    /// `end` itself), the segment is clear without a walk. Otherwise the walk runs, testing
    /// the cells it enters in one column by one mask as it leaves the column. `slot` names the
    /// segment for the recorded walks ([`Paths`]).
    fn clear(&self, end: [i32; 3], aim: Vec3, slot: usize) -> bool {
        let sc = self.sc;
        let (zl, zh) = (sc[2].min(end[2]), sc[2].max(end[2]));
        if self.one_word {
            // every cell is in the grid: a column is one word at the index the walk keeps
            let ny = self.n[1] as isize;
            if self.reach[(end[0] as isize * ny + end[1] as isize) as usize] & z_mask(zl, zh) == 0 {
                return true;
            }
            let Some(paths) = self.paths else {
                return self.walk_one(end, aim, |col, m| self.bits[col] & m != 0);
            };
            let mut paths = paths.borrow_mut();
            let Paths { slots, steps, .. } = &mut *paths;
            let nz = self.n[2] as u32;
            let (mut start, mut len) = slots[slot];
            if start == u32::MAX {
                // the first walk of this segment: record its column tests
                let at = steps.len();
                self.walk_one(end, aim, |col, m| {
                    steps.push((col as u64) << nz | m);
                    false
                });
                (start, len) = (at as u32, (steps.len() - at) as u32);
                slots[slot] = (start, len);
            }
            let low = (1u64 << nz) - 1;
            return steps[start as usize..][..len as usize]
                .iter()
                .all(|&t| self.bits[(t >> nz) as usize] & t & low == 0);
        }
        // the box test: the running OR at `end`'s column (clamped into the grid) over the z
        // range between the sensor's and `end`'s
        let ex = end[0].clamp(0, self.n[0] - 1);
        let ey = end[1].clamp(0, self.n[1] - 1);
        if !self.any(self.reach, ex, ey, zl, zh) {
            return true;
        }
        self.walk(end, aim, [0, 0], |_, cur, lo, hi| {
            self.any(self.bits, cur[0], cur[1], lo, hi)
        })
    }

    /// [`Walk::walk`] for columns of one word with every visited cell in the grid: the same
    /// DDA steps, with the cells entered in one column (the z steps there, after the x or y
    /// step into it) tested as one mask when the walk leaves the column or ends:
    /// `blocked(column, mask)` says whether the walk stops there.
    #[inline]
    fn walk_one(
        &self,
        end: [i32; 3],
        aim: Vec3,
        mut blocked: impl FnMut(usize, u64) -> bool,
    ) -> bool {
        let sc = self.sc;
        let Dda {
            step,
            mut left,
            mut t_max,
            t_delta,
        } = Dda::new(self.sensor, sc, end, aim);
        let mut steps = left[0] + left[1] + left[2];
        let ny = self.n[1] as isize;
        let mut col = sc[0] as isize * ny + sc[1] as isize;
        let dcol = [step[0] as isize * ny, step[1] as isize];
        let mut z = sc[2];
        // the first cell entered in this column and whether any was (the sensor's own cell
        // is not entered)
        let (mut first, mut entered) = (z + step[2], false);
        loop {
            while steps > 1 && t_max[2] < t_max[0] && t_max[2] < t_max[1] {
                z += step[2];
                left[2] -= 1;
                t_max[2] = if left[2] > 0 {
                    t_max[2] + t_delta[2]
                } else {
                    f32::INFINITY
                };
                steps -= 1;
                entered = true;
            }
            if entered && blocked(col as usize, z_mask(first.min(z), first.max(z))) {
                return false;
            }
            if steps <= 1 {
                return true;
            }
            let a = usize::from(t_max[0] > t_max[1]);
            col += dcol[a];
            left[a] -= 1;
            t_max[a] = if left[a] > 0 {
                t_max[a] + t_delta[a]
            } else {
                f32::INFINITY
            };
            steps -= 1;
            (first, entered) = (z, true);
        }
    }

    /// The walk of [`Walk::clear`]: the DDA's steps from the sensor's cell to `end`, asking
    /// `occupied(col, cur, lo, hi)` about the cells `lo..=hi` of column `cur` it entered;
    /// `col` starts at the sensor's column as `x · stride[0] + y · stride[1]` and follows
    /// each x or y step.
    #[inline]
    fn walk(
        &self,
        end: [i32; 3],
        aim: Vec3,
        stride: [isize; 2],
        occupied: impl Fn(isize, [i32; 3], i32, i32) -> bool,
    ) -> bool {
        let sc = self.sc;
        let Dda {
            step,
            mut left,
            mut t_max,
            t_delta,
        } = Dda::new(self.sensor, sc, end, aim);
        let mut steps = left[0] + left[1] + left[2];
        let mut cur = sc;
        let mut col = sc[0] as isize * stride[0] + sc[1] as isize * stride[1];
        let dcol = [step[0] as isize * stride[0], step[1] as isize * stride[1]];
        while steps > 1 {
            // the z steps in this column (the DDA steps along z while t_max z is strictly the
            // least), then one test of the cells they entered
            let z0 = cur[2];
            while steps > 1 && t_max[2] < t_max[0] && t_max[2] < t_max[1] {
                cur[2] += step[2];
                left[2] -= 1;
                t_max[2] = if left[2] > 0 {
                    t_max[2] + t_delta[2]
                } else {
                    f32::INFINITY
                };
                steps -= 1;
            }
            if cur[2] != z0 {
                let (lo, hi) = if step[2] > 0 {
                    (z0 + 1, cur[2])
                } else {
                    (cur[2], z0 - 1)
                };
                if occupied(col, cur, lo, hi) {
                    return false;
                }
            }
            if steps <= 1 {
                break;
            }
            let a = if t_max[0] <= t_max[1] { 0 } else { 1 };
            cur[a] += step[a];
            col += dcol[a];
            left[a] -= 1;
            t_max[a] = if left[a] > 0 {
                t_max[a] + t_delta[a]
            } else {
                f32::INFINITY
            };
            if occupied(col, cur, cur[2], cur[2]) {
                return false;
            }
            steps -= 1;
        }
        true
    }
}

/// The cell-by-cell occlusion (the implementation before the column-word one), kept to check
/// that the two agree to the bit.
#[cfg(test)]
pub(super) mod reference {
    use super::*;

    /// Writes into `out` the occupied cells of `grid` visible from `sensor` (grid units: the
    /// sensor's offset from the grid's minimum corner divided by the cell size) under `rule`. See
    /// the module docs.
    pub fn occlude(grid: &OccupancyGrid, sensor: Vec3, rule: Visibility, out: &mut OccupancyGrid) {
        let [nx, ny, nz] = grid.dims();
        out.reset([nx, ny, nz]);
        let words = grid.words();
        let bits = grid.bits();
        let sc = sensor.floor().as_ivec3().to_array();
        let n = [nx as i32, ny as i32, nz as i32];
        let walk = Walk {
            bits,
            sensor,
            sc,
            n,
            stride: [(ny * words) as isize, words as isize],
            inside: (0..3).all(|a| sc[a] >= 0 && sc[a] < n[a]),
        };
        for ix in 0..nx {
            for iy in 0..ny {
                let col = (ix * ny + iy) * words;
                for w in 0..words {
                    let mut rest = bits[col + w];
                    while rest != 0 {
                        let iz = w * 64 + rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        if walk.visible([ix as i32, iy as i32, iz as i32], rule) {
                            out.set(ix, iy, iz, true);
                        }
                    }
                }
            }
        }
    }

    /// Segment walks through one grid from one sensor point.
    struct Walk<'g> {
        bits: &'g [u64],
        /// Sensor point and cell, grid units.
        sensor: Vec3,
        sc: [i32; 3],
        n: [i32; 3],
        /// Words between neighbouring cells along x and y.
        stride: [isize; 2],
        /// Whether the sensor's cell is in the grid (then so is every cell a walk visits).
        inside: bool,
    }

    impl Walk<'_> {
        /// Occupancy of cell `c`; outside the grid and the sensor's cell: free.
        fn occupied(&self, c: [i32; 3]) -> bool {
            if c == self.sc || (0..3).any(|a| c[a] < 0 || c[a] >= self.n[a]) {
                return false;
            }
            self.bit(
                c[0] as isize * self.stride[0] + c[1] as isize * self.stride[1],
                c[2],
            )
        }

        /// Bit `z` of the column starting at word `col` (both in the grid).
        #[inline(always)]
        fn bit(&self, col: isize, z: i32) -> bool {
            self.bits[col as usize + z as usize / 64] >> (z % 64) & 1 == 1
        }

        /// Whether occupied cell `t` is visible under `rule`.
        fn visible(&self, t: [i32; 3], rule: Visibility) -> bool {
            let sc = self.sc;
            if t == sc {
                return true;
            }
            let centre = Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) + 0.5;
            // the faces of t towards the sensor, z first (floor tops are the common case): the
            // face along axis a lies between t and its neighbour t − s·e_a
            let mut exposed = false;
            for a in [2, 0, 1] {
                let s = (t[a] - sc[a]).signum();
                if s == 0 {
                    continue;
                }
                let mut neighbour = t;
                neighbour[a] -= s;
                if self.occupied(neighbour) {
                    continue;
                }
                exposed = true;
                if rule == Visibility::Faces {
                    let mut aim = centre;
                    aim[a] = (t[a] + i32::from(s < 0)) as f32;
                    if self.clear(neighbour, aim) {
                        return true;
                    }
                }
            }
            // a cell with no free neighbour towards the sensor is entered through an occupied
            // cell by any segment from the sensor
            rule == Visibility::Centres && exposed && self.clear(t, centre)
        }

        /// Whether the segment from the sensor towards `aim` crosses no occupied cell between the
        /// sensor's cell and cell `end` (both excluded), where `aim` lies in the closed box of
        /// `end`. The walk (a 3D DDA) takes exactly `|end − sc|₁` unit steps, never stepping past
        /// `end` along any axis, so it always ends in `end`; it stops at the first occupied cell.
        fn clear(&self, end: [i32; 3], aim: Vec3) -> bool {
            let sc = self.sc;
            let Dda {
                step,
                mut left,
                mut t_max,
                t_delta,
            } = Dda::new(self.sensor, sc, end, aim);
            let mut steps = left[0] + left[1] + left[2];
            let mut cur = sc;
            let (dx, dy) = (
                step[0] as isize * self.stride[0],
                step[1] as isize * self.stride[1],
            );
            let mut col = sc[0] as isize * self.stride[0] + sc[1] as isize * self.stride[1];
            while steps > 1 {
                let a = if t_max[0] <= t_max[1] && t_max[0] <= t_max[2] {
                    col += dx;
                    0
                } else if t_max[1] <= t_max[2] {
                    col += dy;
                    1
                } else {
                    2
                };
                cur[a] += step[a];
                left[a] -= 1;
                t_max[a] = if left[a] > 0 {
                    t_max[a] + t_delta[a]
                } else {
                    f32::INFINITY
                };
                let hit = if self.inside {
                    self.bit(col, cur[2])
                } else {
                    self.occupied(cur)
                };
                if hit {
                    return false;
                }
                steps -= 1;
            }
            true
        }
    }
}
