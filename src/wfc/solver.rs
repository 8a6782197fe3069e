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
    let tables = Tables::new(problem.rules);
    solve_prepared(problem, seed, options, &tables, (0, 0))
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
/// per tile) and a 16-bit support count per side and label, so the size grows with
/// cells × (tiles / 8 + 8 × labels); it is checked before anything is allocated.
pub const MAX_SOLVER_BYTES: u64 = 4 << 30;

/// Bytes [`solve`] needs for `problem` (see [`MAX_SOLVER_BYTES`]), in `f64` so that no size
/// overflows.
pub fn solver_bytes(problem: &Problem) -> f64 {
    let (t, nl) = (problem.rules.n_tiles as f64, problem.rules.n_labels as f64);
    let words = (t / 64.0).ceil();
    let cells = problem.width as f64 * problem.height as f64;
    let per_cell = words * 8.0 + SIDES as f64 * nl * 2.0 + 9.0;
    let tables = SIDES as f64 * nl * (words * 8.0 + 2.0) + t * 16.0;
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

/// Per-rules lookup tables shared by every attempt.
pub(super) struct Tables {
    words: usize,
    /// label masks: `masks[(d * n_labels + l) * words ..][..words]`
    masks: Vec<u64>,
    /// per tile and side: offset `d * n_labels + label` into a cell's support counts
    offsets: Vec<[u32; SIDES]>,
    /// tiles per (side, label), the initial support count of every cell
    totals: Vec<u16>,
}

impl Tables {
    pub(super) fn new(rules: &Rules) -> Tables {
        let (t, nl) = (rules.n_tiles, rules.n_labels);
        let words = t.div_ceil(64);
        let mut masks = vec![0u64; SIDES * nl * words];
        let mut totals = vec![0u16; SIDES * nl];
        let mut offsets = vec![[0u32; SIDES]; t];
        for (tile, off) in offsets.iter_mut().enumerate() {
            for (d, o) in off.iter_mut().enumerate() {
                let l = rules.label[d][tile] as usize;
                masks[(d * nl + l) * words + tile / 64] |= 1 << (tile % 64);
                totals[d * nl + l] += 1;
                *o = (d * nl + l) as u32;
            }
        }
        Tables {
            words,
            masks,
            offsets,
            totals,
        }
    }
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
    trail: Vec<(u32, u64)>,
    logging: bool,
    events: Vec<(u32, u8, u32)>,
    heap: BinaryHeap<Reverse<(u32, u32, u32)>>,
    dirty: Vec<bool>,
    dirty_list: Vec<u32>,
    /// scratch: combined ban masks per side
    acc: Vec<u64>,
    /// scratch: support counts before a recount
    old_sc: Vec<u16>,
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
            trail: Vec::new(),
            logging: false,
            events: Vec::new(),
            heap: BinaryHeap::new(),
            dirty: vec![false; cells],
            dirty_list: Vec::new(),
            acc: Vec::new(),
            old_sc: Vec::new(),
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

    /// Bans the tiles in `mask` (one slice of `words` words) from `cell`.
    fn ban(&mut self, cell: usize, mask: &[u64]) -> Result<(), Contradiction> {
        let nl = self.rules.n_labels;
        let words = self.words;
        let row = cell * words;
        let removed_total: u32 = (0..words)
            .map(|w| (self.dom[row + w] & mask[w]).count_ones())
            .sum();
        if removed_total == 0 {
            return Ok(());
        }
        let remaining = self.count[cell] - removed_total;
        let offsets = &self.tables.offsets;
        let sc = &mut self.sc[cell * SIDES * nl..(cell + 1) * SIDES * nl];
        // Removing most of a domain (a decision) is cheaper as a recount of what is left.
        let recount = removed_total as usize > remaining as usize + SIDES * nl / 4;
        for (w, &m) in mask.iter().enumerate() {
            let old = self.dom[row + w];
            let removed = old & m;
            if removed == 0 {
                continue;
            }
            if self.logging {
                self.trail.push(((row + w) as u32, old));
            }
            self.dom[row + w] = old & !m;
            if !recount {
                let mut bits = removed;
                while bits != 0 {
                    let tile = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    for &o in &offsets[tile] {
                        let k = o as usize;
                        sc[k] -= 1;
                        if sc[k] == 0 {
                            let (d, l) = (k / nl, (k % nl) as u32);
                            self.events.push((cell as u32, d as u8, l));
                        }
                    }
                }
            }
        }
        if recount {
            let mut old_sc = std::mem::take(&mut self.old_sc);
            old_sc.clear();
            old_sc.extend_from_slice(sc);
            sc.iter_mut().for_each(|c| *c = 0);
            for w in 0..words {
                let mut bits = self.dom[row + w];
                while bits != 0 {
                    let tile = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    for &o in &offsets[tile] {
                        sc[o as usize] += 1;
                    }
                }
            }
            for (k, (&before, &now)) in old_sc.iter().zip(sc.iter()).enumerate() {
                if before > 0 && now == 0 {
                    self.events
                        .push((cell as u32, (k / nl) as u8, (k % nl) as u32));
                }
            }
            self.old_sc = old_sc;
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

    fn propagate(&mut self) -> Result<(), Contradiction> {
        let (nl, words) = (self.rules.n_labels, self.words);
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        acc.resize(SIDES * words, 0);
        // Events come in blocks, one block per `ban` call, all for the same cell. Each block is
        // turned into at most one combined ban per neighbour.
        while let Some(&(c, _, _)) = self.events.last() {
            let c = c as usize;
            let mut any = [false; SIDES];
            let nbr: [Option<usize>; SIDES] = std::array::from_fn(|d| self.neighbour(c, d));
            while let Some(&(c2, d, l)) = self.events.last() {
                if c2 as usize != c {
                    break;
                }
                self.events.pop();
                let d = d as usize;
                let Some(n) = nbr[d] else {
                    continue;
                };
                let od = opposite(d);
                let base = (c * SIDES + d) * nl;
                for &l2 in &self.rules.compat[d][l as usize] {
                    let l2 = l2 as usize;
                    // skip when the neighbour has no tile with that label left, or when
                    // another label of this cell still supports it
                    if self.sc[(n * SIDES + od) * nl + l2] == 0
                        || self.rules.compat[od][l2]
                            .iter()
                            .any(|&l3| self.sc[base + l3 as usize] > 0)
                    {
                        continue;
                    }
                    let m = &self.tables.masks[(od * nl + l2) * words..][..words];
                    for (a, &b) in acc[d * words..(d + 1) * words].iter_mut().zip(m) {
                        *a |= b;
                    }
                    any[d] = true;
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
                    self.events.clear();
                    self.acc = acc;
                    return Err(e);
                }
            }
        }
        self.acc = acc;
        Ok(())
    }

    fn initial_propagation(&mut self, problem: &Problem) -> Result<(), WfcError> {
        let (nl, words) = (self.rules.n_labels, self.words);
        // labels that no tile anywhere can face are banned from every cell with a neighbour there
        let totals = &self.tables.totals;
        for d in 0..SIDES {
            let od = opposite(d);
            let mut unsupported = vec![0u64; words];
            for l in 0..nl {
                let ok = self.rules.compat[d][l]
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
        let nl = self.rules.n_labels;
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
                for &o in &self.tables.offsets[tile] {
                    self.sc[cell * SIDES * nl + o as usize] += 1;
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
        self.events.clear();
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
        let tiles = || {
            row.iter().enumerate().flat_map(|(w, &bits)| {
                let mut b = bits;
                std::iter::from_fn(move || {
                    (b != 0).then(|| {
                        let t = w * 64 + b.trailing_zeros() as usize;
                        b &= b - 1;
                        t
                    })
                })
            })
        };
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
                self.events.clear();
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

    /// A search undone by `restart` is the propagated start again (domains, counts, support
    /// counts, an empty trail, counters at 0), and searching from it gives what searching from
    /// a fresh copy of the start gives: the attempts after a failed one (which reuse the state
    /// instead of copying the start) are the attempts of a copy.
    #[test]
    fn a_restarted_state_is_the_propagated_start_again() {
        // the built-in library's rules: large grids run into contradictions now and then
        let library = crate::TileLibrary::default();
        let config = crate::Config::default();
        let c =
            crate::connectivity::Connectivity::new(&library, &config.connectivity, 2.0).unwrap();
        let rules = c.rules.clone();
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
            assert!(st.trail.is_empty() && st.events.is_empty());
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
