//! Which tiles may be neighbours, computed from the tiles' own height arrays.
//!
//! Each side of each tile is sampled just inside the edge every `spacing` metres (20 samples
//! per side for 2 m tiles at the default 0.1 m), reading counter-clockwise around the tile.
//! Heights are quantised to integers, `h / quantum` rounded half up (default quantum 0.01 m;
//! see [`quantise`]). Identical
//! quantised profiles share a *label*. Two tiles may face each other across an edge when one
//! side's profile equals the reverse of the other's (the two read the shared edge in opposite
//! directions) with every sample within `tolerance` quanta (default 0: exact match). The labels
//! and this relation form the [`Rules`] the WFC solver works with.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::geometry::Side;
use crate::tiles::TileLibrary;
use crate::wfc::{Rules, SIDES};

/// `h / quantum` to the nearest integer, halves rounded up. The ratio is first snapped to
/// 1e-4 so that float noise (a rotated tile computes the same height along another path)
/// never splits a tie differently on the two sides of an edge.
pub fn quantise(h: f64, quantum: f64) -> i32 {
    let r = ((h / quantum) * 1e4).round() / 1e4;
    // heights are bounded (tiles by the library, borders by the config), so this fits an i32
    (r + 0.5).floor().clamp(-1e9, 1e9) as i32
}

/// Most work of a matching with `tolerance > 0`, which compares every pair of edge labels:
/// labels² × max(samples, 16) ≤ 400 million (also bounding the pair lists to about 400 MB).
pub const MAX_TOLERANCE_WORK: u64 = 400_000_000;

/// Most samples per tile edge.
pub const MAX_SAMPLES: usize = 1000;

/// How edge profiles are sampled and compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConnectivityConfig {
    /// Distance between samples along an edge, metres.
    pub spacing: f64,
    /// Height quantum, metres: samples are compared as `round(h / quantum)`.
    pub quantum: f64,
    /// Largest allowed difference per sample, in quanta.
    pub tolerance: u32,
}

impl Default for ConnectivityConfig {
    fn default() -> Self {
        ConnectivityConfig {
            spacing: 0.1,
            quantum: 0.01,
            tolerance: 0,
        }
    }
}

/// Edge labels of every tile and the rules derived from them.
#[derive(Debug, Clone)]
pub struct Connectivity {
    /// The rules for the solver.
    pub rules: Rules,
    /// Quantised profile of each label.
    pub profiles: Vec<Vec<i32>>,
    /// Samples per edge.
    pub samples: usize,
    tolerance: u32,
    quantum: f64,
}

impl Connectivity {
    /// Computes labels and rules for `library` at the given tile size.
    pub fn new(library: &TileLibrary, cfg: &ConnectivityConfig, tile_size: f64) -> Result<Self> {
        if !(cfg.spacing.is_finite()
            && cfg.spacing <= tile_size
            && cfg.spacing >= tile_size / MAX_SAMPLES as f64)
        {
            return Err(Error::config(
                "connectivity.spacing",
                cfg.spacing,
                &format!(
                    "a length in metres from tile_size / {MAX_SAMPLES} to tile_size ({} to {tile_size})",
                    tile_size / MAX_SAMPLES as f64
                ),
            ));
        }
        if !(cfg.quantum.is_finite() && cfg.quantum >= 1e-4) {
            return Err(Error::config(
                "connectivity.quantum",
                cfg.quantum,
                "a height step in metres of at least 0.0001",
            ));
        }
        let samples = ((tile_size / cfg.spacing).round() as usize).max(2);
        let mut ids: BTreeMap<Vec<i32>, u32> = BTreeMap::new();
        let mut profiles: Vec<Vec<i32>> = Vec::new();
        let mut label: [Vec<u32>; SIDES] = Default::default();
        for tile in library.tiles() {
            for (labels, side) in label.iter_mut().zip(Side::ALL) {
                let q: Vec<i32> = tile
                    .shape
                    .edge_profile(side, samples)
                    .iter()
                    .map(|&h| quantise(h, cfg.quantum))
                    .collect();
                let id = *ids.entry(q.clone()).or_insert_with(|| {
                    profiles.push(q);
                    (profiles.len() - 1) as u32
                });
                labels.push(id);
            }
        }
        let n = profiles.len();
        let tol = cfg.tolerance as i32;
        let work = (n as f64) * (n as f64) * samples.max(16) as f64;
        if tol != 0 && work > MAX_TOLERANCE_WORK as f64 {
            return Err(Error::too_large(
                "connectivity.tolerance",
                cfg.tolerance,
                format!(
                    "{work:.0} sample comparisons ({n} edge labels squared × {samples} samples)"
                ),
                format!("{MAX_TOLERANCE_WORK} (use tolerance 0, a coarser spacing or fewer tiles)"),
            ));
        }
        let compat_one: Vec<Vec<u32>> = if tol == 0 {
            profiles
                .iter()
                .map(|p| {
                    let rev: Vec<i32> = p.iter().rev().copied().collect();
                    ids.get(&rev).into_iter().copied().collect()
                })
                .collect()
        } else {
            profiles
                .iter()
                .map(|p| {
                    (0..n as u32)
                        .filter(|&m| {
                            let q = &profiles[m as usize];
                            p.iter()
                                .zip(q.iter().rev())
                                .all(|(a, b)| (a - b).abs() <= tol)
                        })
                        .collect()
                })
                .collect()
        };
        let compat = std::array::from_fn(|_| compat_one.clone());
        let rules = Rules::new(n, label, compat).map_err(Error::from)?;
        Ok(Connectivity {
            rules,
            profiles,
            samples,
            tolerance: cfg.tolerance,
            quantum: cfg.quantum,
        })
    }

    /// Tiles whose `side` is flat at height `h` (within the tolerance), e.g. for a border.
    pub fn tiles_flat_on_side(&self, side: Side, h: f64) -> Vec<usize> {
        let q = quantise(h, self.quantum);
        let tol = self.tolerance as i32;
        (0..self.rules.n_tiles())
            .filter(|&t| {
                self.profiles[self.rules.label(t, side) as usize]
                    .iter()
                    .all(|&s| (s - q).abs() <= tol)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_match_only_the_same_riser_in_line() {
        let lib = TileLibrary::from_sources(&[(
            "t.ron".into(),
            r#"Family(name: "step", params: {"r": [0.1, 0.2]}, rotations: [0, 90, 180, 270],
                ground: Raster(cells: 2, height: "if(u > 0.5, r, 0)"))"#
                .into(),
        )])
        .unwrap();
        let c = Connectivity::new(&lib, &ConnectivityConfig::default(), 2.0).unwrap();
        assert_eq!(c.samples, 20);
        let r = &c.rules;
        let id = |n: &str| lib.index_of(n).unwrap();
        // step_r0.10_rot0 continues north into itself, not into the 0.2 m step
        assert!(r.compatible(id("step_r0.10_rot0"), Side::PosY, id("step_r0.10_rot0")));
        assert!(!r.compatible(id("step_r0.10_rot0"), Side::PosY, id("step_r0.20_rot0")));
        // its high east side faces the high west side of the step turned by 180 degrees
        assert!(r.compatible(id("step_r0.10_rot0"), Side::PosX, id("step_r0.10_rot180")));
        assert!(!r.compatible(id("step_r0.10_rot0"), Side::PosX, id("step_r0.10_rot0")));
        // a tolerance of 10 quanta lets the 0.1 and 0.2 m steps' flat sides meet
        let loose = ConnectivityConfig {
            tolerance: 10,
            ..Default::default()
        };
        let c = Connectivity::new(&lib, &loose, 2.0).unwrap();
        assert!(c
            .rules
            .compatible(id("step_r0.10_rot0"), Side::PosX, id("step_r0.20_rot180")));
        // west side within 0.1 m of flat 0: everything but the three 0.2 m orientations raising it
        assert_eq!(c.tiles_flat_on_side(Side::NegX, 0.0).len(), 5);
    }
}
