//! Adjacency rules: a label per (tile, side) and which labels may face each other.

use super::WfcError;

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
            if label[d].iter().any(|&l| l as usize >= n_labels) || compat[d].len() != n_labels {
                return Err(WfcError::Invalid(format!("side {d}: label out of range")));
            }
            for (l, list) in compat[d].iter().enumerate() {
                for &m in list {
                    if m as usize >= n_labels {
                        return Err(WfcError::Invalid(format!("side {d}: label out of range")));
                    }
                    if !compat[super::opposite(d)][m as usize].contains(&(l as u32)) {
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
        })
    }

    /// Rules from a predicate: `allowed(a, d, b)` says whether `b` may be `a`'s neighbour on
    /// side `d`. Each tile gets its own label; a pair counts only when both directions agree.
    ///
    /// ```
    /// use terraingen::wfc::{opposite, Rules};
    /// // two tiles that may only sit beside their own kind
    /// let rules = Rules::from_predicate(2, |a, _d, b| a == b);
    /// assert!(rules.compatible(0, 1, 0));
    /// assert!(!rules.compatible(0, 1, 1));
    /// ```
    pub fn from_predicate(n_tiles: usize, allowed: impl Fn(usize, usize, usize) -> bool) -> Rules {
        let label: [Vec<u32>; SIDES] = std::array::from_fn(|_| (0..n_tiles as u32).collect());
        let compat = std::array::from_fn(|d| {
            (0..n_tiles)
                .map(|a| {
                    (0..n_tiles)
                        .filter(|&b| allowed(a, d, b) && allowed(b, super::opposite(d), a))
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
        }
    }

    /// Number of tiles.
    pub fn n_tiles(&self) -> usize {
        self.n_tiles
    }

    /// Label of `tile` on side `d`.
    pub fn label(&self, tile: usize, d: usize) -> u32 {
        self.label[d][tile]
    }

    /// Whether `b` may be `a`'s neighbour on side `d`.
    pub fn compatible(&self, a: usize, d: usize, b: usize) -> bool {
        self.compat[d][self.label[d][a] as usize].contains(&self.label[super::opposite(d)][b])
    }
}
