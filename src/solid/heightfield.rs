//! [`Heightfield`]: the rough-ground solid, a block whose top is a triangulated height grid.
//! Its checked constructor is the one place its validity is decided (grid size, number of
//! heights, finite numbers, a bottom below the surface), so every reader (meshes, maps, the
//! solid index, the MJCF writer, the physics world) can rely on it instead of checking again.

use glam::{Vec2, Vec3};
use serde::Serialize;

use super::{cell_triangles, grid_point};
use crate::error::Result;

/// A block whose top is a triangulated height grid (rough ground): `(nx + 1) × (ny + 1)`
/// vertex heights, row-major (vertex `(i, j)` at `j * (nx + 1) + i`), over the rectangle
/// `[min, max]`, above a flat bottom; each cell is split along its (i, j)–(i+1, j+1) diagonal,
/// or along (i+1, j)–(i, j+1) when `flipped`.
///
/// Built only by [`Heightfield::new`], so every value is valid: at least one cell each way,
/// the right number of heights, all numbers finite, `min < max` on both axes and the bottom
/// strictly below the lowest height.
///
/// ```
/// use glam::Vec2;
/// use terraingen::Heightfield;
///
/// let hf = Heightfield::new(Vec2::ZERO, Vec2::splat(2.0), 2, 2,
///     vec![0.0, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0], -0.5, false)?;
/// assert_eq!(hf.height(1, 1), 0.4);
/// let z = hf.height_at(Vec2::new(0.5, 0.5)).unwrap(); // halfway along a diagonal
/// assert!((z - 0.2).abs() < 1e-6);
/// assert!(Heightfield::new(Vec2::ZERO, Vec2::ONE, 1, 1, vec![0.0; 3], -1.0, false).is_err());
/// # Ok::<(), terraingen::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Heightfield {
    min: Vec2,
    max: Vec2,
    nx: usize,
    ny: usize,
    heights: Vec<f32>,
    bottom: f32,
    flipped: bool,
}

/// Why [`Heightfield::new`] refused its numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HeightfieldError {
    /// The grid has no cells along x or y.
    #[error("a heightfield needs at least 1 x 1 cells, not {nx} x {ny}")]
    NoCells {
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
    },
    /// The number of heights is not `(nx + 1) × (ny + 1)`.
    #[error("a heightfield of {nx} x {ny} cells needs (nx + 1) x (ny + 1) heights, not {found}")]
    HeightCount {
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// How many heights were given.
        found: usize,
    },
    /// A corner, the bottom or a vertex height is NaN or infinite.
    #[error("heightfield {what} is {value}, not a finite number")]
    NotFinite {
        /// Which number (`min x`, `bottom`, `vertex height 5`, ...).
        what: String,
        /// The number.
        value: f32,
    },
    /// The corners do not span a rectangle of positive area.
    #[error("heightfield corners min {min} and max {max}: expected min < max on both axes")]
    EmptyRectangle {
        /// Minimum corner.
        min: Vec2,
        /// Maximum corner.
        max: Vec2,
    },
    /// The bottom is not strictly below the lowest vertex height.
    #[error("heightfield bottom {bottom} is not below its lowest height {lowest}")]
    BottomNotBelow {
        /// The bottom.
        bottom: f32,
        /// The lowest vertex height.
        lowest: f32,
    },
}

impl Heightfield {
    /// A heightfield of `nx × ny` cells over `[min, max]` with `heights` row-major
    /// (`(nx + 1) × (ny + 1)` of them), a flat `bottom` and the cells' diagonal (see
    /// [`Heightfield`]). Fails with [`crate::Error::Heightfield`] saying which condition of
    /// [`Heightfield`] the numbers break.
    pub fn new(
        min: Vec2,
        max: Vec2,
        nx: usize,
        ny: usize,
        heights: Vec<f32>,
        bottom: f32,
        flipped: bool,
    ) -> Result<Heightfield> {
        Self::check(min, max, nx, ny, &heights, bottom)?;
        Ok(Heightfield {
            min,
            max,
            nx,
            ny,
            heights,
            bottom,
            flipped,
        })
    }

    fn check(
        min: Vec2,
        max: Vec2,
        nx: usize,
        ny: usize,
        heights: &[f32],
        bottom: f32,
    ) -> std::result::Result<(), HeightfieldError> {
        if nx == 0 || ny == 0 {
            return Err(HeightfieldError::NoCells { nx, ny });
        }
        let count = (nx.checked_add(1))
            .zip(ny.checked_add(1))
            .and_then(|(a, b)| a.checked_mul(b));
        if count != Some(heights.len()) {
            return Err(HeightfieldError::HeightCount {
                nx,
                ny,
                found: heights.len(),
            });
        }
        let named = [
            ("bottom", bottom),
            ("min x", min.x),
            ("min y", min.y),
            ("max x", max.x),
            ("max y", max.y),
        ];
        if let Some((what, value)) = named.into_iter().find(|(_, v)| !v.is_finite()) {
            return Err(HeightfieldError::NotFinite {
                what: what.into(),
                value,
            });
        }
        if let Some((k, &value)) = heights.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(HeightfieldError::NotFinite {
                what: format!("vertex height {k}"),
                value,
            });
        }
        if !(min.x < max.x && min.y < max.y) {
            return Err(HeightfieldError::EmptyRectangle { min, max });
        }
        let lowest = lowest(heights);
        // both are finite here (checked above)
        if bottom >= lowest {
            return Err(HeightfieldError::BottomNotBelow { bottom, lowest });
        }
        Ok(())
    }

    /// Minimum x, y corner.
    pub fn min(&self) -> Vec2 {
        self.min
    }

    /// Maximum x, y corner.
    pub fn max(&self) -> Vec2 {
        self.max
    }

    /// Cells along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Cells along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Vertex heights, row-major: vertex `(i, j)` at `j * (nx + 1) + i`.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }

    /// Height of the flat bottom, below every vertex height.
    pub fn bottom(&self) -> f32 {
        self.bottom
    }

    /// Whether the cells are split along (i+1, j)–(i, j+1) instead of (i, j)–(i+1, j+1).
    pub fn flipped(&self) -> bool {
        self.flipped
    }

    /// Height of vertex `(i, j)`, `i <= nx`, `j <= ny`.
    pub fn height(&self, i: usize, j: usize) -> f32 {
        self.heights[j * (self.nx + 1) + i]
    }

    /// Position of vertex `(i, j)` (see [`grid_point`]: the boundary vertices are exactly
    /// `min` and `max`).
    pub fn point(&self, i: usize, j: usize) -> Vec2 {
        grid_point(self.min, self.max, self.nx, self.ny, i, j)
    }

    /// Vertex `(i, j)` of the top surface.
    pub fn vertex(&self, i: usize, j: usize) -> Vec3 {
        self.point(i, j).extend(self.height(i, j))
    }

    /// Size of one cell.
    pub fn cell_size(&self) -> Vec2 {
        (self.max - self.min) / Vec2::new(self.nx as f32, self.ny as f32)
    }

    /// The two triangles of cell `(i, j)` as vertex `(i, j)` pairs, counter-clockwise seen
    /// from above, split along this heightfield's diagonal.
    pub fn cell_triangles(&self, i: usize, j: usize) -> [[(usize, usize); 3]; 2] {
        cell_triangles(i, j, self.flipped)
    }

    /// The lowest vertex height.
    pub fn lowest(&self) -> f32 {
        lowest(&self.heights)
    }

    /// The highest vertex height.
    pub fn highest(&self) -> f32 {
        self.heights
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// Height of the top surface above `p`, interpolated in the cell's triangle holding it,
    /// or `None` outside `[min, max]`. A point a rounding error outside both triangles of
    /// its cell takes the nearest vertex's height.
    pub fn height_at(&self, p: Vec2) -> Option<f32> {
        let (min, max, nx, ny) = (self.min, self.max, self.nx, self.ny);
        if p.x < min.x || p.x > max.x || p.y < min.y || p.y > max.y {
            return None;
        }
        let fx = (p.x - min.x) / (max.x - min.x) * nx as f32;
        let fy = (p.y - min.y) / (max.y - min.y) * ny as f32;
        let i = (fx as usize).min(nx - 1);
        let j = (fy as usize).min(ny - 1);
        self.cell_triangles(i, j)
            .iter()
            .find_map(|t| {
                let q = t.map(|(a, b)| self.point(a, b));
                let wt = crate::index::barycentric(q[0], q[1], q[2], p)?;
                let h = t.map(|(a, b)| self.height(a, b));
                Some(wt[0] * h[0] + wt[1] * h[1] + wt[2] * h[2])
            })
            .or_else(|| {
                Some(self.height((fx.round() as usize).min(nx), (fy.round() as usize).min(ny)))
            })
    }

    /// Volume of the block in cubic metres.
    pub fn volume(&self) -> f32 {
        let cell = self.cell_size();
        let tri = 0.5 * cell.x * cell.y;
        let mut v = 0.0;
        for j in 0..self.ny {
            for i in 0..self.nx {
                for t in self.cell_triangles(i, j) {
                    let mean = t
                        .iter()
                        .map(|&(a, b)| self.height(a, b) - self.bottom)
                        .sum::<f32>()
                        / 3.0;
                    v += tri * mean;
                }
            }
        }
        v
    }
}

fn lowest(heights: &[f32]) -> f32 {
    heights.iter().copied().fold(f32::INFINITY, f32::min)
}

impl From<HeightfieldError> for crate::Error {
    fn from(e: HeightfieldError) -> Self {
        crate::Error::Heightfield(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hf(heights: Vec<f32>, bottom: f32) -> Result<Heightfield> {
        Heightfield::new(Vec2::ZERO, Vec2::new(2.0, 1.0), 2, 1, heights, bottom, true)
    }

    fn kind(r: Result<Heightfield>) -> HeightfieldError {
        match r {
            Err(crate::Error::Heightfield(k)) => k,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_constructor_refuses_every_broken_invariant() {
        let ok = vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5];
        assert!(hf(ok.clone(), -0.5).is_ok());
        let e = Heightfield::new(Vec2::ZERO, Vec2::ONE, 0, 3, vec![0.0; 4], -1.0, false);
        assert_eq!(kind(e), HeightfieldError::NoCells { nx: 0, ny: 3 });
        assert_eq!(
            kind(hf(vec![0.0; 5], -1.0)),
            HeightfieldError::HeightCount {
                nx: 2,
                ny: 1,
                found: 5
            }
        );
        // (nx + 1)(ny + 1) overflowing is a wrong count, not a panic
        let e = Heightfield::new(Vec2::ZERO, Vec2::ONE, usize::MAX, 1, vec![], -1.0, false);
        assert!(matches!(kind(e), HeightfieldError::HeightCount { .. }));
        let mut nan = ok.clone();
        nan[5] = f32::NAN;
        let e = kind(hf(nan, -1.0));
        assert!(
            matches!(&e, HeightfieldError::NotFinite { what, .. } if what == "vertex height 5")
        );
        assert_eq!(
            e.to_string(),
            "heightfield vertex height 5 is NaN, not a finite number"
        );
        // ground_bottom = -1e300 as f32 is -inf
        let e = kind(hf(ok.clone(), -1e300_f64 as f32));
        assert_eq!(
            e.to_string(),
            "heightfield bottom is -inf, not a finite number"
        );
        let e = Heightfield::new(
            Vec2::ONE,
            Vec2::new(2.0, 1.0),
            1,
            1,
            vec![0.0; 4],
            -1.0,
            false,
        );
        assert!(matches!(kind(e), HeightfieldError::EmptyRectangle { .. }));
        assert_eq!(
            kind(hf(ok.clone(), 0.0)),
            HeightfieldError::BottomNotBelow {
                bottom: 0.0,
                lowest: 0.0
            }
        );
        let e = crate::Error::from(HeightfieldError::NoCells { nx: 0, ny: 0 });
        assert_eq!(
            e.to_string(),
            "a heightfield needs at least 1 x 1 cells, not 0 x 0"
        );
    }

    #[test]
    fn accessors_and_queries_follow_the_layout() {
        let h = hf(vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5], -0.5).unwrap();
        assert_eq!(
            (h.nx(), h.ny(), h.flipped(), h.bottom()),
            (2, 1, true, -0.5)
        );
        assert_eq!(h.height(2, 0), 0.2);
        assert_eq!(h.height(0, 1), 0.3);
        assert_eq!(h.vertex(2, 1), Vec3::new(2.0, 1.0, 0.5));
        assert_eq!(h.cell_size(), Vec2::ONE);
        assert_eq!((h.lowest(), h.highest()), (0.0, 0.5));
        assert_eq!(h.cell_triangles(1, 0), cell_triangles(1, 0, true));
        // on a vertex, the vertex's height; outside, nothing
        assert_eq!(h.height_at(Vec2::new(1.0, 1.0)), Some(0.4));
        assert_eq!(h.height_at(Vec2::new(2.1, 0.5)), None);
        // the heights are linear in x and y (0.1 x + 0.3 y), so every triangle agrees
        let z = h.height_at(Vec2::new(0.25, 0.5)).unwrap();
        assert!((z - 0.175).abs() < 1e-6, "{z}");
        // a linear top: volume = area × mean height above the bottom
        let want = 2.0 * (0.25 + 0.5);
        assert!((h.volume() - want).abs() < 1e-5, "{}", h.volume());
    }
}
