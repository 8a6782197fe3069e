//! Wave Function Collapse on a rectangular grid, generic over adjacency rules.
//!
//! The solver knows nothing about terrain: it takes [`Rules`] (a label per tile and side, and
//! which labels may face each other), per-tile weights, per-cell restrictions, and a seed.
//!
//! Design (chosen to solve 1570 tiles on 100 × 100 grids every time):
//! - cell domains are bitsets;
//! - propagation is AC-4 on *labels*: for every (cell, side, label) the solver counts the
//!   cell's remaining tiles that carry that label on that side. When a count drops to zero, the
//!   neighbour's tiles whose facing label is no longer supported are removed with one mask
//!   operation per word, instead of checking tiles pair by pair; the labels each `ban` made a
//!   cell lose are kept as bitsets per side, and where the labels pair up one to one (as tile
//!   libraries' edge labels do) a side's lost labels meet the neighbour's present ones in a
//!   few word operations;
//! - the next cell to collapse comes from a min-heap keyed on (remaining count, hashed per-cell
//!   tie-break), with lazy deletion;
//! - a contradiction undoes the last decision from an undo log of changed domain words (support
//!   counts are restored from the same log) and bans that choice; after `backtrack_budget`
//!   backtracks the attempt restarts with seed `derive(seed, attempt)` and a budget grown by
//!   `budget_growth`;
//! - constraints that contradict before any choice is made (incompatible fixed cells, a border
//!   no tile can satisfy) are reported at once; a search that exhausts every alternative proves
//!   the problem unsatisfiable; otherwise the solver stops after `max_attempts`.
//!
//! [`solve_chunked`] ([`chunked`]) solves large grids as chunks in parallel (each started once
//! its west and south neighbours are committed), each chunk with this search, at a cost per
//! cell that does not grow with the grid.

pub mod chunked;
mod rules;
mod solver;

pub use chunked::solve_chunked;
pub use rules::{opposite, Rules, Side, SIDES};
pub use solver::{
    solve, solver_bytes, Problem, Solution, SolveOptions, SolveStats, MAX_SOLVER_BYTES, MAX_TILES,
};

/// Why the solver returned no grid.
///
/// New variants may be added in minor releases, so a `match` needs a wildcard arm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WfcError {
    /// The constraints admit no solution: shown before any choice, or by exhausting the search.
    #[error("the tile constraints cannot be satisfied: {0}")]
    Unsatisfiable(String),
    /// Every attempt ran out of backtracking budget.
    #[error(
        "WFC gave up after {attempts} attempts and {backtracks} backtracks; raise \
         wfc.max_attempts or wfc.backtrack_budget, or add tiles that connect the used edge profiles"
    )]
    GaveUp {
        /// Attempts made.
        attempts: u32,
        /// Backtracks over all attempts.
        backtracks: u64,
    },
    /// The rules or the problem are malformed.
    #[error("invalid WFC input: {0}")]
    Invalid(String),
    /// The search would need more memory than [`MAX_SOLVER_BYTES`]; nothing was allocated.
    #[error(
        "grid = {width}x{height} with {tiles} tiles and {labels} edge labels needs {bytes} bytes \
         of solver state, over the limit of {limit} bytes (4 GiB); use a smaller grid or fewer \
         tiles",
        limit = MAX_SOLVER_BYTES
    )]
    TooLarge {
        /// Cells along x.
        width: usize,
        /// Cells along y.
        height: usize,
        /// Tiles in the rules.
        tiles: usize,
        /// Edge labels in the rules.
        labels: usize,
        /// Bytes the search would need.
        bytes: u64,
    },
}
