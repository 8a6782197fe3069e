//! The [`Terrain`] type, and assembly of ground solids from a solved tile grid.
//!
//! Tile `(x, y)` of the grid covers `[x·s, (x+1)·s] × [y·s, (y+1)·s]` for tile size `s`; the
//! terrain's origin is its minimum x, y corner at height 0. Raster tiles become axis-aligned
//! boxes (equal-height cells merged into rectangles), planar tiles become prisms, heightfield
//! tiles become heightfield blocks; every ground solid reaches down to the same `bottom`, so
//! neighbouring pieces meet face to face and never overlap.

use glam::{Quat, Vec2, Vec3};
use serde::Serialize;

use crate::mesh::{tagged_meshes, TerrainMesh};
use crate::solid::{Aabb, Heightfield, Shape, Solid, Tag};
use crate::tiles::{TileLibrary, TileShape};
use crate::wfc::SolveStats;

/// Which tile type stands in which cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TileGrid {
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Tile size, metres.
    pub tile_size: f32,
    /// Library index per cell, row-major (`tiles[y * width + x]`).
    pub tiles: Vec<usize>,
    /// Tile name per cell, row-major.
    pub names: Vec<String>,
}

impl TileGrid {
    /// Number of distinct tile types used.
    pub fn distinct(&self) -> usize {
        let mut t = self.tiles.clone();
        t.sort_unstable();
        t.dedup();
        t.len()
    }
}

/// The kind of an overhang.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum OverhangKind {
    /// A wide, thin, level slab.
    Ceiling,
    /// A long, narrow bar.
    Beam,
    /// A slab rolled and/or pitched.
    TiltedPlate,
    /// One of two slabs with a narrow opening between them.
    OpeningPair,
}

/// One overhang as placed: a rotated box and how high it hangs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Overhang {
    /// Kind.
    pub kind: OverhangKind,
    /// Box centre.
    pub center: Vec3,
    /// Full size along the box's own axes (length, width, thickness).
    pub size: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// Roll, pitch, yaw in radians (the rotation is yaw · pitch · roll).
    pub rpy: Vec3,
    /// Height of the box's lowest point above the highest ground under its footprint.
    pub clearance: f32,
    /// Index of its solid in [`Terrain::solids`] (read with [`Overhang::solid`]).
    pub(crate) solid: usize,
    /// For an opening pair, the other box's index in [`Terrain::overhangs`] (read with
    /// [`Overhang::partner`]).
    pub(crate) partner: Option<usize>,
}

/// Counters from generation, for summaries and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TerrainStats {
    /// The WFC search.
    pub wfc: SolveStats,
    /// Overhang candidates rejected (overlap, bounds, passability).
    pub overhangs_rejected: u32,
    /// Whether the ground (before overhangs) connects the spawn area to the far side for the
    /// configured robot; `None` when the passability check is off.
    pub ground_passable: Option<bool>,
}

/// A generated terrain: solids plus what produced them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Terrain {
    /// The seed it was generated from.
    pub seed: u64,
    /// The tile grid.
    pub grid: TileGrid,
    /// All solids: ground first (tile by tile, row-major), then overhangs (read with
    /// [`Terrain::solids`]).
    solids: Vec<Solid>,
    /// Overhang records, in placement order, each pointing at its solid (read with
    /// [`Terrain::overhangs`]).
    overhangs: Vec<Overhang>,
    /// Spawn area (x, y minimum and maximum corner), on flat ground.
    pub spawn: [Vec2; 2],
    /// Height of the bottom of the ground.
    pub bottom: f32,
    /// Generation counters.
    pub stats: TerrainStats,
}

impl Terrain {
    /// A terrain of ground solids only, in the order given; overhangs are added with
    /// [`Terrain::add_overhang`]. `spawn` is the spawn area's minimum and maximum corner,
    /// `bottom` the height of the ground's bottom; the stats start at their defaults.
    ///
    /// ```
    /// use terraingen::{Solid, Shape, Terrain, TileGrid};
    /// use glam::{Vec2, Vec3};
    /// let grid = TileGrid { width: 1, height: 1, tile_size: 2.0, tiles: vec![0], names: vec!["flat".into()] };
    /// let floor = Solid::ground(Shape::AxisBox { min: Vec3::new(0.0, 0.0, -0.5), max: Vec3::new(2.0, 2.0, 0.0) });
    /// let t = Terrain::new(7, grid, vec![floor], [Vec2::ZERO, Vec2::splat(2.0)], -0.5);
    /// assert_eq!((t.solids().len(), t.overhangs().len()), (1, 0));
    /// ```
    pub fn new(
        seed: u64,
        grid: TileGrid,
        ground: Vec<Solid>,
        spawn: [Vec2; 2],
        bottom: f32,
    ) -> Terrain {
        Terrain {
            seed,
            grid,
            solids: ground,
            overhangs: Vec::new(),
            spawn,
            bottom,
            stats: TerrainStats::default(),
        }
    }

    /// All solids: ground first (tile by tile, row-major), then one per overhang, in the
    /// order of [`Terrain::overhangs`].
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }

    /// The overhang records, in placement order; [`Overhang::solid`] indexes
    /// [`Terrain::solids`].
    pub fn overhangs(&self) -> &[Overhang] {
        &self.overhangs
    }

    /// The same terrain without its overhangs (ground solids only).
    pub fn without_overhangs(&self) -> Terrain {
        let mut t = self.clone();
        t.solids.retain(|s| s.tag != Tag::Overhang);
        t.overhangs.clear();
        t
    }

    /// Adds a ground solid of shape `shape` after the other ground solids (before the
    /// overhangs' solids, whose records are re-pointed) and returns its index in
    /// [`Terrain::solids`].
    pub fn add_ground(&mut self, shape: Shape) -> usize {
        let k = self
            .solids
            .iter()
            .position(|s| s.tag == Tag::Overhang)
            .unwrap_or(self.solids.len());
        self.solids.insert(k, Solid::ground(shape));
        for o in &mut self.overhangs {
            if o.solid >= k {
                o.solid += 1;
            }
        }
        k
    }

    /// Replaces overhang `k`'s record and its solid (the record keeps its place and, for an
    /// opening pair, its partner); `None` if there is no overhang `k`.
    pub fn replace_overhang(&mut self, k: usize, mut overhang: Overhang) -> Option<()> {
        let old = self.overhangs.get(k)?;
        overhang.solid = old.solid;
        overhang.partner = old.partner;
        self.solids[overhang.solid] = Solid {
            tag: Tag::Overhang,
            shape: overhang.shape(),
        };
        self.overhangs[k] = overhang;
        Some(())
    }

    /// The solids for in-crate tests that build terrains no generator would.
    #[cfg(test)]
    pub(crate) fn solids_mut(&mut self) -> &mut Vec<Solid> {
        &mut self.solids
    }

    /// Meshes every solid, one mesh per tag (in parallel; the result does not depend on the
    /// thread count).
    pub fn to_mesh(&self) -> TerrainMesh {
        tagged_meshes(&self.solids)
    }

    /// Adds an overhang: its solid goes at the end of [`Terrain::solids`] and the record, with
    /// [`Overhang::solid`] pointing at it, at the end of [`Terrain::overhangs`]. Returns the
    /// record's index.
    pub fn add_overhang(&mut self, mut overhang: Overhang) -> usize {
        overhang.solid = self.solids.len();
        self.solids.push(Solid {
            tag: Tag::Overhang,
            shape: overhang.shape(),
        });
        self.overhangs.push(overhang);
        self.overhangs.len() - 1
    }

    /// Bounding box of all solids.
    pub fn bounds(&self) -> Aabb {
        self.solids
            .iter()
            .fold(Aabb::EMPTY, |b, s| b.union(s.shape.aabb()))
    }

    /// Extent of the tile grid in x and y, metres.
    pub fn extent(&self) -> Vec2 {
        Vec2::new(self.grid.width as f32, self.grid.height as f32) * self.grid.tile_size
    }

    /// The solids with tag `tag`.
    pub fn solids_tagged(&self, tag: Tag) -> impl Iterator<Item = &Solid> {
        self.solids.iter().filter(move |s| s.tag == tag)
    }

    /// Ground height at `(x, y)` from the tile grid (top surface of the ground, ignoring
    /// overhangs); `None` outside the grid.
    pub fn ground_height(&self, library: &TileLibrary, x: f32, y: f32) -> Option<f32> {
        let s = self.grid.tile_size;
        let (fx, fy) = (x / s, y / s);
        if fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        let (i, j) = (
            if i == self.grid.width && fx == i as f32 {
                i - 1
            } else {
                i
            },
            if j == self.grid.height && fy == j as f32 {
                j - 1
            } else {
                j
            },
        );
        if i >= self.grid.width || j >= self.grid.height {
            return None;
        }
        let tile = library.tile(self.grid.tiles[j * self.grid.width + i]);
        Some(
            tile.shape
                .top((fx - i as f32) as f64, (fy - j as f32) as f64) as f32,
        )
    }
}

/// Ground solids of tile `(tx, ty)` of a grid of `size`-metre tiles. World coordinates are
/// computed as `(tile + u) · size` in `f64` for every tile-unit coordinate `u`, so the edge one
/// tile ends at is bit-identical to the edge its neighbour starts at.
///
/// Fails with [`crate::Error::Heightfield`] if a heightfield tile's solid is not valid: a
/// height that does not fit in `f32`, or `bottom` not below the tile's lowest height (a
/// loaded [`TileLibrary`] keeps its heights in [-0.45, 20] m, and [`crate::Generator`] puts
/// `ground_bottom` below them).
pub fn tile_solids(
    shape: &TileShape,
    tx: usize,
    ty: usize,
    size: f64,
    bottom: f32,
) -> crate::Result<Vec<Solid>> {
    let world = |u: f64, v: f64| {
        Vec2::new(
            ((tx as f64 + u) * size) as f32,
            ((ty as f64 + v) * size) as f32,
        )
    };
    Ok(match shape {
        TileShape::Raster { n, heights } => merge_rectangles(*n, heights)
            .into_iter()
            .map(|(i0, j0, i1, j1, h)| {
                let nf = *n as f64;
                let min = world(i0 as f64 / nf, j0 as f64 / nf);
                let max = world(i1 as f64 / nf, j1 as f64 / nf);
                Solid::ground(Shape::AxisBox {
                    min: min.extend(bottom),
                    max: max.extend(h as f32),
                })
            })
            .collect(),
        TileShape::Planar { pieces } => pieces
            .iter()
            .map(|p| {
                Solid::ground(Shape::Prism {
                    footprint: p.footprint.iter().map(|q| world(q[0], q[1])).collect(),
                    top: p.heights.iter().map(|&h| h as f32).collect(),
                    bottom,
                })
            })
            .collect(),
        TileShape::Heightfield {
            n,
            heights,
            flipped,
        } => vec![Solid::ground(Shape::Heightfield(Heightfield::new(
            world(0.0, 0.0),
            world(1.0, 1.0),
            *n,
            *n,
            heights.iter().map(|&h| h as f32).collect(),
            bottom,
            *flipped,
        )?))],
    })
}

/// Greedy merge of equal-height raster cells into rectangles `(i0, j0, i1, j1, height)`
/// (half-open cell ranges), scanning rows from the minimum corner.
fn merge_rectangles(n: usize, heights: &[f64]) -> Vec<(usize, usize, usize, usize, f64)> {
    let mut used = vec![false; n * n];
    let mut out = Vec::new();
    for j in 0..n {
        for i in 0..n {
            if used[j * n + i] {
                continue;
            }
            let h = heights[j * n + i];
            let same = |i: usize, j: usize| !used[j * n + i] && heights[j * n + i] == h;
            let mut i1 = i + 1;
            while i1 < n && same(i1, j) {
                i1 += 1;
            }
            let mut j1 = j + 1;
            while j1 < n && (i..i1).all(|k| same(k, j1)) {
                j1 += 1;
            }
            for jj in j..j1 {
                for ii in i..i1 {
                    used[jj * n + ii] = true;
                }
            }
            out.push((i, j, i1, j1, h));
        }
    }
    out
}

/// Most bytes the ground solids of one terrain may take: 2 GiB (a 1000 x 1000 grid of rough
/// heightfield tiles is about 2 GB). Checked by [`ground_bytes`] before they are built.
pub const MAX_GROUND_BYTES: u64 = 2 << 30;

/// Bytes the ground solids of `grid` take (each distinct tile's solids measured once),
/// saturating instead of overflowing.
pub fn ground_bytes(library: &TileLibrary, grid: &TileGrid) -> u64 {
    let mut per_tile: std::collections::HashMap<usize, u64> = std::collections::HashMap::new();
    grid.tiles.iter().fold(0u64, |sum, &t| {
        let bytes = *per_tile.entry(t).or_insert_with(|| tile_bytes(library, t));
        sum.saturating_add(bytes)
    })
}

/// The most bytes the ground solids of one tile of `library` take (as [`ground_bytes`]
/// counts them).
pub fn max_tile_bytes(library: &TileLibrary) -> u64 {
    (0..library.tiles().len())
        .map(|t| tile_bytes(library, t))
        .max()
        .unwrap_or(0)
}

/// Bytes the ground solids of tile `t` take; 0 for a tile whose solids cannot be built (it
/// fails in [`ground_solids`]).
fn tile_bytes(library: &TileLibrary, t: usize) -> u64 {
    // only the sizes count here, so any bottom below the heights does
    tile_solids(&library.tiles()[t].shape, 0, 0, 1.0, f32::MIN)
        .map_or(0, |solids| solids.iter().map(Solid::heap_bytes).sum())
}

/// Builds the ground solids of a whole grid (tiles row-major, each tile's solids in order);
/// fails as [`tile_solids`] does.
pub fn ground_solids(
    library: &TileLibrary,
    grid: &TileGrid,
    bottom: f32,
) -> crate::Result<Vec<Solid>> {
    use rayon::prelude::*;
    let s = grid.tile_size as f64;
    (0..grid.tiles.len())
        .into_par_iter()
        .map(|k| {
            let shape = &library.tile(grid.tiles[k]).shape;
            tile_solids(shape, k % grid.width, k / grid.width, s, bottom)
        })
        .collect::<Vec<_>>()
        // collected in order, so the error is the first tile's at any thread count
        .into_iter()
        .collect::<crate::Result<Vec<_>>>()
        .map(|tiles| tiles.into_iter().flatten().collect())
}

impl Overhang {
    /// A single overhang (not one of a pair), not yet in a terrain; [`Terrain::add_overhang`]
    /// adds it.
    pub fn new(
        kind: OverhangKind,
        center: Vec3,
        size: Vec3,
        rotation: Quat,
        rpy: Vec3,
        clearance: f32,
    ) -> Overhang {
        Overhang {
            kind,
            center,
            size,
            rotation,
            rpy,
            clearance,
            solid: 0,
            partner: None,
        }
    }

    /// Index of its solid in [`Terrain::solids`].
    pub fn solid(&self) -> usize {
        self.solid
    }

    /// For an opening pair, the other box's index in [`Terrain::overhangs`].
    pub fn partner(&self) -> Option<usize> {
        self.partner
    }

    /// The overhang's solid shape.
    pub fn shape(&self) -> Shape {
        Shape::Cuboid {
            center: self.center,
            half_extents: self.size * 0.5,
            rotation: self.rotation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangles_cover_the_raster_exactly_once() {
        let n = 6;
        let heights: Vec<f64> = (0..n * n)
            .map(|k| ((k % n) / 2 + (k / n) / 3) as f64 * 0.1)
            .collect();
        let rects = merge_rectangles(n, &heights);
        let mut cover = vec![0; n * n];
        for (i0, j0, i1, j1, h) in rects {
            for j in j0..j1 {
                for i in i0..i1 {
                    cover[j * n + i] += 1;
                    assert_eq!(heights[j * n + i], h);
                }
            }
        }
        assert!(cover.iter().all(|&c| c == 1));
    }
}
