//! The search: bitset domains, AC-4 label supports, heap selection, undo log, restarts.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rand::Rng;

use super::rules::{opposite, Rules, SIDES};
use super::WfcError;
use crate::rng;

/// What to solve: a grid, the rules, tile weights and per-cell restrictions.
#[derive(Debug, Clone)]
pub struct Problem<'r> {
    /// The adjacency rules.
    pub rules: &'r Rules,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Selection weight per tile (length `rules.n_tiles()`); non-negative.
    pub weights: Vec<f64>,
    /// `(cell index y * width + x, allowed tiles)`: each listed cell may only take those tiles.
    pub restrictions: Vec<(usize, Vec<usize>)>,
    /// Tiles no cell may take (for example those above a difficulty limit).
    pub excluded: Vec<usize>,
}

/// Search limits.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolveOptions {
    /// Backtracks allowed in the first attempt.
    pub backtrack_budget: u64,
    /// Factor by which the budget grows after each failed attempt.
    pub budget_growth: f64,
    /// Attempts before giving up.
    pub max_attempts: u32,
    /// Edge of the square chunks, in cells, that grids of more than `chunked_above` cells are
    /// solved in (see [`crate::wfc::chunked`]); 8 to 1000. Left out of written configs (the
    /// metadata JSON, `batch.json`, `terraingen config`) at its default, so that files
    /// written before it existed keep their bytes and batch folders stay resumable.
    #[serde(skip_serializing_if = "is_default_chunk")]
    pub chunk: usize,
    /// Grids with more cells than this are solved in chunks, smaller ones in one piece
    /// (0 to 1,000,000; 1,000,000 turns chunking off, since no grid is larger). Left out of
    /// written configs at its default, as `chunk`.
    #[serde(skip_serializing_if = "is_default_chunked_above")]
    pub chunked_above: usize,
}

fn is_default_chunk(c: &usize) -> bool {
    *c == SolveOptions::default().chunk
}

fn is_default_chunked_above(c: &usize) -> bool {
    *c == SolveOptions::default().chunked_above
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            backtrack_budget: 1000,
            budget_growth: 2.0,
            max_attempts: 8,
            chunk: 32,
            chunked_above: 128 * 128,
        }
    }
}

/// How the search went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SolveStats {
    /// Attempts made (1 = solved without a restart).
    pub attempts: u32,
    /// Backtracks over all attempts.
    pub backtracks: u64,
    /// Choices made in the successful attempt.
    pub decisions: u64,
}

/// A solved grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Solution {
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Tile per cell, row-major (`tiles[y * width + x]`).
    pub tiles: Vec<usize>,
    /// Search statistics.
    pub stats: SolveStats,
}

/// Solves `problem` deterministically for `seed`.
///
/// ```
/// use terraingen::wfc::{solve, Problem, Rules, SolveOptions};
/// // tiles 0..3 along a line: neighbours differ by at most one
/// let rules = Rules::from_predicate(3, |a, _, b| a.abs_diff(b) <= 1);
/// let problem = Problem { rules: &rules, width: 8, height: 8, weights: vec![1.0; 3],
///                         restrictions: vec![(0, vec![0]), (63, vec![2])], excluded: vec![] };
/// let s = solve(&problem, 42, &SolveOptions::default()).unwrap();
/// assert_eq!((s.tiles[0], s.tiles[63]), (0, 2));
/// ```
pub fn solve(problem: &Problem, seed: u64, options: &SolveOptions) -> Result<Solution, WfcError> {
    validate(problem)?;
    check_memory(problem)?;
    solve_prepared(problem, seed, options, problem.rules.tables(), (0, 0))
}

/// Checks the tile count, the grid and the weights of `problem`.
pub(super) fn validate(problem: &Problem) -> Result<(), WfcError> {
    let rules = problem.rules;
    if rules.n_tiles == 0 || rules.n_tiles > MAX_TILES {
        return Err(WfcError::Invalid(format!(
            "{} tiles; the solver takes 1 to {MAX_TILES}",
            rules.n_tiles
        )));
    }
    if problem.width == 0 || problem.height == 0 {
        return Err(WfcError::Invalid(format!(
            "grid {}x{} has no cells",
            problem.width, problem.height
        )));
    }
    if problem.weights.len() != rules.n_tiles
        || problem
            .weights
            .iter()
            .any(|w| !(w.is_finite() && *w >= 0.0))
        || !problem.weights.iter().sum::<f64>().is_finite()
    {
        return Err(WfcError::Invalid(
            "weights must be one finite non-negative number per tile, with a finite sum".into(),
        ));
    }
    Ok(())
}

/// [`solve`] on a validated problem with tables built for its rules. `origin` is the position
/// of the problem's cell (0, 0) in a larger grid, used only to name cells in errors.
pub(super) fn solve_prepared(
    problem: &Problem,
    seed: u64,
    options: &SolveOptions,
    tables: &Tables,
    origin: (usize, usize),
) -> Result<Solution, WfcError> {
    let mut base = State::new(problem, tables);
    base.origin = origin;
    base.initial_propagation(problem)?;
    let mut budget = options.backtrack_budget.max(1) as f64;
    let mut total_backtracks = 0;
    let attempts = options.max_attempts.max(1);
    // every attempt starts from the propagated start: the first finds it in place, the others
    // once the failed attempt is undone (no copy of the state is made)
    let mut st = base;
    for attempt in 0..attempts {
        if attempt > 0 {
            st.restart();
        }
        let attempt_seed = rng::derive(seed, &[rng::tag::WFC, attempt as u64]);
        let outcome = st.search(problem, attempt_seed, budget as u64);
        total_backtracks += st.backtracks;
        match outcome {
            Outcome::Solved => {
                let tiles = (0..st.cells)
                    .map(|c| st.first_tile(c).expect("a solved cell has one tile"))
                    .collect();
                return Ok(Solution {
                    width: problem.width,
                    height: problem.height,
                    tiles,
                    stats: SolveStats {
                        attempts: attempt + 1,
                        backtracks: total_backtracks,
                        decisions: st.decisions,
                    },
                });
            }
            Outcome::Exhausted => {
                return Err(WfcError::Unsatisfiable(
                    "the search tried every alternative and none fits".into(),
                ))
            }
            Outcome::OutOfBudget => budget *= options.budget_growth.max(1.0),
        }
    }
    Err(WfcError::GaveUp {
        attempts,
        backtracks: total_backtracks,
    })
}

enum Outcome {
    Solved,
    OutOfBudget,
    Exhausted,
}

/// Most bytes the solver's tables, its search state and the trail that undoes it (budgeted
/// as a second state) may take: 4 GiB. Per cell a state holds a domain bitset (one bit
/// per tile), a 16-bit support count per side and label and a bit per side and label (the
/// labels present), so the size grows with cells × (tiles / 8 + 8.5 × labels); it is
/// checked before anything is allocated.
pub const MAX_SOLVER_BYTES: u64 = 4 << 30;

/// Bytes [`solve`] needs for `problem` (see [`MAX_SOLVER_BYTES`]), in `f64` so that no size
/// overflows.
pub fn solver_bytes(problem: &Problem) -> f64 {
    let (t, nl) = (problem.rules.n_tiles as f64, problem.rules.n_labels as f64);
    let words = (t / 64.0).ceil();
    let cells = problem.width as f64 * problem.height as f64;
    let label_words = (nl / 64.0).ceil();
    let per_cell = words * 8.0 + SIDES as f64 * (nl * 2.0 + label_words * 8.0) + 9.0;
    let tables = SIDES as f64 * nl * (words * 8.0 + 2.0) + t * 32.0;
    2.0 * cells * per_cell + tables
}

pub(super) fn check_memory(problem: &Problem) -> Result<(), WfcError> {
    let bytes = solver_bytes(problem);
    if bytes <= MAX_SOLVER_BYTES as f64 {
        return Ok(());
    }
    Err(WfcError::TooLarge {
        width: problem.width,
        height: problem.height,
        tiles: problem.rules.n_tiles,
        labels: problem.rules.n_labels,
        bytes: bytes as u64,
    })
}

/// Most tiles the solver takes: support counts are 16-bit.
pub const MAX_TILES: usize = u16::MAX as usize;

/// A cell whose domain ran empty.
struct Contradiction(usize);

/// How far from the cell that ran empty a decision may be and still be taken as its cause.
/// Measured over 130 seeds at 100 x 100 with the default library: radius 1 needed 17
/// restarts, 2 needed 1, 3 needed 4, 4 needed 46.
const BACKJUMP_RADIUS: usize = 2;

/// Per-rules lookup tables shared by every attempt, in the solver's own label numbering.
///
/// When every label faces exactly one label (the rules of tile libraries, whose edge labels
/// pair up one to one), the labels of sides 2 and 3 are renumbered so that label `l` faces
/// label `l`: a cell side's lost labels and its neighbour's present ones are then compared as
/// bitsets. The renumbering is internal; the search is the same either way.
pub(super) struct Tables {
    words: usize,
    labels: usize,
    /// words of a label bitset (`n_labels / 64`, rounded up)
    label_words: usize,
    /// label masks: `masks[(d * n_labels + l) * words ..][..words]`
    masks: Vec<u64>,
    /// per tile and side: offset `d * n_labels + label` into a cell's support counts
    offsets: Vec<[u32; SIDES]>,
    /// per tile and side: bit `d * label_words * 64 + label` of a cell's label bitsets
    bits: Vec<[u32; SIDES]>,
    /// tiles per (side, label), the initial support count of every cell
    totals: Vec<u16>,
    /// the labels some tile has, per side (bits of `bits`), every cell's initial presence
    present: Vec<u64>,
    /// `compat` in the solver's numbering: the labels facing label `l` on side `d`
    compat: [Vec<Vec<u32>>; SIDES],
    /// whether label `l` faces exactly label `l` on every side (the renumbering applied)
    identity: bool,
}

impl Tables {
    pub(super) fn new(rules: &Rules) -> Tables {
        Tables::build(rules, true)
    }

    /// The tables of `rules`, renumbered (type docs) if `renumber` and the labels pair up one
    /// to one.
    fn build(rules: &Rules, renumber: bool) -> Tables {
        let (t, nl) = (rules.n_tiles, rules.n_labels);
        let words = t.div_ceil(64);
        let label_words = nl.div_ceil(64);
        let one_to_one =
            renumber && (0..SIDES).all(|d| rules.compat[d].iter().all(|c| c.len() == 1));
        // renumbering per side: sides 0 and 1 keep theirs, the label facing `l` becomes `l`
        let mut renumber: [Vec<u32>; SIDES] = std::array::from_fn(|_| (0..nl as u32).collect());
        if one_to_one {
            for d in 0..2 {
                for l in 0..nl {
                    renumber[opposite(d)][rules.compat[d][l][0] as usize] = l as u32;
                }
            }
        }
        let compat: [Vec<Vec<u32>>; SIDES] = std::array::from_fn(|d| {
            let mut c = vec![Vec::new(); nl];
            for (l, list) in rules.compat[d].iter().enumerate() {
                c[renumber[d][l] as usize] = list
                    .iter()
                    .map(|&m| renumber[opposite(d)][m as usize])
                    .collect();
            }
            c
        });
        let identity = (0..SIDES).all(|d| {
            compat[d]
                .iter()
                .enumerate()
                .all(|(l, c)| c.as_slice() == [l as u32])
        });
        let mut masks = vec![0u64; SIDES * nl * words];
        let mut totals = vec![0u16; SIDES * nl];
        let mut offsets = vec![[0u32; SIDES]; t];
        let mut bits = vec![[0u32; SIDES]; t];
        let mut present = vec![0u64; SIDES * label_words];
        for tile in 0..t {
            for d in 0..SIDES {
                let l = renumber[d][rules.label[d][tile] as usize] as usize;
                masks[(d * nl + l) * words + tile / 64] |= 1 << (tile % 64);
                totals[d * nl + l] += 1;
                offsets[tile][d] = (d * nl + l) as u32;
                bits[tile][d] = (d * label_words * 64 + l) as u32;
                set_bit(&mut present, bits[tile][d] as usize);
            }
        }
        Tables {
            words,
            labels: nl,
            label_words,
            masks,
            offsets,
            bits,
            totals,
            present,
            compat,
            identity,
        }
    }

    /// The tiles with label `l` on side `d`.
    fn mask(&self, d: usize, l: usize) -> &[u64] {
        &self.masks[(d * self.labels + l) * self.words..][..self.words]
    }
}

/// Sets bit `b` of `bits`.
fn set_bit(bits: &mut [u64], b: usize) {
    bits[b / 64] |= 1 << (b % 64);
}

/// The indices of the set bits of a bitset given word by word, in increasing order.
fn ones(words: impl Iterator<Item = u64>) -> impl Iterator<Item = usize> {
    words.enumerate().flat_map(|(w, bits)| {
        let mut b = bits;
        std::iter::from_fn(move || {
            (b != 0).then(|| {
                let i = w * 64 + b.trailing_zeros() as usize;
                b &= b - 1;
                i
            })
        })
    })
}

/// Whether bit `b` of `bits` is set.
fn bit(bits: &[u64], b: usize) -> bool {
    bits[b / 64] >> (b % 64) & 1 == 1
}

#[derive(Clone)]
struct State<'r> {
    rules: &'r Rules,
    tables: &'r Tables,
    width: usize,
    height: usize,
    /// where cell (0, 0) sits in a larger grid, for naming cells in errors
    origin: (usize, usize),
    cells: usize,
    words: usize,
    dom: Vec<u64>,
    count: Vec<u32>,
    /// support counts: `sc[(cell * SIDES + d) * n_labels + l]`
    sc: Vec<u16>,
    /// the labels with a non-zero support count, as bitsets: `present[(cell * SIDES + d) *
    /// label_words ..][..label_words]`
    present: Vec<u64>,
    trail: Vec<(u32, u64)>,
    logging: bool,
    /// Pending propagation, one block per `ban` call that ran a label's count to zero (or
    /// per run of such calls on one cell): the cell, and its lost labels per side as bitsets
    /// (`lost[k * SIDES * label_words ..]` for block `k`). Processed last in, first out.
    blocks: Vec<u32>,
    lost: Vec<u64>,
    heap: BinaryHeap<Reverse<(u32, u32, u32)>>,
    dirty: Vec<bool>,
    dirty_list: Vec<u32>,
    /// scratch: combined ban masks per side
    acc: Vec<u64>,
    /// scratch: support counts before a recount
    old_sc: Vec<u16>,
    /// scratch: the lost labels of the block being propagated
    lost_scratch: Vec<u64>,
    tie: Vec<u32>,
    backtracks: u64,
    decisions: u64,
}

impl<'r> State<'r> {
    fn new(problem: &Problem<'r>, tables: &'r Tables) -> State<'r> {
        let t = problem.rules.n_tiles;
        let words = tables.words;
        let cells = problem.width * problem.height;
        let mut full = vec![!0u64; words];
        if !t.is_multiple_of(64) {
            full[words - 1] = (1u64 << (t % 64)) - 1;
        }
        State {
            rules: problem.rules,
            tables,
            width: problem.width,
            height: problem.height,
            origin: (0, 0),
            cells,
            words,
            dom: full.repeat(cells),
            count: vec![t as u32; cells],
            sc: tables.totals.repeat(cells),
            present: tables.present.repeat(cells),
            trail: Vec::new(),
            logging: false,
            blocks: Vec::new(),
            lost: Vec::new(),
            heap: BinaryHeap::new(),
            dirty: vec![false; cells],
            dirty_list: Vec::new(),
            acc: Vec::new(),
            old_sc: Vec::new(),
            lost_scratch: Vec::new(),
            tie: vec![0; cells],
            backtracks: 0,
            decisions: 0,
        }
    }

    fn neighbour(&self, cell: usize, d: usize) -> Option<usize> {
        let (x, y) = (cell % self.width, cell / self.width);
        match d {
            0 if x + 1 < self.width => Some(cell + 1),
            1 if y + 1 < self.height => Some(cell + self.width),
            2 if x > 0 => Some(cell - 1),
            3 if y > 0 => Some(cell - self.width),
            _ => None,
        }
    }

    /// Chebyshev distance between two cells.
    fn distance(&self, a: usize, b: usize) -> usize {
        let (ax, ay) = (a % self.width, a / self.width);
        let (bx, by) = (b % self.width, b / self.width);
        ax.abs_diff(bx).max(ay.abs_diff(by))
    }

    fn describe(&self, cell: usize) -> String {
        format!(
            "cell ({}, {})",
            self.origin.0 + cell % self.width,
            self.origin.1 + cell / self.width
        )
    }

    /// The lost-label bitsets of the pending block for `cell`: the top block if it is that
    /// cell's (a run of bans on one cell propagates as one block), else a new one.
    fn block_for(&mut self, cell: usize) -> usize {
        block_in(
            &mut self.blocks,
            &mut self.lost,
            cell,
            SIDES * self.tables.label_words,
        )
    }

    /// Sets bit `b` (side `d`, label `l` as `d * label_words * 64 + l`) of the lost labels
    /// of `cell`'s pending block, `block` (pushed by the first call of a `ban`).
    fn mark_lost(&mut self, block: &mut Option<usize>, cell: usize, b: usize) {
        let at = match *block {
            Some(at) => at,
            None => *block.insert(self.block_for(cell)),
        };
        set_bit(&mut self.lost, at * 64 + b);
    }

    /// Bans the tiles in `mask` (one slice of `words` words) from `cell`.
    fn ban(&mut self, cell: usize, mask: &[u64]) -> Result<(), Contradiction> {
        let nl = self.rules.n_labels;
        let (words, lw) = (self.words, self.tables.label_words);
        let row = cell * words;
        let removed_total: u32 = (0..words)
            .map(|w| (self.dom[row + w] & mask[w]).count_ones())
            .sum();
        if removed_total == 0 {
            return Ok(());
        }
        let remaining = self.count[cell] - removed_total;
        // Removing most of a domain (a decision) is cheaper as a recount of what is left.
        let recount = removed_total as usize > remaining as usize + SIDES * nl / 4;
        let mut block = None;
        {
            // the fields this loop touches, borrowed apart (the hot loop of the solver)
            let tables = self.tables;
            let dom = &mut self.dom[row..row + words];
            let sc = &mut self.sc[cell * SIDES * nl..(cell + 1) * SIDES * nl];
            let (blocks, lost, trail) = (&mut self.blocks, &mut self.lost, &mut self.trail);
            for (w, (&m, d)) in mask.iter().zip(dom.iter_mut()).enumerate() {
                let old = *d;
                let removed = old & m;
                if removed == 0 {
                    continue;
                }
                if self.logging {
                    trail.push(((row + w) as u32, old));
                }
                *d = old & !m;
                if recount {
                    continue;
                }
                let mut bits = removed;
                while bits != 0 {
                    let tile = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    // the sides by index, not a zip of the two tables: the loop unrolls
                    let offsets = &tables.offsets[tile];
                    for d in 0..SIDES {
                        let c = &mut sc[offsets[d] as usize];
                        *c -= 1;
                        if *c == 0 {
                            let at = *block
                                .get_or_insert_with(|| block_in(blocks, lost, cell, SIDES * lw));
                            // bit `b` of the block at word `at`, without a sub-slice
                            set_bit(lost, at * 64 + tables.bits[tile][d] as usize);
                        }
                    }
                }
            }
        }
        if recount {
            let mut old_sc = std::mem::take(&mut self.old_sc);
            let sc = &mut self.sc[cell * SIDES * nl..(cell + 1) * SIDES * nl];
            old_sc.clear();
            old_sc.extend_from_slice(sc);
            sc.iter_mut().for_each(|c| *c = 0);
            for w in 0..words {
                let mut bits = self.dom[row + w];
                while bits != 0 {
                    let tile = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    for &o in &self.tables.offsets[tile] {
                        sc[o as usize] += 1;
                    }
                }
            }
            for d in 0..SIDES {
                for l in 0..nl {
                    let k = d * nl + l;
                    if old_sc[k] > 0 && self.sc[cell * SIDES * nl + k] == 0 {
                        self.mark_lost(&mut block, cell, d * lw * 64 + l);
                    }
                }
            }
            self.old_sc = old_sc;
        }
        if let Some(at) = block {
            // the labels lost by this call, and by the calls on this cell merged into its
            // block (already gone), are the labels the cell no longer has
            let present = &mut self.present[cell * SIDES * lw..][..SIDES * lw];
            for (p, &l) in present.iter_mut().zip(&self.lost[at..at + SIDES * lw]) {
                *p &= !l;
            }
        }
        self.count[cell] = remaining;
        if remaining == 0 {
            return Err(Contradiction(cell));
        }
        if !self.dirty[cell] {
            self.dirty[cell] = true;
            self.dirty_list.push(cell as u32);
        }
        Ok(())
    }

    /// Queues every cell changed since the last flush for selection (one heap entry each).
    fn flush_dirty(&mut self, requeue: bool) {
        for c in std::mem::take(&mut self.dirty_list) {
            let c = c as usize;
            self.dirty[c] = false;
            if requeue && self.count[c] > 1 {
                self.heap
                    .push(Reverse((self.count[c], self.tie[c], c as u32)));
            }
        }
    }

    /// Drops every pending block.
    fn clear_blocks(&mut self) {
        self.blocks.clear();
        self.lost.clear();
    }

    fn propagate(&mut self) -> Result<(), Contradiction> {
        let (words, lw) = (self.words, self.tables.label_words);
        let stride = SIDES * lw;
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        acc.resize(SIDES * words, 0);
        let mut lost = std::mem::take(&mut self.lost_scratch);
        // Each block becomes at most one combined ban per neighbour: on side `d` the
        // neighbour loses the labels facing a label the cell lost, that it still has, and
        // that no label the cell still has faces.
        while let Some(c) = self.blocks.pop() {
            let c = c as usize;
            let at = self.blocks.len() * stride;
            lost.clear();
            lost.extend_from_slice(&self.lost[at..at + stride]);
            self.lost.truncate(at);
            let nbr: [Option<usize>; SIDES] = std::array::from_fn(|d| self.neighbour(c, d));
            let mut any = [false; SIDES];
            for d in 0..SIDES {
                if let Some(n) = nbr[d] {
                    let acc_d = &mut acc[d * words..(d + 1) * words];
                    any[d] = self.faced_loss(c, n, d, &lost[d * lw..(d + 1) * lw], acc_d);
                }
            }
            for d in 0..SIDES {
                if !any[d] {
                    continue;
                }
                let n = nbr[d].expect("only sides with a neighbour accumulate");
                let result = self.ban(n, &acc[d * words..(d + 1) * words]);
                acc[d * words..(d + 1) * words]
                    .iter_mut()
                    .for_each(|a| *a = 0);
                if let Err(e) = result {
                    self.clear_blocks();
                    self.acc = acc;
                    self.lost_scratch = lost;
                    return Err(e);
                }
            }
        }
        self.acc = acc;
        self.lost_scratch = lost;
        Ok(())
    }

    /// Sets `acc` (all zero) to a ban of neighbour `n` of cell `c` on side `d` that removes
    /// exactly the neighbour's tiles whose label on the facing side faces a label in `lost`
    /// (labels `c` lost on side `d`) and no label `c` still has there; returns whether there
    /// are any.
    fn faced_loss(&self, c: usize, n: usize, d: usize, lost: &[u64], acc: &mut [u64]) -> bool {
        let lw = self.tables.label_words;
        let od = opposite(d);
        let theirs = &self.present[(n * SIDES + od) * lw..][..lw];
        if self.tables.identity {
            // label l faces only label l: the neighbour loses the lost labels it still has.
            // Its tiles all carry labels it has, so banning the complement of the labels it
            // keeps removes the same tiles: whichever takes fewer masks is used.
            let lose = |w: usize| lost[w] & theirs[w];
            // nothing to lose, the common case, is found without counting
            if (0..lw).all(|w| lose(w) == 0) {
                return false;
            }
            let (n_lose, n_have) = (0..lw).fold((0, 0), |(a, b), w| {
                (a + lose(w).count_ones(), b + theirs[w].count_ones())
            });
            let keep = n_lose * 2 > n_have;
            let labels = (0..lw).map(|w| if keep { theirs[w] & !lost[w] } else { lose(w) });
            for l in ones(labels) {
                acc.iter_mut()
                    .zip(self.tables.mask(od, l))
                    .for_each(|(a, &m)| *a |= m);
            }
            if keep {
                acc.iter_mut().for_each(|a| *a = !*a);
            }
            return true;
        }
        let own = &self.present[(c * SIDES + d) * lw..][..lw];
        let mut any = false;
        for l in ones(lost.iter().copied()) {
            for &l2 in &self.tables.compat[d][l] {
                let l2 = l2 as usize;
                // skip when the neighbour has no tile with that label left, or when another
                // label of this cell still faces it
                if !bit(theirs, l2)
                    || self.tables.compat[od][l2]
                        .iter()
                        .any(|&l3| bit(own, l3 as usize))
                {
                    continue;
                }
                acc.iter_mut()
                    .zip(self.tables.mask(od, l2))
                    .for_each(|(a, &m)| *a |= m);
                any = true;
            }
        }
        any
    }

    fn initial_propagation(&mut self, problem: &Problem) -> Result<(), WfcError> {
        let (nl, words) = (self.rules.n_labels, self.words);
        // labels that no tile anywhere can face are banned from every cell with a neighbour there
        let totals = &self.tables.totals;
        for d in 0..SIDES {
            let od = opposite(d);
            let mut unsupported = vec![0u64; words];
            for l in 0..nl {
                let ok = self.tables.compat[d][l]
                    .iter()
                    .any(|&m| totals[od * nl + m as usize] > 0);
                if !ok {
                    let start = (d * nl + l) * words;
                    for (u, m) in unsupported
                        .iter_mut()
                        .zip(&self.tables.masks[start..start + words])
                    {
                        *u |= m;
                    }
                }
            }
            if unsupported.iter().all(|&w| w == 0) {
                continue;
            }
            for c in 0..self.cells {
                if self.neighbour(c, d).is_some() {
                    self.ban(c, &unsupported).map_err(|Contradiction(c)| {
                        WfcError::Unsatisfiable(format!(
                            "no tile can stand at {} (its neighbours' edges match no tile)",
                            self.describe(c)
                        ))
                    })?;
                }
            }
        }
        if !problem.excluded.is_empty() {
            let mut mask = vec![0u64; words];
            for &t in &problem.excluded {
                if t >= self.rules.n_tiles {
                    return Err(WfcError::Invalid(format!("tile {t} does not exist")));
                }
                mask[t / 64] |= 1 << (t % 64);
            }
            for c in 0..self.cells {
                self.ban(c, &mask).map_err(|_| {
                    WfcError::Unsatisfiable(format!(
                        "excluding {} tiles leaves {} no tile",
                        problem.excluded.len(),
                        self.describe(c)
                    ))
                })?;
            }
        }
        for (cell, allowed) in &problem.restrictions {
            if *cell >= self.cells {
                return Err(WfcError::Invalid(format!(
                    "restricted cell {cell} is outside the {}x{} grid",
                    self.width, self.height
                )));
            }
            let mut mask = vec![!0u64; words];
            for &t in allowed {
                if t >= self.rules.n_tiles {
                    return Err(WfcError::Invalid(format!("tile {t} does not exist")));
                }
                mask[t / 64] &= !(1 << (t % 64));
            }
            self.ban(*cell, &mask).map_err(|_| {
                WfcError::Unsatisfiable(format!(
                    "the constraints on {} leave it no tile (its allowed tiles were already \
                     ruled out by its neighbours or the border)",
                    self.describe(*cell)
                ))
            })?;
        }
        self.propagate().map_err(|Contradiction(c)| {
            WfcError::Unsatisfiable(format!(
                "the fixed cells and border constraints conflict: {} is left with no tile that \
                 fits its neighbours",
                self.describe(c)
            ))
        })
    }

    fn first_tile(&self, cell: usize) -> Option<usize> {
        let row = &self.dom[cell * self.words..(cell + 1) * self.words];
        row.iter()
            .enumerate()
            .find(|(_, w)| **w != 0)
            .map(|(i, w)| i * 64 + w.trailing_zeros() as usize)
    }

    fn undo_to(&mut self, len: usize) {
        let (nl, lw) = (self.rules.n_labels, self.tables.label_words);
        let mut touched = Vec::new();
        while self.trail.len() > len {
            let (idx, old) = self.trail.pop().expect("trail longer than len");
            let idx = idx as usize;
            let cell = idx / self.words;
            let w = idx % self.words;
            let restored = old & !self.dom[idx];
            self.dom[idx] = old;
            self.count[cell] += restored.count_ones();
            let mut bits = restored;
            while bits != 0 {
                let tile = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                for d in 0..SIDES {
                    let k = cell * SIDES * nl + self.tables.offsets[tile][d] as usize;
                    if self.sc[k] == 0 {
                        let b = self.tables.bits[tile][d] as usize;
                        set_bit(&mut self.present[cell * SIDES * lw..], b);
                    }
                    self.sc[k] += 1;
                }
            }
            touched.push(cell);
        }
        touched.sort_unstable();
        touched.dedup();
        for cell in touched {
            if self.count[cell] > 1 {
                self.heap
                    .push(Reverse((self.count[cell], self.tie[cell], cell as u32)));
            }
        }
    }

    /// Undoes a search back to the propagated start it began from, with its counters at 0.
    fn restart(&mut self) {
        self.undo_to(0);
        self.clear_blocks();
        self.heap.clear();
        self.flush_dirty(false);
        self.logging = false;
        self.backtracks = 0;
        self.decisions = 0;
    }

    fn pick_cell(&mut self) -> Option<usize> {
        while let Some(Reverse((cnt, _, cell))) = self.heap.pop() {
            let cell = cell as usize;
            if cnt == self.count[cell] && cnt > 1 {
                return Some(cell);
            }
        }
        None
    }

    fn pick_tile(&self, cell: usize, weights: &[f64], rng: &mut impl Rng) -> usize {
        let row = &self.dom[cell * self.words..(cell + 1) * self.words];
        let tiles = || ones(row.iter().copied());
        let total: f64 = tiles().map(|t| weights[t]).sum();
        if total > 0.0 {
            let mut r = rng.random::<f64>() * total;
            let mut last = 0;
            for t in tiles() {
                if weights[t] > 0.0 {
                    last = t;
                    r -= weights[t];
                    if r < 0.0 {
                        return t;
                    }
                }
            }
            last
        } else {
            let k = rng.random_range(0..self.count[cell] as usize);
            tiles().nth(k).expect("count matches the domain")
        }
    }

    fn search(&mut self, problem: &Problem, seed: u64, budget: u64) -> Outcome {
        let mut rng = rng::stream(seed, &[]);
        for c in 0..self.cells {
            self.tie[c] = rng::derive(seed, &[c as u64]) as u32;
        }
        self.heap.clear();
        self.flush_dirty(false);
        for c in 0..self.cells {
            if self.count[c] > 1 {
                self.heap
                    .push(Reverse((self.count[c], self.tie[c], c as u32)));
            }
        }
        self.logging = true;
        let mut frames: Vec<(usize, usize, usize)> = Vec::new(); // (trail length, cell, tile)
        let mut single = vec![0u64; self.words];
        let mut jumped = false;
        while let Some(cell) = self.pick_cell() {
            let tile = self.pick_tile(cell, &problem.weights, &mut rng);
            self.decisions += 1;
            frames.push((self.trail.len(), cell, tile));
            single.iter_mut().for_each(|w| *w = !0);
            single[tile / 64] &= !(1 << (tile % 64));
            let mut result = self.ban(cell, &single).and_then(|_| self.propagate());
            while let Err(Contradiction(empty)) = result {
                self.clear_blocks();
                self.flush_dirty(false);
                self.backtracks += 1;
                if self.backtracks > budget {
                    return Outcome::OutOfBudget;
                }
                // Backjump: undo to the latest decision near the cell that ran empty (the
                // decisions in between, elsewhere on the grid, did not cause it) and ban it.
                let near = frames
                    .iter()
                    .rposition(|&(_, c, _)| self.distance(c, empty) <= BACKJUMP_RADIUS);
                if let Some(k) = near {
                    jumped |= k + 1 < frames.len();
                    frames.truncate(k + 1);
                }
                let Some((len, cell, tile)) = frames.pop() else {
                    return if jumped {
                        Outcome::OutOfBudget
                    } else {
                        Outcome::Exhausted
                    };
                };
                self.undo_to(len);
                single.iter_mut().for_each(|w| *w = 0);
                single[tile / 64] |= 1 << (tile % 64);
                result = self.ban(cell, &single).and_then(|_| self.propagate());
            }
            self.flush_dirty(true);
        }
        Outcome::Solved
    }
}

/// The pending block of lost labels of `cell` (`stride` words), pushed onto `blocks` and
/// `lost` unless it is the last one already: its offset in `lost`.
fn block_in(blocks: &mut Vec<u32>, lost: &mut Vec<u64>, cell: usize, stride: usize) -> usize {
    if blocks.last() != Some(&(cell as u32)) {
        blocks.push(cell as u32);
        lost.resize(lost.len() + stride, 0);
    }
    (blocks.len() - 1) * stride
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::wfc::Side;

    /// Asserts that every pair of neighbours in `s` is compatible under `rules`.
    pub(crate) fn check(rules: &Rules, s: &Solution) {
        for y in 0..s.height {
            for x in 0..s.width {
                let a = s.tiles[y * s.width + x];
                if x + 1 < s.width {
                    assert!(rules.compatible(a, Side::PosX, s.tiles[y * s.width + x + 1]));
                }
                if y + 1 < s.height {
                    assert!(rules.compatible(a, Side::PosY, s.tiles[(y + 1) * s.width + x]));
                }
            }
        }
    }

    /// The built-in library and its rules at the default connectivity, 2 m tiles.
    fn builtin_rules() -> (crate::TileLibrary, Rules) {
        let library = crate::TileLibrary::default();
        let config = crate::Config::default();
        let c =
            crate::connectivity::Connectivity::new(&library, &config.connectivity, 2.0).unwrap();
        (library, c.rules)
    }

    /// A search undone by `restart` is the propagated start again (domains, counts, support
    /// counts, an empty trail, counters at 0), and searching from it gives what searching from
    /// a fresh copy of the start gives: the attempts after a failed one (which reuse the state
    /// instead of copying the start) are the attempts of a copy.
    #[test]
    fn a_restarted_state_is_the_propagated_start_again() {
        // the built-in library's rules: large grids run into contradictions now and then
        let (library, rules) = builtin_rules();
        let p = Problem {
            rules: &rules,
            width: 60,
            height: 40,
            weights: library.tiles().iter().map(|t| t.weight).collect(),
            restrictions: vec![],
            excluded: vec![],
        };
        let tables = Tables::new(&rules);
        let mut base = State::new(&p, &tables);
        base.initial_propagation(&p).unwrap();
        let mut failed = 0;
        for seed in 0..6 {
            let mut st = base.clone();
            if matches!(st.search(&p, seed, 0), Outcome::OutOfBudget) {
                failed += 1;
            }
            st.restart();
            assert!(st.dom == base.dom && st.count == base.count && st.sc == base.sc);
            assert!(st.present == base.present);
            assert!(st.trail.is_empty() && st.blocks.is_empty() && st.lost.is_empty());
            assert_eq!((st.backtracks, st.decisions), (0, 0));
            let mut fresh = base.clone();
            let (a, b) = (
                st.search(&p, seed + 100, 50),
                fresh.search(&p, seed + 100, 50),
            );
            assert_eq!(matches!(a, Outcome::Solved), matches!(b, Outcome::Solved));
            assert!(st.dom == fresh.dom && st.sc == fresh.sc);
            assert_eq!(
                (st.backtracks, st.decisions),
                (fresh.backtracks, fresh.decisions)
            );
        }
        assert!(failed >= 2, "{failed} searches ran out of their budget");
    }

    /// Propagating by label bitsets in the renumbered labels (the built-in library's edge
    /// labels pair up one to one) makes the same search as walking each lost label's
    /// compatibility list in the original numbering: the same grids, backtracks and decisions,
    /// and the same contradiction cells (the backjumps, and so the grids, depend on them), on
    /// grids and budgets that run into contradictions and restarts.
    #[test]
    fn renumbered_bitset_propagation_is_the_list_walk() {
        let (library, rules) = builtin_rules();
        let (fast, plain) = (Tables::build(&rules, true), Tables::build(&rules, false));
        assert!(fast.identity && !plain.identity);
        let mut backtracks = 0;
        for (seed, (w, h), budget) in [(0, (40, 30), 1000), (1, (60, 40), 2), (5, (70, 30), 0)] {
            let p = Problem {
                rules: &rules,
                width: w,
                height: h,
                weights: library.tiles().iter().map(|t| t.weight).collect(),
                restrictions: vec![(w * h / 2, vec![7])],
                excluded: vec![],
            };
            let options = SolveOptions {
                backtrack_budget: budget,
                ..SolveOptions::default()
            };
            let a = solve_prepared(&p, seed, &options, &fast, (0, 0));
            let b = solve_prepared(&p, seed, &options, &plain, (0, 0));
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
            backtracks += a.map_or(0, |s| s.stats.backtracks);
            // one search, contradiction by contradiction
            let (mut x, mut y) = (State::new(&p, &fast), State::new(&p, &plain));
            x.initial_propagation(&p).unwrap();
            y.initial_propagation(&p).unwrap();
            assert!(x.dom == y.dom && x.count == y.count);
            let (ox, oy) = (x.search(&p, seed, 3), y.search(&p, seed, 3));
            assert_eq!(matches!(ox, Outcome::Solved), matches!(oy, Outcome::Solved));
            assert!(x.dom == y.dom && (x.backtracks, x.decisions) == (y.backtracks, y.decisions));
        }
        assert!(backtracks > 0, "no search ran into a contradiction");
    }

    #[test]
    fn solves_a_height_walk_and_respects_restrictions() {
        let rules = Rules::from_predicate(6, |a, _, b| a.abs_diff(b) <= 1);
        let p = Problem {
            rules: &rules,
            width: 30,
            height: 20,
            weights: vec![1.0; 6],
            restrictions: vec![(0, vec![0]), (599, vec![5])],
            excluded: vec![],
        };
        let s = solve(&p, 1, &SolveOptions::default()).unwrap();
        check(&rules, &s);
        assert_eq!(s.tiles[0], 0);
        assert_eq!(s.tiles[599], 5);
        assert_eq!(s, solve(&p, 1, &SolveOptions::default()).unwrap());
        assert_ne!(
            s.tiles,
            solve(&p, 2, &SolveOptions::default()).unwrap().tiles
        );
    }

    #[test]
    fn empty_and_oversized_tile_sets_are_invalid() {
        let none = Rules::from_predicate(0, |_, _, _| true);
        let p = Problem {
            rules: &none,
            width: 2,
            height: 2,
            weights: vec![],
            restrictions: vec![],
            excluded: vec![],
        };
        assert!(matches!(
            solve(&p, 1, &SolveOptions::default()),
            Err(WfcError::Invalid(_))
        ));
        let n = MAX_TILES + 1;
        let e = Rules::new(
            1,
            std::array::from_fn(|_| vec![0; n]),
            std::array::from_fn(|_| vec![vec![0]]),
        )
        .unwrap_err();
        assert!(e.to_string().contains("1 to 65535"), "{e}");
        let huge = Rules::from_predicate(2, |_, _, _| true);
        let p = Problem {
            rules: &huge,
            width: 1,
            height: 1,
            weights: vec![f64::MAX; 2],
            restrictions: vec![],
            excluded: vec![],
        };
        assert!(matches!(
            solve(&p, 1, &SolveOptions::default()),
            Err(WfcError::Invalid(_))
        ));
    }

    #[test]
    fn incompatible_fixed_neighbours_fail_fast() {
        let rules = Rules::from_predicate(3, |a, _, b| a.abs_diff(b) <= 1);
        let p = Problem {
            rules: &rules,
            width: 5,
            height: 5,
            weights: vec![1.0; 3],
            restrictions: vec![(0, vec![0]), (1, vec![2])],
            excluded: vec![],
        };
        let e = solve(&p, 1, &SolveOptions::default()).unwrap_err();
        assert!(matches!(e, WfcError::Unsatisfiable(_)), "{e}");
    }

    #[test]
    fn contradicting_parity_is_unsatisfiable() {
        // a 2-colouring forces checkerboard parity; two same-parity cells fixed to different
        // colours far apart cannot both hold
        let rules = Rules::from_predicate(2, |a, _, b| a != b);
        let p = Problem {
            rules: &rules,
            width: 4,
            height: 4,
            weights: vec![1.0; 2],
            restrictions: vec![(0, vec![0]), (10, vec![1])],
            excluded: vec![],
        };
        let e = solve(
            &p,
            3,
            &SolveOptions {
                backtrack_budget: 1_000_000,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, WfcError::Unsatisfiable(_)), "{e}");
    }

    #[test]
    fn an_exhausted_search_proves_unsatisfiable() {
        // Tiles are the 6 permutations of 3 elements; the right neighbour is `a·g`, the upper
        // one `a·h`, with g h != h g. Every constraint is a bijection, so propagation alone never
        // empties a domain, yet every 2 x 2 block is contradictory: only search can tell.
        let perms: Vec<[usize; 3]> = vec![
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ];
        let compose = |a: usize, b: [usize; 3]| {
            let p = perms[a];
            let q = [p[b[0]], p[b[1]], p[b[2]]];
            perms.iter().position(|r| *r == q).unwrap()
        };
        let (g, h) = ([1, 0, 2], [1, 2, 0]);
        let rules = Rules::from_predicate(6, |a, d, b| match d {
            Side::PosX => b == compose(a, g),
            Side::NegX => a == compose(b, g),
            Side::PosY => b == compose(a, h),
            Side::NegY => a == compose(b, h),
        });
        let p = Problem {
            rules: &rules,
            width: 4,
            height: 3,
            weights: vec![1.0; 6],
            restrictions: vec![],
            excluded: vec![],
        };
        let e = solve(&p, 9, &SolveOptions::default()).unwrap_err();
        assert!(
            matches!(&e, WfcError::Unsatisfiable(m) if m.contains("every alternative")),
            "{e}"
        );
        // one row alone is fine
        let row = Problem { height: 1, ..p };
        let s = solve(&row, 9, &SolveOptions::default()).unwrap();
        check(&rules, &s);
    }

    #[test]
    fn backtracking_finds_solutions_greedy_misses() {
        // 4 colours, neighbours must differ and also differ by exactly 1 mod 4 horizontally
        let rules = Rules::from_predicate(4, |a, d, b| match d {
            Side::PosX => b == (a + 1) % 4,
            Side::NegX => a == (b + 1) % 4,
            _ => a != b,
        });
        let p = Problem {
            rules: &rules,
            width: 12,
            height: 12,
            weights: vec![1.0; 4],
            restrictions: vec![],
            excluded: vec![],
        };
        for seed in 0..5 {
            let s = solve(&p, seed, &SolveOptions::default()).unwrap();
            check(&rules, &s);
        }
    }
}
