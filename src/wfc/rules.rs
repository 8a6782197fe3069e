//! Adjacency rules: a label per (tile, side) and which labels may face each other.

use super::solver::Tables;
use super::WfcError;
pub use crate::geometry::Side;

/// Number of sides of a grid cell. Side `d`: 0 = +x, 1 = +y, 2 = −x, 3 = −y.
pub const SIDES: usize = 4;

/// The side facing side `d` across a shared edge.
pub const fn opposite(d: usize) -> usize {
    (d + 2) % SIDES
}

/// Adjacency rules over `n_tiles` tiles.
///
/// Tile `a` may have tile `b` as its neighbour on side `d` when `label(d, b)` on side
/// `opposite(d)` is listed in `compat[d][label(d, a)]`. The relation must be symmetric, which
/// [`Rules::new`] checks.
#[derive(Debug, Clone)]
pub struct Rules {
    pub(super) n_tiles: usize,
    pub(super) n_labels: usize,
    pub(super) label: [Vec<u32>; SIDES],
    pub(super) compat: [Vec<Vec<u32>>; SIDES],
    /// the solver's lookup tables of these rules, built at the first solve and shared by
    /// every later one (and by clones)
    pub(super) tables: TablesCache,
}

/// The solver's tables of a [`Rules`], made once ([`Rules::tables`]).
#[derive(Clone, Default)]
pub(super) struct TablesCache(std::sync::OnceLock<std::sync::Arc<Tables>>);

impl std::fmt::Debug for TablesCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let built = if self.0.get().is_some() {
            "built"
        } else {
            "not built"
        };
        write!(f, "TablesCache({built})")
    }
}

impl Rules {
    /// Rules from labels: `label[d][t]` is tile `t`'s label on side `d`; `compat[d][l]` lists
    /// the labels (on side `opposite(d)` of the neighbour) that may face label `l` on side `d`.
    pub fn new(
        n_labels: usize,
        label: [Vec<u32>; SIDES],
        compat: [Vec<Vec<u32>>; SIDES],
    ) -> Result<Rules, WfcError> {
        let n_tiles = label[0].len();
        if n_tiles == 0 || n_tiles > super::MAX_TILES {
            return Err(WfcError::Invalid(format!(
                "{n_tiles} tiles; the solver takes 1 to {}",
                super::MAX_TILES
            )));
        }
        for d in 0..SIDES {
            if label[d].len() != n_tiles {
                return Err(WfcError::Invalid(format!(
                    "side {d} has {} labels for {n_tiles} tiles",
                    label[d].len()
                )));
            }
            if label[d].iter().any(|&l| l as usize >= n_labels)
                || compat[d].len() != n_labels
                || compat[d].iter().flatten().any(|&m| m as usize >= n_labels)
            {
                return Err(WfcError::Invalid(format!("side {d}: label out of range")));
            }
        }
        // the lists facing each side, sorted, for the symmetry test
        let sorted: [Vec<Vec<u32>>; SIDES] = std::array::from_fn(|d| {
            compat[d]
                .iter()
                .map(|list| {
                    let mut list = list.clone();
                    list.sort_unstable();
                    list
                })
                .collect()
        });
        for d in 0..SIDES {
            for (l, list) in compat[d].iter().enumerate() {
                for &m in list {
                    if sorted[super::opposite(d)][m as usize]
                        .binary_search(&(l as u32))
                        .is_err()
                    {
                        return Err(WfcError::Invalid(format!(
                            "compatibility is not symmetric: label {l} on side {d} accepts {m}, \
                             but not the reverse"
                        )));
                    }
                }
            }
        }
        Ok(Rules {
            n_tiles,
            n_labels,
            label,
            compat,
            tables: TablesCache::default(),
        })
    }

    /// Rules from a predicate: `allowed(a, d, b)` says whether `b` may be `a`'s neighbour on
    /// side `d`. Each tile gets its own label; a pair counts only when both directions agree.
    ///
    /// ```
    /// use terraingen::wfc::{opposite, Rules};
    /// // two tiles that may only sit beside their own kind
    /// use terraingen::wfc::Side;
    /// let rules = Rules::from_predicate(2, |a, _side, b| a == b);
    /// assert!(rules.compatible(0, Side::PosY, 0));
    /// assert!(!rules.compatible(0, Side::PosY, 1));
    /// ```
    pub fn from_predicate(n_tiles: usize, allowed: impl Fn(usize, Side, usize) -> bool) -> Rules {
        let label: [Vec<u32>; SIDES] = std::array::from_fn(|_| (0..n_tiles as u32).collect());
        let compat = std::array::from_fn(|d| {
            (0..n_tiles)
                .map(|a| {
                    (0..n_tiles)
                        .filter(|&b| {
                            let side = Side::ALL[d];
                            allowed(a, side, b) && allowed(b, side.opposite(), a)
                        })
                        .map(|b| b as u32)
                        .collect()
                })
                .collect()
        });
        Rules {
            n_tiles,
            n_labels: n_tiles,
            label,
            compat,
            tables: TablesCache::default(),
        }
    }

    /// The solver's lookup tables of these rules, built on first use.
    pub(super) fn tables(&self) -> &std::sync::Arc<Tables> {
        self.tables
            .0
            .get_or_init(|| std::sync::Arc::new(Tables::new(self)))
    }

    /// Number of tiles.
    pub fn n_tiles(&self) -> usize {
        self.n_tiles
    }

    /// Label of `tile` on `side`.
    pub fn label(&self, tile: usize, side: Side) -> u32 {
        self.label[side.index()][tile]
    }

    /// Whether `b` may be `a`'s neighbour on `side`.
    pub fn compatible(&self, a: usize, side: Side, b: usize) -> bool {
        let d = side.index();
        self.compat[d][self.label[d][a] as usize].contains(&self.label[super::opposite(d)][b])
    }
}
