//! The pipeline: tile library + config + seed → [`Terrain`].
//!
//! [`Generator`] does the seed-independent work once (validating the config, computing edge
//! labels and rules, resolving weights, fixed cells and the border), so batch generation pays
//! it only once; [`generate`] is the one-call form. [`World`] makes a world too large for one
//! terrain chunk by chunk, each chunk a terrain that joins its neighbours exactly.

use glam::Vec2;

use crate::config::{Config, FixedCell};
use crate::connectivity::Connectivity;
use crate::error::{Error, Result};
use crate::geometry::tolerance::HEIGHT_SLACK;
use crate::geometry::Side;
use crate::overhangs::add_overhangs;
use crate::rng;
use crate::terrain::{
    ground_bytes, ground_solids, max_tile_bytes, Terrain, TileGrid, MAX_GROUND_BYTES,
};
use crate::tiles::TileLibrary;
use crate::wfc::{self, Problem};

/// Prepared generation for one library and config; call [`Generator::generate`] per seed.
#[derive(Debug, Clone)]
pub struct Generator<'a> {
    library: &'a TileLibrary,
    config: Config,
    connectivity: Connectivity,
    weights: Vec<f64>,
    restrictions: Vec<(usize, Vec<usize>)>,
    excluded: Vec<usize>,
    /// the most bytes any tile's ground solids take (measured at the first generation)
    max_tile_bytes: std::sync::OnceLock<u64>,
}

/// The spawn cell of a grid `height` tiles tall: the middle of the west (x = 0) column.
pub(crate) fn spawn_cell(height: usize) -> (usize, usize) {
    (0, height / 2)
}

impl<'a> Generator<'a> {
    /// Validates `config` against `library` and prepares the solver rules.
    pub fn new(library: &'a TileLibrary, config: &Config) -> Result<Self> {
        config.validate()?;
        let (lo, _) = library.height_range();
        if lo <= config.ground_bottom + 0.01 {
            return Err(Error::config(
                "ground_bottom",
                config.ground_bottom,
                &format!("a height below the lowest tile point {lo:.3} m by at least 0.01 m"),
            ));
        }
        let connectivity = Connectivity::new(library, &config.connectivity, config.tile_size)?;
        Self::with_connectivity(library, config, connectivity)
    }

    /// A generator for another config of the same library (a difficulty level, say), reusing
    /// this one's edge labels and rules when the connectivity settings and tile size are the
    /// same, so only the weights and constraints are prepared again.
    pub fn for_config(&self, config: &Config) -> Result<Generator<'a>> {
        if config.connectivity != self.config.connectivity
            || config.tile_size != self.config.tile_size
            || config.ground_bottom != self.config.ground_bottom
        {
            return Generator::new(self.library, config);
        }
        config.validate()?;
        Self::with_connectivity(self.library, config, self.connectivity.clone())
    }

    /// The rest of [`Generator::new`], once the rules exist.
    fn with_connectivity(
        library: &'a TileLibrary,
        config: &Config,
        connectivity: Connectivity,
    ) -> Result<Self> {
        let (w, h) = config.grid;
        let mut weights: Vec<f64> = library.tiles().iter().map(|t| t.weight).collect();
        for (fam, wt) in &config.family_weights {
            let tiles: Vec<usize> = library.family_tiles(fam).collect();
            if tiles.is_empty() {
                return Err(Error::config(
                    "family_weights",
                    fam,
                    &format!(
                        "a family of the tile library ({})",
                        library
                            .families()
                            .iter()
                            .map(|f| f.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            let n = tiles.len() as f64;
            for t in tiles {
                weights[t] = wt / n;
            }
        }
        let find = |name: &str, context: &str| {
            library.index_of(name).ok_or_else(|| Error::UnknownTile {
                name: name.to_string(),
                context: context.to_string(),
                count: library.len(),
            })
        };
        for (name, wt) in &config.tile_weights {
            weights[find(name, "tile_weights")?] = *wt;
        }
        let mut excluded = Vec::new();
        if let Some(limit) = config.max_riser {
            for (t, &r) in library.risers().iter().enumerate() {
                if r > limit + HEIGHT_SLACK {
                    weights[t] = 0.0;
                    excluded.push(t);
                }
            }
        }
        if weights.iter().all(|&w| w == 0.0) {
            return Err(Error::EmptyTileSet(
                "every tile has weight 0 (family_weights / tile_weights)".into(),
            ));
        }
        let mut restrictions: Vec<(usize, Vec<usize>)> = Vec::new();
        if let Some(name) = &config.spawn {
            let t = find(
                name,
                "spawn (name one of your tiles, or set `spawn: None` in the config)",
            )?;
            let (x, y) = spawn_cell(h);
            restrictions.push((y * w + x, vec![t]));
        }
        for f in &config.fixed {
            let t = find(&f.tile, &format!("fixed cell ({}, {})", f.x, f.y))?;
            restrictions.push((f.y * w + f.x, vec![t]));
        }
        if let Some(level) = config.border {
            for side in Side::ALL {
                let allowed = connectivity.tiles_flat_on_side(side, level);
                if allowed.is_empty() {
                    return Err(Error::EmptyTileSet(format!(
                        "no tile has a side flat at the border height {level} m"
                    )));
                }
                let cells: Vec<usize> = match side {
                    Side::PosX => (0..h).map(|y| y * w + w - 1).collect(),
                    Side::PosY => (0..w).map(|x| (h - 1) * w + x).collect(),
                    Side::NegX => (0..h).map(|y| y * w).collect(),
                    Side::NegY => (0..w).collect(),
                };
                restrictions.extend(cells.into_iter().map(|c| (c, allowed.clone())));
            }
        }
        Ok(Generator {
            library,
            config: config.clone(),
            connectivity,
            weights,
            restrictions,
            excluded,
            max_tile_bytes: std::sync::OnceLock::new(),
        })
    }

    /// The config in use.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The edge labels and rules in use.
    pub fn connectivity(&self) -> &Connectivity {
        &self.connectivity
    }

    /// Solves only the tile grid for `seed`: in one piece ([`wfc::solve`]) up to
    /// `wfc.chunked_above` cells (16,384 = 128 × 128 by default), in chunks of `wfc.chunk`
    /// cells ([`wfc::solve_chunked`]) above.
    pub fn solve_grid(&self, seed: u64) -> Result<wfc::Solution> {
        let (w, h) = self.config.grid;
        let problem = Problem {
            rules: &self.connectivity.rules,
            width: w,
            height: h,
            weights: self.weights.clone(),
            restrictions: self.restrictions.clone(),
            excluded: self.excluded.clone(),
        };
        let o = &self.config.wfc;
        if w * h > o.chunked_above {
            return Ok(wfc::solve_chunked(&problem, seed, o, o.chunk)?);
        }
        Ok(wfc::solve(&problem, seed, o)?)
    }

    /// Generates the terrain for `seed`: solve, assemble the ground, add overhangs.
    pub fn generate(&self, seed: u64) -> Result<Terrain> {
        let solution = self.solve_grid(seed)?;
        let s = self.config.tile_size as f32;
        let grid = TileGrid {
            width: solution.width,
            height: solution.height,
            tile_size: s,
            names: solution
                .tiles
                .iter()
                .map(|&t| self.library.tiles()[t].name.clone())
                .collect(),
            tiles: solution.tiles,
        };
        // the exact count only where the most any grid of this size could take is too much
        let most = *self
            .max_tile_bytes
            .get_or_init(|| max_tile_bytes(self.library));
        let bound = (grid.tiles.len() as u64).saturating_mul(most);
        let bytes = if bound > MAX_GROUND_BYTES {
            ground_bytes(self.library, &grid)
        } else {
            bound
        };
        if bytes > MAX_GROUND_BYTES {
            return Err(Error::too_large(
                "grid",
                format!("{}x{}", grid.width, grid.height),
                format!("{bytes} bytes of ground solids for the solved tiles"),
                format!("{MAX_GROUND_BYTES} bytes (2 GiB)"),
            ));
        }
        let bottom = self.config.ground_bottom as f32;
        let solids = ground_solids(self.library, &grid, bottom)?;
        // spawn area: the spawn cell, whether or not a spawn tile is forced there
        let (sx, sy) = spawn_cell(grid.height);
        let spawn_min = Vec2::new(sx as f32, sy as f32) * s;
        let mut terrain = Terrain::new(
            seed,
            grid,
            solids,
            [spawn_min, spawn_min + Vec2::splat(s)],
            bottom,
        );
        terrain.stats.wfc = solution.stats;
        if let Some(o) = &self.config.overhangs {
            add_overhangs(&mut terrain, o, rng::derive(seed, &[rng::tag::OVERHANGS]))?;
        }
        Ok(terrain)
    }
}

/// Generates one terrain from a library, a config and a seed.
///
/// ```
/// use terraingen::{generate, Config, TileLibrary};
/// let library = TileLibrary::default();
/// let config = Config { grid: (4, 4), ..Config::default() };
/// let terrain = generate(&library, &config, 3).unwrap();
/// assert_eq!(terrain.grid.tiles.len(), 16);
/// ```
pub fn generate(library: &TileLibrary, config: &Config, seed: u64) -> Result<Terrain> {
    Generator::new(library, config)?.generate(seed)
}

/// Tag of the world chunks' seeds (`hash(seed, WORLD_TAG, i, j)`).
const WORLD_TAG: u64 = 0x574f_524c;

/// A large world of `config.grid` tiles made chunk by chunk, for simulators that page terrain
/// in and out: chunk `(i, j)` covers tiles `[i C, (i+1) C) × [j C, (j+1) C)` (fewer at the
/// east and north ends) and is a [`Terrain`] of its own, in its own coordinates with its
/// south-west corner at [`WorldChunk::origin`].
///
/// Each chunk is solved alone with its outer edges flat at the seam height (`config.border`,
/// 0 m if unset), so neighbouring chunks always join: their shared edges are both flat at that
/// height, and their ground solids meet exactly along it. A chunk depends only on (seed,
/// config, chunk size, chunk coordinates): not on which other chunks were made, nor in what
/// order. The world's fixed cells and spawn tile go to the chunks that hold them; overhangs are
/// placed per chunk, inside it. The price of independence: terrain features never cross a
/// chunk edge (a flat line at the seam height runs along every chunk boundary).
#[derive(Debug, Clone)]
pub struct World<'a> {
    /// the world's generator, without overhangs (their size budgets apply per chunk)
    base: Generator<'a>,
    chunk: usize,
    overhangs: Option<crate::config::OverhangConfig>,
}

/// One chunk of a [`World`].
#[derive(Debug, Clone, PartialEq)]
pub struct WorldChunk {
    /// Chunk coordinates `(i, j)`.
    pub index: (usize, usize),
    /// Grid cell of the chunk's south-west tile in the world, `(i C, j C)`.
    pub cell: (usize, usize),
    /// World position of the chunk's south-west corner, metres (its terrain's (0, 0)).
    pub origin: (f64, f64),
    /// The chunk's config (its grid, flat border, fixed cells) as it was generated.
    pub config: Config,
    /// The chunk's terrain, in chunk coordinates.
    pub terrain: Terrain,
}

impl<'a> World<'a> {
    /// A world of `config.grid` tiles in chunks of `chunk` × `chunk` tiles
    /// ([`crate::wfc::chunked::CHUNK_RANGE`]).
    pub fn new(library: &'a TileLibrary, config: &Config, chunk: usize) -> Result<World<'a>> {
        let (lo, hi) = wfc::chunked::CHUNK_RANGE;
        if !(lo..=hi).contains(&chunk) {
            return Err(Error::config("chunk", chunk, "8 to 1000 tiles"));
        }
        let ground = Config {
            overhangs: None,
            ..config.clone()
        };
        let base = Generator::new(library, &ground)?;
        let world = World {
            base,
            chunk,
            overhangs: config.overhangs.clone(),
        };
        // every chunk's config is valid once one full chunk's is
        world.chunk_config((0, 0))?;
        Ok(world)
    }

    /// Chunks along x and y.
    pub fn chunks(&self) -> (usize, usize) {
        let (w, h) = self.base.config.grid;
        (w.div_ceil(self.chunk), h.div_ceil(self.chunk))
    }

    /// The config chunk `(i, j)` is generated with: its grid, the seam height as its border,
    /// and the world's fixed cells and spawn tile that fall in it, moved to chunk coordinates.
    pub fn chunk_config(&self, (i, j): (usize, usize)) -> Result<Config> {
        let (nx, ny) = self.chunks();
        if i >= nx || j >= ny {
            return Err(Error::config(
                "chunk",
                format!("({i}, {j})"),
                &format!("a chunk of the {nx}x{ny} chunks of the world"),
            ));
        }
        let world = &self.base.config;
        let (c, (w, h)) = (self.chunk, world.grid);
        let (x0, y0) = (i * c, j * c);
        let (cw, ch) = ((x0 + c).min(w) - x0, (y0 + c).min(h) - y0);
        let inside = |x: usize, y: usize| (x0..x0 + cw).contains(&x) && (y0..y0 + ch).contains(&y);
        let mut fixed: Vec<FixedCell> = world
            .fixed
            .iter()
            .filter(|f| inside(f.x, f.y))
            .map(|f| FixedCell {
                x: f.x - x0,
                y: f.y - y0,
                tile: f.tile.clone(),
            })
            .collect();
        let (sx, sy) = spawn_cell(h);
        if let (Some(tile), true) = (&world.spawn, inside(sx, sy)) {
            fixed.push(FixedCell {
                x: sx - x0,
                y: sy - y0,
                tile: tile.clone(),
            });
        }
        let config = Config {
            grid: (cw, ch),
            border: Some(world.border.unwrap_or(0.0)),
            spawn: None,
            fixed,
            overhangs: self.overhangs.clone(),
            ..world.clone()
        };
        config.validate()?;
        Ok(config)
    }

    /// Generates chunk `(i, j)` of the world with seed `seed`.
    pub fn chunk(&self, seed: u64, (i, j): (usize, usize)) -> Result<WorldChunk> {
        let config = self.chunk_config((i, j))?;
        let chunk_seed = rng::derive(seed, &[WORLD_TAG, i as u64, j as u64]);
        let terrain = self.base.for_config(&config)?.generate(chunk_seed)?;
        let s = self.base.config.tile_size;
        let cell = (i * self.chunk, j * self.chunk);
        Ok(WorldChunk {
            index: (i, j),
            cell,
            origin: (cell.0 as f64 * s, cell.1 as f64 * s),
            config,
            terrain,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generator_for_another_level_matches_a_fresh_one() {
        let lib = TileLibrary::default();
        let base = Config {
            grid: (6, 6),
            ..Config::default()
        };
        let top = Generator::new(&lib, &base).unwrap();
        for level in 0..3 {
            let config = crate::levels::graded(&base, &lib, level, 3);
            let shared = top.for_config(&config).unwrap();
            let fresh = Generator::new(&lib, &config).unwrap();
            assert_eq!(
                shared.generate(4).unwrap(),
                fresh.generate(4).unwrap(),
                "level {level}"
            );
        }
        // other connectivity settings get their own rules
        let coarse = Config {
            tile_size: 1.0,
            ..base.clone()
        };
        let other = top.for_config(&coarse).unwrap();
        assert_eq!(
            other.generate(4).unwrap(),
            generate(&lib, &coarse, 4).unwrap()
        );
        assert!(top
            .for_config(&Config {
                grid: (0, 0),
                ..base
            })
            .is_err());
    }
}
