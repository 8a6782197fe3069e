//! The ground geometry of one tile type, in tile units.
//!
//! A tile covers the unit square `[0,1]²` (u along +x, v along +y); heights are in metres.
//! Three shape kinds cover every family: a piecewise-constant [`TileShape::Raster`] (steps,
//! stairs, platforms, pits, gaps, narrow paths), piecewise-planar [`TileShape::Planar`] convex
//! pieces (ramps and ramp corners) and a smooth [`TileShape::Heightfield`] (rough ground). This
//! module owns their top-surface queries, rotations and mirrors; turning them into world-space
//! solids happens in [`crate::terrain`].

pub use crate::geometry::Side;

/// The tolerances of tile geometry, in tile units (the unit square) and metres of height, `f64`.
pub mod tolerance {
    /// Distance inside an edge within which a point counts as on a piece (the strict test).
    pub const ON_EDGE: f64 = 1e-9;
    /// The looser on-edge distance tried when no piece holds a point strictly.
    pub const ON_EDGE_LOOSE: f64 = 1e-6;
    /// Height off a piece's plane above which its vertex heights are not planar, metres.
    pub const PLANE_FIT: f64 = 1e-6;
    /// Turn (cross product) at or under which three footprint vertices are not convex.
    pub const CONVEX_TURN: f64 = 1e-12;
    /// Area error above which pieces do not tile the unit square.
    pub const PARTITION_AREA: f64 = 1e-9;
    /// How far inside a tile its edge profile is sampled.
    pub const EDGE_INSET: f64 = 1e-7;
}

/// A convex piece of planar ground: footprint polygon (counter-clockwise, tile units) and the
/// top height at each footprint vertex (the heights lie on one plane).
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Footprint vertices, counter-clockwise, in tile units.
    pub footprint: Vec<[f64; 2]>,
    /// Top height at each vertex, metres.
    pub heights: Vec<f64>,
}

impl Piece {
    /// True when `p` lies inside or on the boundary (within `eps`) of the footprint.
    pub fn contains(&self, p: [f64; 2], eps: f64) -> bool {
        let n = self.footprint.len();
        (0..n).all(|i| {
            let a = self.footprint[i];
            let b = self.footprint[(i + 1) % n];
            let cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            cross >= -eps * len
        })
    }

    /// The plane `z = a*u + b*v + c` through the piece's top vertices.
    pub fn plane(&self) -> [f64; 3] {
        let (p0, p1, p2) = self.best_triangle();
        let (a, b) = (self.footprint[p0], self.footprint[p1]);
        let c = self.footprint[p2];
        let (za, zb, zc) = (self.heights[p0], self.heights[p1], self.heights[p2]);
        let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        let ga = ((zb - za) * (c[1] - a[1]) - (zc - za) * (b[1] - a[1])) / det;
        let gb = ((b[0] - a[0]) * (zc - za) - (c[0] - a[0]) * (zb - za)) / det;
        [ga, gb, za - ga * a[0] - gb * a[1]]
    }

    fn best_triangle(&self) -> (usize, usize, usize) {
        // The three vertices spanning the largest area give the best-conditioned plane.
        let n = self.footprint.len();
        let mut best = (0, 1, 2, 0.0);
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let (a, b, c) = (self.footprint[i], self.footprint[j], self.footprint[k]);
                    let area =
                        ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs();
                    if area > best.3 {
                        best = (i, j, k, area);
                    }
                }
            }
        }
        (best.0, best.1, best.2)
    }

    /// Signed area of the footprint (positive when counter-clockwise).
    pub fn area(&self) -> f64 {
        let n = self.footprint.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.footprint[i], self.footprint[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            * 0.5
    }
}

/// Ground geometry of one tile type in tile units (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum TileShape {
    /// `n × n` cells of constant height, row-major (`heights[j * n + i]`, i along u).
    Raster {
        /// Cells per side.
        n: usize,
        /// Cell heights, metres.
        heights: Vec<f64>,
    },
    /// Convex planar pieces that tile the unit square.
    Planar {
        /// The pieces.
        pieces: Vec<Piece>,
    },
    /// `(n + 1) × (n + 1)` vertex heights, row-major; each cell is split into two triangles
    /// along its (i, j)–(i+1, j+1) diagonal, or along (i+1, j)–(i, j+1) when `flipped` (a
    /// rotation or mirror of a heightfield flips its diagonals).
    Heightfield {
        /// Cells per side.
        n: usize,
        /// Vertex heights, metres.
        heights: Vec<f64>,
        /// Which diagonal splits the cells.
        flipped: bool,
    },
}

/// Rotates a point of the unit square 90° counter-clockwise about its centre.
fn rot90(p: [f64; 2]) -> [f64; 2] {
    [1.0 - p[1], p[0]]
}

impl TileShape {
    /// Height of the top surface at `(u, v)` (clamped into the tile).
    pub fn top(&self, u: f64, v: f64) -> f64 {
        let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
        match self {
            TileShape::Raster { n, heights } => {
                let i = ((u * *n as f64) as usize).min(n - 1);
                let j = ((v * *n as f64) as usize).min(n - 1);
                heights[j * n + i]
            }
            TileShape::Planar { pieces } => {
                let piece = pieces
                    .iter()
                    .find(|p| p.contains([u, v], tolerance::ON_EDGE))
                    .or_else(|| {
                        pieces
                            .iter()
                            .find(|p| p.contains([u, v], tolerance::ON_EDGE_LOOSE))
                    })
                    .unwrap_or(&pieces[0]);
                let [a, b, c] = piece.plane();
                a * u + b * v + c
            }
            TileShape::Heightfield {
                n,
                heights,
                flipped,
            } => {
                let nf = *n as f64;
                let (x, y) = (u * nf, v * nf);
                let i = (x as usize).min(n - 1);
                let j = (y as usize).min(n - 1);
                let (fx, fy) = (x - i as f64, y - j as f64);
                let w = n + 1;
                let h = |i: usize, j: usize| heights[j * w + i];
                let (h00, h10, h11, h01) = (h(i, j), h(i + 1, j), h(i + 1, j + 1), h(i, j + 1));
                match (flipped, fx >= fy, fx + fy <= 1.0) {
                    // diagonal (i,j)-(i+1,j+1): lower-right or upper-left triangle
                    (false, true, _) => h00 + (h10 - h00) * fx + (h11 - h10) * fy,
                    (false, false, _) => h00 + (h01 - h00) * fy + (h11 - h01) * fx,
                    // diagonal (i+1,j)-(i,j+1): lower-left or upper-right triangle
                    (true, _, true) => h00 + (h10 - h00) * fx + (h01 - h00) * fy,
                    (true, _, false) => h11 + (h01 - h11) * (1.0 - fx) + (h10 - h11) * (1.0 - fy),
                }
            }
        }
    }

    /// The lowest and highest top height.
    pub fn height_range(&self) -> (f64, f64) {
        let it: Box<dyn Iterator<Item = f64>> = match self {
            TileShape::Raster { heights, .. } | TileShape::Heightfield { heights, .. } => {
                Box::new(heights.iter().copied())
            }
            TileShape::Planar { pieces } => {
                Box::new(pieces.iter().flat_map(|p| p.heights.iter().copied()))
            }
        };
        it.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| {
            (lo.min(h), hi.max(h))
        })
    }

    /// The largest height jump of the top surface inside the tile, metres: the biggest
    /// difference between neighbouring samples on a 32×32 lattice of cell centres (a step's
    /// riser, a pit's wall, a rough patch's bumps; ramps count their rise per 1/32 tile).
    pub fn max_riser(&self) -> f64 {
        const N: usize = 32;
        let h: Vec<f64> = (0..N * N)
            .map(|k| {
                let (i, j) = (k % N, k / N);
                self.top((i as f64 + 0.5) / N as f64, (j as f64 + 0.5) / N as f64)
            })
            .collect();
        let mut m: f64 = 0.0;
        for j in 0..N {
            for i in 0..N {
                let a = h[j * N + i];
                if i + 1 < N {
                    m = m.max((a - h[j * N + i + 1]).abs());
                }
                if j + 1 < N {
                    m = m.max((a - h[(j + 1) * N + i]).abs());
                }
            }
        }
        m
    }

    /// This shape rotated 90° counter-clockwise about the tile centre.
    pub fn rotated90(&self) -> TileShape {
        match self {
            TileShape::Raster { n, heights } => {
                let n = *n;
                // new cell (i, j) shows old cell (j, n-1-i)
                let heights = (0..n * n)
                    .map(|k| {
                        let (i, j) = (k % n, k / n);
                        heights[(n - 1 - i) * n + j]
                    })
                    .collect();
                TileShape::Raster { n, heights }
            }
            TileShape::Heightfield {
                n,
                heights,
                flipped,
            } => {
                let w = n + 1;
                // new vertex (i, j) shows old vertex (j, n-i)
                let heights = (0..w * w)
                    .map(|k| {
                        let (i, j) = (k % w, k / w);
                        heights[(n - i) * w + j]
                    })
                    .collect();
                TileShape::Heightfield {
                    n: *n,
                    heights,
                    flipped: !flipped,
                }
            }
            TileShape::Planar { pieces } => TileShape::Planar {
                pieces: pieces
                    .iter()
                    .map(|p| Piece {
                        footprint: p.footprint.iter().map(|&q| rot90(q)).collect(),
                        heights: p.heights.clone(),
                    })
                    .collect(),
            },
        }
    }

    /// This shape mirrored across the line u = 0.5.
    pub fn mirrored(&self) -> TileShape {
        match self {
            TileShape::Raster { n, heights } => TileShape::Raster {
                n: *n,
                heights: (0..n * n)
                    .map(|k| heights[(k / n) * n + (n - 1 - k % n)])
                    .collect(),
            },
            TileShape::Heightfield {
                n,
                heights,
                flipped,
            } => {
                let w = n + 1;
                TileShape::Heightfield {
                    n: *n,
                    heights: (0..w * w)
                        .map(|k| heights[(k / w) * w + (n - k % w)])
                        .collect(),
                    flipped: !flipped,
                }
            }
            TileShape::Planar { pieces } => TileShape::Planar {
                pieces: pieces
                    .iter()
                    .map(|p| {
                        // mirroring reverses orientation: reverse to stay counter-clockwise
                        let footprint = p.footprint.iter().rev().map(|q| [1.0 - q[0], q[1]]);
                        Piece {
                            footprint: footprint.collect(),
                            heights: p.heights.iter().rev().copied().collect(),
                        }
                    })
                    .collect(),
            },
        }
    }

    /// A geometry fingerprint: the shape's own data, heights in 0.1 mm, planar pieces in a
    /// canonical order. Two tiles with equal fingerprints are the same tile type (e.g. a
    /// rotation of a symmetric tile); shapes of different kinds or resolutions never compare
    /// equal, even where their surfaces happen to coincide.
    pub fn fingerprint(&self) -> Vec<i64> {
        let q = |h: f64| (h * 1e4).round() as i64;
        match self {
            TileShape::Raster { n, heights } => {
                let mut out = vec![0, *n as i64];
                out.extend(heights.iter().map(|&h| q(h)));
                out
            }
            TileShape::Heightfield {
                n,
                heights,
                flipped,
            } => {
                let mut out = vec![2, *n as i64, *flipped as i64];
                out.extend(heights.iter().map(|&h| q(h)));
                out
            }
            TileShape::Planar { pieces } => {
                let mut canon: Vec<Vec<i64>> = pieces
                    .iter()
                    .map(|p| {
                        let pts: Vec<[i64; 3]> = p
                            .footprint
                            .iter()
                            .zip(&p.heights)
                            .map(|(f, &h)| {
                                [
                                    (f[0] * 1e6).round() as i64,
                                    (f[1] * 1e6).round() as i64,
                                    q(h),
                                ]
                            })
                            .collect();
                        // start at the smallest vertex, keeping the counter-clockwise order
                        let start = (0..pts.len()).min_by_key(|&i| pts[i]).unwrap_or(0);
                        (0..pts.len())
                            .flat_map(|k| pts[(start + k) % pts.len()])
                            .collect()
                    })
                    .collect();
                canon.sort();
                let mut out = vec![1, canon.len() as i64];
                for c in canon {
                    out.push(c.len() as i64);
                    out.extend(c);
                }
                out
            }
        }
    }

    /// Top heights sampled just inside `side` at `m`
    /// evenly spaced points, read counter-clockwise around the tile: +x from −y to +y, +y from
    /// +x to −x, −x from +y to −y, −y from −x to +x. A side of one tile therefore matches the
    /// *reverse* of its neighbour's opposite side.
    pub fn edge_profile(&self, side: Side, m: usize) -> Vec<f64> {
        const EPS: f64 = tolerance::EDGE_INSET;
        (0..m)
            .map(|k| {
                let t = (k as f64 + 0.5) / m as f64;
                let (u, v) = match side {
                    Side::PosX => (1.0 - EPS, t),
                    Side::PosY => (1.0 - t, 1.0 - EPS),
                    Side::NegX => (EPS, 1.0 - t),
                    Side::NegY => (t, EPS),
                };
                self.top(u, v)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step() -> TileShape {
        // west half at 0, east half at 0.2
        TileShape::Raster {
            n: 2,
            heights: vec![0.0, 0.2, 0.0, 0.2],
        }
    }

    #[test]
    fn rotation_moves_sides_counter_clockwise() {
        let s = step();
        let r = s.rotated90();
        for side in Side::ALL {
            assert_eq!(s.edge_profile(side, 6), r.edge_profile(side.next_ccw(), 6));
        }
        // the raised half moves from east to north
        assert_eq!(r.top(0.5, 0.9), 0.2);
        assert_eq!(r.top(0.5, 0.1), 0.0);
        let four = r.rotated90().rotated90().rotated90();
        assert_eq!(four, s);
    }

    #[test]
    fn rotation_and_mirror_agree_for_all_kinds() {
        // a saddle in every cell: the diagonal matters
        let hf = TileShape::Heightfield {
            n: 2,
            heights: vec![0.0, 0.3, 0.0, 0.3, 0.0, 0.3, 0.0, 0.3, 0.0],
            flipped: false,
        };
        let planar = TileShape::Planar {
            pieces: vec![
                Piece {
                    footprint: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
                    heights: vec![0.0, 0.3, 0.3],
                },
                Piece {
                    footprint: vec![[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
                    heights: vec![0.0, 0.3, 0.0],
                },
            ],
        };
        for s in [step(), hf, planar] {
            let r = s.rotated90();
            let m = s.mirrored();
            for &(u, v) in &[
                (0.1, 0.2),
                (0.7, 0.4),
                (0.33, 0.9),
                (0.2, 0.1),
                (0.9, 0.6),
                (0.6, 0.9),
            ] {
                // r(q) = s(R^-1 q), R^-1(u, v) = (v, 1 - u)
                assert!((r.top(u, v) - s.top(v, 1.0 - u)).abs() < 1e-9);
                assert!((m.top(u, v) - s.top(1.0 - u, v)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn planar_plane_interpolates() {
        let p = Piece {
            footprint: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            heights: vec![0.0, 0.5, 0.5, 0.0],
        };
        assert!((p.area() - 1.0).abs() < 1e-12);
        let s = TileShape::Planar { pieces: vec![p] };
        assert!((s.top(0.5, 0.3) - 0.25).abs() < 1e-12);
        assert_eq!(s.edge_profile(Side::NegY, 2), vec![0.125, 0.375]);
    }
}
