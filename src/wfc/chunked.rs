//! Chunked WFC: large grids solved as square chunks, in parallel, at a cost per cell that does
//! not grow with the grid (the monolithic search's backjumps undo more unrelated work the
//! larger the grid, and its heap grows with it).
//!
//! The grid is cut into chunks of `C` × `C` cells (fewer at the east and north ends); chunk
//! `(i, j)` covers `[iC, (i+1)C) × [jC, (j+1)C)`. Chunks are solved in **waves**: wave `t` holds
//! the chunks with `i + 2j = t`. A chunk's west neighbour `(i-1, j)` is in wave `t-1`, its
//! south neighbours `(i, j-1)` and `(i+1, j-1)` in waves `t-2` and `t-1`, so when a chunk is
//! solved its west and south sides are known and its east and north sides are not: like the
//! frontier of a single search, never a region closed on all sides (closed regions, tried
//! first, failed on most seeds with this library). Each chunk is solved together with a
//! look-ahead margin of `max(2, C/16)` cells to the east and north, which is dropped: the cells
//! it leaves at its east edge are chosen so that the next chunk still has tiles for the cells
//! where its west and south neighbours meet. Seeds: `hash(seed, i, j, retry)` per chunk.
//!
//! **Scheduling.** The waves define the result; they are not run as barriers. A chunk's
//! problem reads only the committed tiles of its west `(i-1, j)`, south `(i, j-1)` and
//! south-east `(i+1, j-1)` neighbours (the chunks it overlaps with its margin and the ring
//! around it either are those or wait for it), so each chunk starts on the rayon pool as soon
//! as those three are committed, lowest wave first, while the other thread may be several
//! waves further on. A chunk therefore sees exactly the tiles it sees in the wave order, and
//! the grid does not depend on the thread count or on which thread finishes first. A failed
//! chunk (below) stops the start of chunks of later waves; once nothing runs and every chunk of
//! its wave `t` or earlier is solved, the chunks of later waves already committed are rolled
//! back (the canvas is then what the wave order has after wave `t`), the failures of wave `t`
//! are repaired in chunk order, and the rolled-back chunks whose problem reads no repaired
//! cell (and whose dependencies stand) are committed again, the others solved again: the
//! result, tiles and statistics, is the wave order's, bit for bit (a test checks it on 1 to 3
//! threads with forced failures and an adversarial order).
//!
//! Every neighbour pair is compatible: inside a chunk by the solver, across a chunk's edge
//! because its edge cells are restricted to the tiles compatible with the solved cells beyond.
//! The problem's restrictions (fixed cells, border, spawn tile), exclusions and weights hold in
//! every chunk that contains the cells they name.
//!
//! A chunk's search is short (at most 2 attempts from a budget of 100 backtracks); a chunk that
//! fails is tried with [`RETRIES`] further seeds, then **repaired** after its wave: it is
//! solved again as a region, the chunk grown by `m_L = ⌈C/2⌉ · (2^L − 1)` cells on every side
//! (clipped to the grid) at level `L = 0, 1, 2, ...`, every cell inside free (earlier results
//! there are replaced), the solved cells just outside fixed, with the full search limits and
//! seed `hash(seed, i, j, L)`. The first level that solves is committed. Termination: `m_L`
//! grows strictly with `L`, so after at most `⌈log2(2 max(width, height) / ⌈C/2⌉ + 1)⌉ + 1`
//! levels the region is the whole grid with no fixed cell outside it: exactly the monolithic
//! problem ([`super::solve`]), whose answer, a solution or its error, is final; each solve is
//! bounded by `max_attempts`, so the whole procedure ends, and a grid is solved whenever the
//! monolithic solver would solve it. Because that last resort may be needed, [`solve_chunked`]
//! refuses the grids the monolithic solver refuses for memory ([`super::MAX_SOLVER_BYTES`]);
//! otherwise it holds the grid's tiles, each committed chunk's tiles and the cells they replaced
//! (for a rollback; about 20 bytes a cell), and one chunk's search state per thread.

use std::sync::{Mutex, OnceLock};

#[cfg(test)]
use rayon::prelude::*;

use super::rules::{opposite, SIDES};
use super::solver::{check_memory, solve_prepared, validate, Tables};
use super::{Problem, Solution, SolveOptions, SolveStats, WfcError};
use crate::rng;

/// Seeds a failed piece is retried with (after its first) before it counts as failed.
pub const RETRIES: u64 = 3;

/// Attempts of one piece per seed (a piece that fails is cheaper to retry with another seed, or
/// to repair, than to search long).
const PIECE_ATTEMPTS: u32 = 2;

/// Backtracks of a piece's first attempt at most.
const PIECE_BUDGET: u64 = 100;

/// Smallest and largest chunk edge, cells.
pub const CHUNK_RANGE: (usize, usize) = (8, 1000);

/// Tag of the chunked solver's seeds.
const TAG: u64 = 0x4348_4b00;
/// Seed words: a chunk's solve, a repair.
const CHUNK: u64 = 0;
const RECOVERY: u64 = 1;

/// No tile yet.
const FREE: u32 = u32::MAX;

/// A half-open rectangle of cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Rect {
    fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
    fn width(&self) -> usize {
        self.x1 - self.x0
    }
    fn cells(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (x, y)))
    }
}

/// The seam layout of a grid and the seed-independent tables, shared by every piece.
struct Ctx<'p, 'r> {
    p: &'p Problem<'r>,
    seed: u64,
    /// the search limits of a piece: `PIECE_ATTEMPTS` attempts at most
    piece_options: SolveOptions,
    /// the search limits of a repair
    options: &'p SolveOptions,
    c: usize,
    nx: usize,
    ny: usize,
    tables: std::sync::Arc<Tables>,
    /// `(cell, index into p.restrictions)`, sorted by cell
    by_cell: Vec<(usize, usize)>,
    /// per `d * n_labels + m`: the tiles whose side `d` may face a neighbour's label `m`
    facing: Vec<OnceLock<Vec<usize>>>,
    /// tests: `(i, j, None)` for the chunks whose every try fails, `(i, j, Some(level))` for
    /// the repair levels that fail (never the whole grid), to reach the repairs
    #[cfg(test)]
    force_fail: fn(usize, usize, Option<u32>) -> bool,
    /// tests: solve the highest ready wave first, to run as far ahead of a failure as possible
    #[cfg(test)]
    ahead: bool,
}

/// What a piece solve returns: its rectangle's tiles, row-major, and its statistics.
type Piece = Result<(Vec<usize>, SolveStats), WfcError>;

impl<'p, 'r> Ctx<'p, 'r> {
    fn new(
        p: &'p Problem<'r>,
        seed: u64,
        options: &'p SolveOptions,
        chunk: usize,
    ) -> Result<Self, WfcError> {
        validate(p)?;
        if !(CHUNK_RANGE.0..=CHUNK_RANGE.1).contains(&chunk) {
            return Err(WfcError::Invalid(format!(
                "chunk edge {chunk}; the chunked solver takes {} to {}",
                CHUNK_RANGE.0, CHUNK_RANGE.1
            )));
        }
        let cells = p.width * p.height;
        let mut by_cell = Vec::with_capacity(p.restrictions.len());
        for (k, (cell, allowed)) in p.restrictions.iter().enumerate() {
            if *cell >= cells {
                return Err(WfcError::Invalid(format!(
                    "restricted cell {cell} is outside the {}x{} grid",
                    p.width, p.height
                )));
            }
            if let Some(t) = allowed.iter().find(|&&t| t >= p.rules.n_tiles) {
                return Err(WfcError::Invalid(format!("tile {t} does not exist")));
            }
            by_cell.push((*cell, k));
        }
        by_cell.sort_unstable();
        Ok(Ctx {
            p,
            seed,
            piece_options: SolveOptions {
                max_attempts: options.max_attempts.min(PIECE_ATTEMPTS),
                backtrack_budget: options.backtrack_budget.min(PIECE_BUDGET),
                ..*options
            },
            options,
            c: chunk,
            nx: p.width.div_ceil(chunk),
            ny: p.height.div_ceil(chunk),
            tables: p.rules.tables().clone(),
            by_cell,
            facing: (0..SIDES * p.rules.n_labels)
                .map(|_| OnceLock::new())
                .collect(),
            #[cfg(test)]
            force_fail: |_, _, _| false,
            #[cfg(test)]
            ahead: false,
        })
    }

    fn grid(&self) -> Rect {
        Rect {
            x0: 0,
            y0: 0,
            x1: self.p.width,
            y1: self.p.height,
        }
    }

    /// Tiles whose side `d` may face a neighbour whose facing side has label `m`.
    fn facing(&self, d: usize, m: u32) -> &[usize] {
        let rules = self.p.rules;
        self.facing[d * rules.n_labels + m as usize].get_or_init(|| {
            let mut ok = vec![false; rules.n_labels];
            for &l in &rules.compat[opposite(d)][m as usize] {
                ok[l as usize] = true;
            }
            (0..rules.n_tiles)
                .filter(|&t| ok[rules.label[d][t] as usize])
                .collect()
        })
    }

    /// The problem of solving `rect` with the cells `fixed` names just outside it as
    /// constraints, and the problem's restrictions inside it; the cells `fixed` names inside it
    /// are kept if `inside_fixed`, else free.
    fn sub_problem(
        &self,
        rect: Rect,
        fixed: &dyn Fn(usize, usize) -> Option<usize>,
        inside_fixed: bool,
    ) -> Result<Problem<'r>, WfcError> {
        let (w, h) = (self.p.width, self.p.height);
        let rw = rect.width();
        let mut restrictions = Vec::new();
        for y in rect.y0..rect.y1 {
            let (a, b) = (y * w + rect.x0, y * w + rect.x1);
            let start = self.by_cell.partition_point(|&(c, _)| c < a);
            for &(c, k) in self.by_cell[start..].iter().take_while(|&&(c, _)| c < b) {
                let local = (y - rect.y0) * rw + (c - a);
                restrictions.push((local, self.p.restrictions[k].1.clone()));
            }
        }
        if inside_fixed {
            for (x, y) in rect.cells() {
                if let Some(t) = fixed(x, y) {
                    restrictions.push(((y - rect.y0) * rw + (x - rect.x0), vec![t]));
                }
            }
        }
        let label = &self.p.rules.label;
        let mut edge = |x: usize, y: usize, d: usize| {
            let (nx, ny) = match d {
                0 => (x + 1, y),
                1 => (x, y + 1),
                2 => (x.wrapping_sub(1), y),
                _ => (x, y.wrapping_sub(1)),
            };
            if nx >= w || ny >= h || rect.contains(nx, ny) {
                return;
            }
            if let Some(t) = fixed(nx, ny) {
                let local = (y - rect.y0) * rw + (x - rect.x0);
                let allowed = self.facing(d, label[opposite(d)][t]).to_vec();
                restrictions.push((local, allowed));
            }
        };
        for x in rect.x0..rect.x1 {
            edge(x, rect.y0, 3);
            edge(x, rect.y1 - 1, 1);
        }
        for y in rect.y0..rect.y1 {
            edge(rect.x0, y, 2);
            edge(rect.x1 - 1, y, 0);
        }
        let sub = Problem {
            rules: self.p.rules,
            width: rw,
            height: rect.y1 - rect.y0,
            weights: self.p.weights.clone(),
            restrictions,
            excluded: self.p.excluded.clone(),
        };
        check_memory(&sub)?;
        Ok(sub)
    }

    /// Solves `sub`, the problem of `rect` ([`Ctx::sub_problem`]).
    fn solve_sub(&self, sub: &Problem, rect: Rect, options: &SolveOptions, seed: u64) -> Piece {
        let s = solve_prepared(sub, seed, options, &self.tables, (rect.x0, rect.y0))?;
        Ok((s.tiles, s.stats))
    }

    /// Solves `sub`, the problem of `rect`, with the piece limits and up to [`RETRIES`] further
    /// seeds; keeps the stats of the failed tries too.
    fn solve_piece(
        &self,
        sub: &Result<Problem<'r>, WfcError>,
        rect: Rect,
        words: [u64; 3],
    ) -> (Option<Vec<usize>>, SolveStats) {
        let mut stats = SolveStats::default();
        for retry in 0..=RETRIES {
            let seed = rng::derive(self.seed, &[TAG, words[0], words[1], words[2], retry]);
            let r = match sub {
                Ok(sub) => self.solve_sub(sub, rect, &self.piece_options, seed),
                Err(e) => Err(e.clone()),
            };
            match r {
                Ok((tiles, s)) => {
                    add(&mut stats, &s);
                    return (Some(tiles), stats);
                }
                Err(WfcError::GaveUp {
                    attempts,
                    backtracks,
                }) => add(
                    &mut stats,
                    &SolveStats {
                        attempts,
                        backtracks,
                        decisions: 0,
                    },
                ),
                Err(_) => stats.attempts += 1,
            }
        }
        (None, stats)
    }
}

/// Adds `s` to `total`.
fn add(total: &mut SolveStats, s: &SolveStats) {
    total.attempts += s.attempts;
    total.backtracks += s.backtracks;
    total.decisions += s.decisions;
}

/// Tiles of a rectangle of cells, [`FREE`] where none is known yet.
struct Canvas {
    rect: Rect,
    tiles: Vec<u32>,
}

impl Canvas {
    fn new(rect: Rect) -> Canvas {
        Canvas {
            rect,
            tiles: vec![FREE; rect.width() * (rect.y1 - rect.y0)],
        }
    }
    fn index(&self, x: usize, y: usize) -> usize {
        (y - self.rect.y0) * self.rect.width() + (x - self.rect.x0)
    }
    fn get(&self, x: usize, y: usize) -> Option<usize> {
        if !self.rect.contains(x, y) {
            return None;
        }
        let t = self.tiles[self.index(x, y)];
        (t != FREE).then_some(t as usize)
    }
    /// Writes `tiles` (row-major over `keep`, a part of `solved`) into the canvas.
    fn commit(&mut self, solved: Rect, keep: Rect, tiles: &[usize]) {
        for (x, y) in keep.cells() {
            let k = (y - solved.y0) * solved.width() + (x - solved.x0);
            let i = self.index(x, y);
            self.tiles[i] = tiles[k] as u32;
        }
    }
}

/// A piece's result: the rectangle solved, the part kept, the solved tiles (none if every try
/// failed) and the statistics.
type Solved = (Rect, Rect, Option<Vec<usize>>, SolveStats);

impl<'r> Ctx<'_, 'r> {
    /// Chunk `(i, j)`'s rectangle.
    fn chunk_rect(&self, i: usize, j: usize) -> Rect {
        let c = self.c;
        Rect {
            x0: i * c,
            y0: j * c,
            x1: ((i + 1) * c).min(self.p.width),
            y1: ((j + 1) * c).min(self.p.height),
        }
    }

    /// Look-ahead cells around a chunk: `max(2, C / 16)`, 2 for the default 32 (`C / 8` solved
    /// 27 % more cells than it kept and measured slower at every size from 100², with no fewer
    /// repairs).
    fn margin(&self) -> usize {
        (self.c / 16).max(2)
    }

    /// The rectangle chunk `(i, j)` is solved in: the chunk and a look-ahead margin to the
    /// east and north (solved, then dropped).
    fn solve_rect_of(&self, i: usize, j: usize) -> Rect {
        let (r, m) = (self.chunk_rect(i, j), self.margin());
        Rect {
            x1: (r.x1 + m).min(self.p.width),
            y1: (r.y1 + m).min(self.p.height),
            ..r
        }
    }

    /// The problem of chunk `(i, j)` against the cells known in `canvas`, with the rectangle
    /// it is solved in.
    fn chunk_problem(
        &self,
        i: usize,
        j: usize,
        canvas: &Canvas,
    ) -> (Rect, Result<Problem<'r>, WfcError>) {
        let solve = self.solve_rect_of(i, j);
        let fixed = |x: usize, y: usize| canvas.get(x, y);
        (solve, self.sub_problem(solve, &fixed, true))
    }

    /// Solves chunk `(i, j)` from its problem ([`Ctx::chunk_problem`]).
    fn run(&self, i: usize, j: usize, solve: Rect, sub: &Result<Problem<'r>, WfcError>) -> Solved {
        let keep = self.chunk_rect(i, j);
        #[cfg(test)]
        if (self.force_fail)(i, j, None) {
            let stats = SolveStats {
                attempts: (RETRIES as u32 + 1) * PIECE_ATTEMPTS,
                ..SolveStats::default()
            };
            return (solve, keep, None, stats);
        }
        let (tiles, stats) = self.solve_piece(sub, solve, [CHUNK, i as u64, j as u64]);
        (solve, keep, tiles, stats)
    }

    /// The wave of chunk `(i, j)`: `i + 2 j`.
    fn wave_of(i: usize, j: usize) -> usize {
        i + 2 * j
    }

    /// The chunks chunk `(i, j)` waits for: west `(i-1, j)`, south `(i, j-1)` and south-east
    /// `(i+1, j-1)` (its look-ahead margin's south edge), those that exist. Their tiles are
    /// the only committed chunk tiles that its problem reads.
    fn deps(&self, i: usize, j: usize) -> impl Iterator<Item = (usize, usize)> {
        let nx = self.nx;
        let west = (i > 0).then(|| (i - 1, j));
        let south = (j > 0).then(|| (i, j - 1));
        let south_east = (j > 0 && i + 1 < nx).then(|| (i + 1, j - 1));
        [west, south, south_east].into_iter().flatten()
    }

    /// The chunks that wait for chunk `(i, j)` directly.
    fn dependents(&self, i: usize, j: usize) -> impl Iterator<Item = (usize, usize)> {
        let (nx, ny) = (self.nx, self.ny);
        let east = (i + 1 < nx).then(|| (i + 1, j));
        let north = (j + 1 < ny).then(|| (i, j + 1));
        let north_west = (i > 0 && j + 1 < ny).then(|| (i - 1, j + 1));
        [east, north, north_west].into_iter().flatten()
    }

    /// The cells chunk `(i, j)`'s problem reads: its solve rectangle and the ring around it.
    fn read_rect(&self, i: usize, j: usize) -> Rect {
        let r = self.solve_rect_of(i, j);
        Rect {
            x0: r.x0.saturating_sub(1),
            y0: r.y0.saturating_sub(1),
            x1: (r.x1 + 1).min(self.p.width),
            y1: (r.y1 + 1).min(self.p.height),
        }
    }

    /// Solves the chunks of wave `t` (those with `i + 2 j = t`) in parallel against
    /// `canvas`, commits those that solved, in order, then repairs the others one by one: the
    /// reference the scheduler of [`solve_chunked`] reproduces exactly. Returns the number of
    /// solves.
    #[cfg(test)]
    fn wave(&self, t: usize, canvas: &mut Canvas, stats: &mut SolveStats) -> Result<u32, WfcError> {
        let chunks: Vec<(usize, usize)> = (0..self.ny)
            .filter_map(|j| {
                let i = t.checked_sub(2 * j)?;
                (i < self.nx).then_some((i, j))
            })
            .collect();
        let results: Vec<Solved> = chunks
            .par_iter()
            .map(|&(i, j)| {
                let (solve, sub) = self.chunk_problem(i, j, canvas);
                self.run(i, j, solve, &sub)
            })
            .collect();
        let mut solves = 0;
        let mut failed = Vec::new();
        for (&(i, j), (solve, keep, tiles, s)) in chunks.iter().zip(results) {
            add(stats, &s);
            solves += 1;
            match tiles {
                Some(tiles) => canvas.commit(solve, keep, &tiles),
                None => failed.push((i, j)),
            }
        }
        for (i, j) in failed {
            solves += self.recover(i, j, canvas, stats)?.0;
        }
        Ok(solves)
    }

    /// Re-solves growing regions around chunk `(i, j)` until one solves; the last is the whole
    /// grid, whose failure is final. Returns the number of solves and the region committed.
    fn recover(
        &self,
        i: usize,
        j: usize,
        canvas: &mut Canvas,
        stats: &mut SolveStats,
    ) -> Result<(u32, Rect), WfcError> {
        let r = self.chunk_rect(i, j);
        let half = self.c.div_ceil(2);
        let grid = self.grid();
        for level in 0u32.. {
            let m = half.saturating_mul((1usize << level.min(62)) - 1);
            let region = Rect {
                x0: r.x0.saturating_sub(m),
                y0: r.y0.saturating_sub(m),
                x1: r.x1.saturating_add(m).min(grid.x1),
                y1: r.y1.saturating_add(m).min(grid.y1),
            };
            let seed = rng::derive(
                self.seed,
                &[TAG, RECOVERY, i as u64, j as u64, level as u64],
            );
            let fixed = |x: usize, y: usize| canvas.get(x, y);
            let result = self
                .sub_problem(region, &fixed, false)
                .and_then(|sub| self.solve_sub(&sub, region, self.options, seed));
            #[cfg(test)]
            let result = match result {
                Ok(_) if region != grid && (self.force_fail)(i, j, Some(level)) => {
                    Err(WfcError::GaveUp {
                        attempts: 1,
                        backtracks: 0,
                    })
                }
                r => r,
            };
            match result {
                Ok((tiles, s)) => {
                    add(stats, &s);
                    canvas.commit(region, region, &tiles);
                    return Ok((level + 1, region));
                }
                Err(e) if region == grid => return Err(e),
                Err(WfcError::GaveUp {
                    attempts,
                    backtracks,
                }) => {
                    stats.attempts += attempts;
                    stats.backtracks += backtracks;
                }
                Err(_) => stats.attempts += 1,
            }
        }
        unreachable!("the region reaches the whole grid after at most 64 levels")
    }
}

impl Rect {
    fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// Where a chunk stands in the scheduler.
enum Status {
    /// Waiting for a chunk it depends on.
    Waiting,
    /// In the ready queue.
    Ready,
    /// Being solved.
    Running,
    /// Solved and committed to the canvas.
    Done(Committed),
    /// Every try failed; waits for the repair barrier.
    Failed(SolveStats),
    /// Repaired: its cells were written by a repair.
    Repaired,
}

/// A committed chunk: what it wrote, what was there before, its statistics.
struct Committed {
    solve: Rect,
    tiles: Vec<usize>,
    before: Vec<u32>,
    stats: SolveStats,
}

/// The scheduler's shared state (behind a mutex).
struct Sched {
    canvas: Canvas,
    /// per chunk `j * nx + i`
    status: Vec<Status>,
    /// ready chunks, `(wave, j, i)`, in no order
    ready: Vec<(usize, usize, usize)>,
    running: usize,
    /// the lowest wave with a failed chunk
    failed_wave: Option<usize>,
    /// statistics and solves of the repairs and of the failed tries they followed
    stats: SolveStats,
    solves: u32,
    error: Option<WfcError>,
}

impl Sched {
    fn is_done(&self, k: usize) -> bool {
        matches!(self.status[k], Status::Done(_) | Status::Repaired)
    }
}

impl Ctx<'_, '_> {
    fn key(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Queues chunk `(i, j)` if it waits and everything it depends on is done; says whether
    /// it did.
    fn make_ready(&self, sh: &mut Sched, i: usize, j: usize) -> bool {
        let k = self.key(i, j);
        if !matches!(sh.status[k], Status::Waiting)
            || !self.deps(i, j).all(|(a, b)| sh.is_done(self.key(a, b)))
        {
            return false;
        }
        sh.status[k] = Status::Ready;
        sh.ready.push((Self::wave_of(i, j), j, i));
        true
    }

    /// Writes a solved chunk into the canvas, keeping what it covers for a rollback.
    fn commit_chunk(
        &self,
        sh: &mut Sched,
        i: usize,
        j: usize,
        solve: Rect,
        tiles: Vec<usize>,
        stats: SolveStats,
    ) {
        let keep = self.chunk_rect(i, j);
        let before = keep
            .cells()
            .map(|(x, y)| sh.canvas.tiles[sh.canvas.index(x, y)])
            .collect();
        sh.canvas.commit(solve, keep, &tiles);
        let k = self.key(i, j);
        sh.status[k] = Status::Done(Committed {
            solve,
            tiles,
            before,
            stats,
        });
    }

    /// The ready chunk to solve next, as an index into `sh.ready`: the lowest wave (the
    /// longest path still ahead of it), only up to the failed wave while a failure waits for
    /// its repair. The order does not change the result, only how busy the threads are.
    fn pick(&self, sh: &Sched) -> Option<usize> {
        let allowed = |t: usize| sh.failed_wave.is_none_or(|f| t <= f);
        let key = |&(t, j, i): &(usize, usize, usize)| {
            #[cfg(test)]
            if self.ahead {
                return (usize::MAX - t, j, i);
            }
            (t, j, i)
        };
        (0..sh.ready.len())
            .filter(|&k| allowed(sh.ready[k].0))
            .min_by_key(|&k| key(&sh.ready[k]))
    }

    /// One worker job: takes the lowest-wave ready chunk (if the barrier allows it), solves it
    /// outside the lock, commits it and queues what it unblocks; the job that leaves nothing
    /// running with a failure pending runs the repair barrier.
    fn job<'s>(&'s self, scope: &rayon::Scope<'s>, shared: &'s Mutex<Sched>) {
        let lock = || shared.lock().unwrap_or_else(|e| e.into_inner());
        let (i, j, solve, sub) = {
            let mut sh = lock();
            if sh.error.is_some() {
                return;
            }
            let Some(pick) = self.pick(&sh) else {
                return;
            };
            let (_, j, i) = sh.ready.swap_remove(pick);
            let k = self.key(i, j);
            sh.status[k] = Status::Running;
            sh.running += 1;
            let (solve, sub) = self.chunk_problem(i, j, &sh.canvas);
            (i, j, solve, sub)
        };
        let (_, _, tiles, stats) = self.run(i, j, solve, &sub);
        drop(sub);
        let mut sh = lock();
        sh.running -= 1;
        let mut spawn = 0;
        match tiles {
            Some(tiles) => {
                self.commit_chunk(&mut sh, i, j, solve, tiles, stats);
                for (a, b) in self.dependents(i, j) {
                    spawn += self.make_ready(&mut sh, a, b) as usize;
                }
            }
            None => {
                let k = self.key(i, j);
                sh.status[k] = Status::Failed(stats);
                let t = Self::wave_of(i, j);
                sh.failed_wave = Some(sh.failed_wave.map_or(t, |f| f.min(t)));
            }
        }
        if let Some(f) = sh.failed_wave {
            if sh.running == 0 && self.pick(&sh).is_none() && sh.error.is_none() {
                spawn = self.barrier(&mut sh, f);
            }
        }
        drop(sh);
        for _ in 0..spawn {
            scope.spawn(move |s| self.job(s, shared));
        }
    }

    /// The repair barrier at wave `f`, the lowest with a failed chunk, once every chunk of the
    /// waves up to `f` is done or failed and none runs: the chunks of later waves are rolled
    /// back, so that the canvas is what the wave order has after wave `f`; the failed chunks
    /// of wave `f` are repaired in chunk order; the rolled-back chunks whose problem reads
    /// no repaired cell and whose dependencies stand are committed again (their problem is
    /// unchanged, so their tiles are what a new solve would give), the others wait to be
    /// solved again. Returns the number of chunks queued.
    fn barrier(&self, sh: &mut Sched, f: usize) -> usize {
        // roll back every later chunk, latest commit position first (their cells are disjoint)
        let mut later: Vec<(usize, usize, usize)> = Vec::new();
        for j in 0..self.ny {
            for i in 0..self.nx {
                let k = self.key(i, j);
                let t = Self::wave_of(i, j);
                if t > f {
                    later.push((t, j, i));
                }
                if t > f || matches!(sh.status[k], Status::Ready) {
                    let old = std::mem::replace(&mut sh.status[k], Status::Waiting);
                    if let Status::Done(c) = old {
                        let keep = self.chunk_rect(i, j);
                        for ((x, y), &b) in keep.cells().zip(&c.before) {
                            let idx = sh.canvas.index(x, y);
                            sh.canvas.tiles[idx] = b;
                        }
                        sh.status[k] = Status::Done(c);
                    }
                }
            }
        }
        sh.ready.clear();
        // repair wave f's failures in chunk order (ascending j)
        let mut repaired = Vec::new();
        let failed: Vec<(usize, usize)> = (0..self.ny)
            .filter_map(|j| {
                let i = f.checked_sub(2 * j)?;
                (i < self.nx).then_some((i, j))
            })
            .filter(|&(i, j)| matches!(sh.status[self.key(i, j)], Status::Failed(_)))
            .collect();
        for (i, j) in failed {
            let k = self.key(i, j);
            if let Status::Failed(s) = std::mem::replace(&mut sh.status[k], Status::Repaired) {
                add(&mut sh.stats, &s);
                sh.solves += 1;
            }
            let mut stats = SolveStats::default();
            let result = self.recover(i, j, &mut sh.canvas, &mut stats);
            add(&mut sh.stats, &stats);
            match result {
                Ok((solves, region)) => {
                    sh.solves += solves;
                    repaired.push(region);
                }
                Err(e) => {
                    sh.error = Some(e);
                    return 0;
                }
            }
        }
        sh.failed_wave = None;
        // commit the rolled-back chunks again where nothing they read changed, in wave order
        later.sort_unstable();
        for &(_, j, i) in &later {
            let k = self.key(i, j);
            let Status::Done(_) = sh.status[k] else {
                sh.status[k] = Status::Waiting;
                continue;
            };
            let read = self.read_rect(i, j);
            let stands = !repaired.iter().any(|r| r.intersects(&read))
                && self.deps(i, j).all(|(a, b)| sh.is_done(self.key(a, b)));
            let Status::Done(c) = std::mem::replace(&mut sh.status[k], Status::Waiting) else {
                unreachable!("matched above");
            };
            if stands {
                self.commit_chunk(sh, i, j, c.solve, c.tiles, c.stats);
            }
        }
        let mut queued = 0;
        for j in 0..self.ny {
            for i in 0..self.nx {
                queued += self.make_ready(sh, i, j) as usize;
            }
        }
        queued
    }
}

/// Solves `problem` in chunks of `chunk` × `chunk` cells (see the module documentation), each
/// chunk started on the current rayon pool once its west and south neighbours are committed;
/// the result does not depend on the number of threads. The problem's restrictions and exclusions hold as in [`super::solve`]
/// and every neighbour pair is compatible. Fails only as [`super::solve`] fails on the whole
/// grid (the last resort of a repair), or for a chunk edge outside [`CHUNK_RANGE`].
/// `stats.attempts` counts every try of every chunk and repair, less one per solve, plus
/// one: 1 when every chunk solved at its first attempt.
///
/// ```
/// use terraingen::wfc::{chunked::solve_chunked, Problem, Rules, SolveOptions};
/// let rules = Rules::from_predicate(4, |a, _, b| a.abs_diff(b) <= 1);
/// let problem = Problem { rules: &rules, width: 30, height: 20, weights: vec![1.0; 4],
///                         restrictions: vec![(0, vec![0])], excluded: vec![] };
/// let s = solve_chunked(&problem, 5, &SolveOptions::default(), 8).unwrap();
/// assert_eq!((s.tiles.len(), s.tiles[0]), (600, 0));
/// ```
pub fn solve_chunked(
    problem: &Problem,
    seed: u64,
    options: &SolveOptions,
    chunk: usize,
) -> Result<Solution, WfcError> {
    let ctx = Ctx::new(problem, seed, options, chunk)?;
    // the last resort of a repair is the whole grid
    check_memory(problem)?;
    schedule(&ctx)
}

/// Solves the chunks of `ctx` with the scheduler (see [`solve_chunked`]).
fn schedule(ctx: &Ctx) -> Result<Solution, WfcError> {
    let problem = ctx.p;
    let mut sched = Sched {
        canvas: Canvas::new(ctx.grid()),
        status: (0..ctx.nx * ctx.ny).map(|_| Status::Waiting).collect(),
        ready: Vec::new(),
        running: 0,
        failed_wave: None,
        stats: SolveStats::default(),
        solves: 0,
        error: None,
    };
    let mut first = 0;
    for j in 0..ctx.ny {
        for i in 0..ctx.nx {
            first += ctx.make_ready(&mut sched, i, j) as usize;
        }
    }
    let shared = Mutex::new(sched);
    rayon::scope(|s| {
        for _ in 0..first {
            let shared = &shared;
            s.spawn(move |s| ctx.job(s, shared));
        }
    });
    let sh = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = sh.error {
        return Err(e);
    }
    let mut stats = sh.stats;
    let mut solves = sh.solves;
    for s in &sh.status {
        match s {
            Status::Done(c) => {
                add(&mut stats, &c.stats);
                solves += 1;
            }
            Status::Repaired => {}
            _ => unreachable!("every chunk is solved or repaired once the scheduler ends"),
        }
    }
    stats.attempts = stats.attempts.saturating_sub(solves) + 1;
    debug_assert!(sh.canvas.tiles.iter().all(|&t| t != FREE));
    Ok(Solution {
        width: problem.width,
        height: problem.height,
        tiles: sh.canvas.tiles.iter().map(|&t| t as usize).collect(),
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wfc::solver::tests::check;
    use crate::wfc::Rules;

    /// The wave order the scheduler reproduces: waves one after the other, each in parallel,
    /// repairs right after their wave.
    fn solve_waves(ctx: &Ctx) -> Result<Solution, WfcError> {
        let problem = ctx.p;
        let mut canvas = Canvas::new(ctx.grid());
        let mut stats = SolveStats::default();
        let mut solves = 0;
        for t in 0..ctx.nx + 2 * ctx.ny {
            solves += ctx.wave(t, &mut canvas, &mut stats)?;
        }
        stats.attempts = stats.attempts.saturating_sub(solves) + 1;
        Ok(Solution {
            width: problem.width,
            height: problem.height,
            tiles: canvas.tiles.iter().map(|&t| t as usize).collect(),
            stats,
        })
    }

    fn on_threads<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a thread pool")
            .install(f)
    }

    #[test]
    fn the_scheduler_gives_the_wave_order_grid_on_one_and_two_threads() {
        // some chunks fail every try, so repairs happen in many waves and the barrier rolls
        // back and commits again the chunks solved ahead of it
        let rules = Rules::from_predicate(6, |a, _, b| a.abs_diff(b) <= 1);
        type Fail = fn(usize, usize, Option<u32>) -> bool;
        let fails: [Fail; 4] = [
            |_, _, _| false,
            |i, j, level| level.is_none() && (i * 7 + j * 3) % 5 == 0,
            |i, j, level| level.is_none() && ((i + j) % 3 == 1 || (i, j) == (0, 0)),
            // repairs that need levels 2 and 3, reaching into chunks solved ahead
            |i, j, level| (i * 5 + j) % 7 == 3 && level.is_none_or(|l| l < 2 + (i + j) as u32 % 2),
        ];
        for (w, h, seed) in [(40, 30, 1), (57, 41, 2), (33, 64, 3), (64, 64, 4)] {
            let p = Problem {
                rules: &rules,
                width: w,
                height: h,
                weights: vec![1.0, 2.0, 1.0, 0.5, 1.0, 1.0],
                restrictions: vec![(0, vec![0]), (w * h - 1, vec![5])],
                excluded: vec![],
            };
            let opts = SolveOptions::default();
            for (k, &fail) in fails.iter().enumerate() {
                let mut ctx = Ctx::new(&p, seed, &opts, 8).unwrap();
                ctx.force_fail = fail;
                let reference = on_threads(2, || solve_waves(&ctx)).unwrap();
                check(&rules, &reference);
                assert_eq!(reference.tiles[0], 0);
                assert_eq!(reference.tiles[w * h - 1], 5);
                if k > 0 {
                    assert!(reference.stats.attempts > 1, "{:?}", reference.stats);
                }
                for (threads, ahead) in [(1, false), (2, false), (3, false), (1, true), (2, true)] {
                    ctx.ahead = ahead;
                    let s = on_threads(threads, || schedule(&ctx)).unwrap();
                    assert_eq!(
                        s, reference,
                        "{w}x{h} seed {seed} rule {k}, {threads} threads, ahead {ahead}"
                    );
                }
            }
        }
    }
}
