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
//! look-ahead margin of `max(2, C/8)` cells to the east and north, which is dropped: the cells
//! it leaves at its east edge are chosen so that the next chunk still has tiles for the cells
//! where its west and south neighbours meet. Two chunks of one wave never touch (they are two
//! columns apart or in rows two apart), so a wave runs in parallel (rayon) and its results are
//! committed in chunk order: the grid does not depend on the thread count. Seeds:
//! `hash(seed, i, j, retry)` per chunk.
//!
//! Every neighbour pair is compatible: inside a chunk by the solver, across a chunk's edge
//! because its edge cells are restricted to the tiles compatible with the solved cells beyond.
//! The problem's restrictions (fixed cells, border, spawn tile), exclusions and weights hold in
//! every chunk that contains the cells they name.
//!
//! A chunk's search is short (at most 2 attempts from a budget of 100 backtracks); a chunk that
//! fails is tried with [`RETRIES`] further seeds, then **repaired**, right after its wave: it is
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
//! otherwise it holds the grid's tiles and one chunk's search state per thread.

use std::sync::OnceLock;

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
    tables: Tables,
    /// `(cell, index into p.restrictions)`, sorted by cell
    by_cell: Vec<(usize, usize)>,
    /// per `d * n_labels + m`: the tiles whose side `d` may face a neighbour's label `m`
    facing: Vec<OnceLock<Vec<usize>>>,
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
            tables: Tables::new(p.rules),
            by_cell,
            facing: (0..SIDES * p.rules.n_labels)
                .map(|_| OnceLock::new())
                .collect(),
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

    /// Solves `rect` with the cells `fixed` names just outside it as constraints, and the
    /// problem's restrictions inside it; the cells `fixed` names inside it are kept if
    /// `inside_fixed`, else free.
    fn solve_rect(
        &self,
        rect: Rect,
        fixed: &dyn Fn(usize, usize) -> Option<usize>,
        inside_fixed: bool,
        options: &SolveOptions,
        seed: u64,
    ) -> Piece {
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
        let s = solve_prepared(&sub, seed, options, &self.tables, (rect.x0, rect.y0))?;
        Ok((s.tiles, s.stats))
    }

    /// [`Ctx::solve_rect`] with the piece limits and up to [`RETRIES`] further seeds; keeps the
    /// stats of the failed tries too.
    fn solve_piece(
        &self,
        rect: Rect,
        fixed: &dyn Fn(usize, usize) -> Option<usize>,
        words: [u64; 3],
    ) -> (Option<Vec<usize>>, SolveStats) {
        let mut stats = SolveStats::default();
        for retry in 0..=RETRIES {
            let seed = rng::derive(self.seed, &[TAG, words[0], words[1], words[2], retry]);
            let r = self.solve_rect(rect, fixed, true, &self.piece_options, seed);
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

impl Ctx<'_, '_> {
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

    /// Look-ahead cells around a chunk: `max(2, C / 8)`.
    fn margin(&self) -> usize {
        (self.c / 8).max(2)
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

    /// Solves chunk `(i, j)` against the cells known in `canvas`.
    fn run(&self, i: usize, j: usize, canvas: &Canvas) -> Solved {
        let (solve, keep) = (self.solve_rect_of(i, j), self.chunk_rect(i, j));
        let fixed = |x: usize, y: usize| canvas.get(x, y);
        let (tiles, stats) = self.solve_piece(solve, &fixed, [CHUNK, i as u64, j as u64]);
        (solve, keep, tiles, stats)
    }

    /// Solves the chunks of wave `t` (those with `i + 2 j = t`) in parallel against
    /// `canvas`, commits those that solved, in order, then repairs the others one by one (see
    /// the module documentation). Returns the number of solves.
    fn wave(&self, t: usize, canvas: &mut Canvas, stats: &mut SolveStats) -> Result<u32, WfcError> {
        let chunks: Vec<(usize, usize)> = (0..self.ny)
            .filter_map(|j| {
                let i = t.checked_sub(2 * j)?;
                (i < self.nx).then_some((i, j))
            })
            .collect();
        let results: Vec<Solved> = chunks
            .par_iter()
            .map(|&(i, j)| self.run(i, j, canvas))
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
            solves += self.recover(i, j, canvas, stats)?;
        }
        Ok(solves)
    }

    /// Re-solves growing regions around chunk `(i, j)` until one solves; the last is the whole
    /// grid, whose failure is final. Returns the number of solves.
    fn recover(
        &self,
        i: usize,
        j: usize,
        canvas: &mut Canvas,
        stats: &mut SolveStats,
    ) -> Result<u32, WfcError> {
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
            match self.solve_rect(region, &fixed, false, self.options, seed) {
                Ok((tiles, s)) => {
                    add(stats, &s);
                    canvas.commit(region, region, &tiles);
                    return Ok(level + 1);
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

/// Solves `problem` in chunks of `chunk` × `chunk` cells (see the module documentation), the
/// chunks of each pass in parallel on the current rayon pool; the result does not depend on
/// the number of threads. The problem's restrictions and exclusions hold as in [`super::solve`]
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
    let mut canvas = Canvas::new(ctx.grid());
    let mut stats = SolveStats::default();
    let mut solves = 0;
    for t in 0..ctx.nx + 2 * ctx.ny {
        solves += ctx.wave(t, &mut canvas, &mut stats)?;
    }
    stats.attempts = stats.attempts.saturating_sub(solves) + 1;
    debug_assert!(canvas.tiles.iter().all(|&t| t != FREE));
    Ok(Solution {
        width: problem.width,
        height: problem.height,
        tiles: canvas.tiles.iter().map(|&t| t as usize).collect(),
        stats,
    })
}
