//! Tile families (RON data) and the tile library they expand into.
//!
//! A *family* is one RON file (see `tiles/` in the repository, embedded in the binary at build
//! time). It names parameters with lists of values, an optional `when` filter, the rotations
//! (and optionally mirrors) to generate, and a ground rule written in the [`crate::expr`]
//! language. Expanding every family over the cartesian product of its parameters, rotations and
//! mirrors, and dropping geometric duplicates (e.g. rotations of a symmetric tile), gives the
//! [`TileLibrary`]: a list of [`TileType`]s with stable names such as
//! `stairs_n4_r0.15_h0.20_rot90`.
//!
//! ```ron
//! Family(
//!     name: "stairs",
//!     description: "A straight flight of `treads` treads rising by `riser` toward +x.",
//!     params: { "treads": [3, 4], "riser": [0.1, 0.15], "h": [0.0, 0.2] },
//!     when: "h + riser * (treads - 1) <= 1.0",
//!     label: "n{treads}_r{riser}_h{h}",
//!     rotations: [0, 90, 180, 270],
//!     ground: Raster(cells: 12, height: "h + riser * floor(u * treads)"),
//! )
//! ```

pub mod shape;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use rayon::prelude::*;
use serde::Deserialize;

use crate::error::{Error, FamilyErrorKind, FootprintProblem, HeightsProblem, Result};
use crate::expr::Expr;
pub use shape::{tolerance, Piece, TileShape};

/// One family as written in its RON file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Family")]
pub struct FamilyDef {
    /// Family name; also the first part of every tile name.
    pub name: String,
    /// What the family is, for `terraingen tiles`.
    #[serde(default)]
    pub description: String,
    /// Parameter name → values. Every combination is expanded.
    #[serde(default)]
    pub params: BTreeMap<String, Vec<f64>>,
    /// Optional filter over the parameters: combinations where it is 0 are skipped.
    #[serde(default)]
    pub when: Option<String>,
    /// Tile-name middle part with `{param}` placeholders; default: `name{value}` per parameter.
    #[serde(default)]
    pub label: Option<String>,
    /// Rotations to generate, degrees counter-clockwise (multiples of 90).
    #[serde(default = "default_rotations")]
    pub rotations: Vec<u32>,
    /// Also generate the mirror image of every rotation.
    #[serde(default)]
    pub mirror: bool,
    /// Relative frequency of the whole family in generated terrain (split evenly over its tiles).
    #[serde(default = "one")]
    pub weight: f64,
    /// The ground rule.
    pub ground: GroundDef,
}

fn default_rotations() -> Vec<u32> {
    vec![0]
}
fn one() -> f64 {
    1.0
}

/// How a family's ground is described.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GroundDef {
    /// Piecewise-constant: `height` evaluated at the centre of each of `cells × cells` cells.
    /// Becomes boxes.
    Raster {
        /// Cells per side.
        cells: usize,
        /// Height expression over `u`, `v` and the parameters.
        height: String,
    },
    /// Convex planar pieces; each piece's `height` is evaluated at its footprint vertices.
    /// Becomes convex prisms.
    Planar {
        /// The pieces; their footprints must tile the unit square.
        pieces: Vec<PieceDef>,
    },
    /// Smooth surface: `height` evaluated at the `(cells + 1)²` vertices. Becomes a heightfield
    /// patch. Pin the border to a level (e.g. with `border(u, v)`) so the tile can connect.
    Heightfield {
        /// Cells per side.
        cells: usize,
        /// Height expression over `u`, `v` and the parameters.
        height: String,
    },
}

/// One convex piece of a [`GroundDef::Planar`] family.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Piece")]
pub struct PieceDef {
    /// Footprint vertices in tile units, counter-clockwise.
    pub footprint: Vec<(f64, f64)>,
    /// Height expression over `u`, `v` and the parameters, evaluated at each vertex.
    pub height: String,
}

/// One tile type of the library.
#[derive(Debug, Clone)]
pub struct TileType {
    /// Unique name, e.g. `stairs_n4_r0.15_h0.20_rot90`.
    pub name: String,
    /// Index of its family in [`TileLibrary::families`].
    pub family: usize,
    /// Parameter values it was expanded from (sorted by name).
    pub params: Vec<(String, f64)>,
    /// Rotation counter-clockwise.
    pub rotation: Rotation,
    /// Whether it is the mirror image.
    pub mirrored: bool,
    /// Selection weight (family weight divided by the family's tile count).
    pub weight: f64,
    /// Ground geometry in tile units.
    pub shape: TileShape,
}

/// A quarter-turn rotation of a tile, counter-clockwise seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rotation {
    /// Unrotated.
    R0,
    /// 90° counter-clockwise.
    R90,
    /// 180°.
    R180,
    /// 270° counter-clockwise (90° clockwise).
    R270,
}

impl Rotation {
    /// All four, in increasing angle.
    pub const ALL: [Rotation; 4] = [Rotation::R0, Rotation::R90, Rotation::R180, Rotation::R270];

    /// The rotation of `degrees` (0, 90, 180 or 270), or `None` for any other angle.
    pub fn from_degrees(degrees: u32) -> Option<Rotation> {
        Rotation::ALL.into_iter().find(|r| r.degrees() == degrees)
    }

    /// The angle in degrees counter-clockwise.
    pub fn degrees(self) -> u32 {
        90 * self.quarter_turns()
    }

    /// Quarter turns counter-clockwise (0 to 3).
    pub fn quarter_turns(self) -> u32 {
        self as u32
    }
}

/// A family after expansion.
#[derive(Debug, Clone)]
pub struct Family {
    /// Family name.
    pub name: String,
    /// Description from the RON file.
    pub description: String,
    /// The file it came from.
    pub file: String,
    /// Family weight.
    pub weight: f64,
    /// Number of distinct tile types it contributed.
    pub count: usize,
    /// Number of expanded variants dropped because their geometry equals an earlier tile.
    pub duplicates: usize,
}

/// The expanded set of tile types that WFC draws from.
///
/// Its parts index each other (a tile's [`TileType::family`], the name index), so they are
/// read through accessors and never changed after loading.
#[derive(Debug, Clone)]
pub struct TileLibrary {
    /// Families in load order (files sorted by name).
    families: Vec<Family>,
    /// Tile types, grouped by family in load order.
    tiles: Vec<TileType>,
    by_name: HashMap<String, usize>,
    risers: std::sync::OnceLock<Vec<f64>>,
}

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/default_tiles.rs"));
}

impl Default for TileLibrary {
    /// The built-in library of exactly 1570 tile types, from the RON files under `tiles/`
    /// embedded at build time.
    fn default() -> Self {
        let sources: Vec<(String, String)> = embedded::FILES
            .iter()
            .map(|(name, text)| (format!("<embedded tiles/{name}>"), text.to_string()))
            .collect();
        // The embedded files are tested; failing here is a build defect, not user input.
        TileLibrary::from_sources(&sources).expect("the embedded tile library is valid")
    }
}

impl TileLibrary {
    /// Loads every `*.ron` file in `dir` (sorted by file name) as one family each.
    ///
    /// Only regular files are read (a FIFO or device named `*.ron` is an error, not a hang),
    /// each at most [`crate::error::MAX_INPUT_BYTES`], at most [`MAX_FAMILY_FILES`] of them;
    /// the expansion is sized before it runs ([`MAX_LIBRARY_VALUES`], [`MAX_EXPRESSION_WORK`]).
    pub fn load(dir: impl AsRef<Path>) -> Result<TileLibrary> {
        let dir = dir.as_ref();
        let read_err = |cause| Error::Read {
            path: dir.to_path_buf(),
            cause,
        };
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .map_err(read_err)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "ron"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(Error::EmptyTileSet(format!(
                "{} has no *.ron family files",
                dir.display()
            )));
        }
        if files.len() > MAX_FAMILY_FILES {
            return Err(Error::too_large(
                "tile folder",
                dir.display(),
                format!("{} *.ron family files", files.len()),
                format!("{MAX_FAMILY_FILES} files"),
            ));
        }
        let sources = files
            .iter()
            .map(|p| crate::error::read_text(p).map(|t| (p.display().to_string(), t)))
            .collect::<Result<Vec<_>>>()?;
        TileLibrary::from_sources(&sources)
    }

    /// Builds a library from `(file name, RON text)` pairs, one family per file.
    pub fn from_sources(sources: &[(String, String)]) -> Result<TileLibrary> {
        let defs = sources
            .iter()
            .map(|(file, text)| {
                crate::error::parse_ron::<FamilyDef>(text, file).map(|d| (file.clone(), d))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut seen_names: HashMap<&str, &str> = HashMap::new();
        for (file, def) in &defs {
            if let Some(prev) = seen_names.insert(&def.name, file) {
                return Err(family_err(
                    file,
                    &def.name,
                    FamilyErrorKind::DuplicateName {
                        other_file: prev.to_string(),
                    },
                ));
            }
        }
        let plans = defs
            .iter()
            .map(|(file, def)| plan(file, def))
            .collect::<Result<Vec<_>>>()?;
        check_budget(&plans)?;
        let expanded = plans
            .par_iter()
            .map(Plan::expand)
            .collect::<Result<Vec<_>>>()?;

        let mut families = Vec::new();
        let mut tiles: Vec<TileType> = Vec::new();
        let mut fingerprints: HashMap<Vec<i64>, usize> = HashMap::new();
        for (fi, ((file, def), variants)) in defs.iter().zip(expanded).enumerate() {
            let mut kept = Vec::new();
            let mut duplicates = 0;
            for (mut tile, fp) in variants {
                if fingerprints.contains_key(&fp) {
                    duplicates += 1;
                    continue;
                }
                fingerprints.insert(fp, tiles.len() + kept.len());
                tile.family = fi;
                kept.push(tile);
            }
            let count = kept.len();
            for t in &mut kept {
                t.weight = def.weight / count.max(1) as f64;
            }
            tiles.extend(kept);
            families.push(Family {
                name: def.name.clone(),
                description: def.description.clone(),
                file: file.clone(),
                weight: def.weight,
                count,
                duplicates,
            });
        }
        if tiles.is_empty() {
            return Err(Error::EmptyTileSet(
                "the families expand to no tile (check their params and `when` filters)".into(),
            ));
        }

        let mut by_name = HashMap::new();
        for (i, t) in tiles.iter().enumerate() {
            if by_name.insert(t.name.clone(), i).is_some() {
                return Err(family_err(
                    &families[t.family].file,
                    &families[t.family].name,
                    FamilyErrorKind::DuplicateTile {
                        tile: t.name.clone(),
                    },
                ));
            }
        }
        Ok(TileLibrary {
            families,
            tiles,
            by_name,
            risers: std::sync::OnceLock::new(),
        })
    }

    /// [`TileShape::max_riser`] of every tile, computed once (in parallel) on first use.
    pub fn risers(&self) -> &[f64] {
        self.risers.get_or_init(|| {
            use rayon::prelude::*;
            self.tiles.par_iter().map(|t| t.shape.max_riser()).collect()
        })
    }

    /// Families in load order (files sorted by name).
    pub fn families(&self) -> &[Family] {
        &self.families
    }

    /// Tile types, grouped by family in load order; a tile's index here is the index the
    /// solver, [`TileLibrary::index_of`] and [`crate::TileGrid::tiles`] use.
    pub fn tiles(&self) -> &[TileType] {
        &self.tiles
    }

    /// The tile at `index` (panics if out of range, like slice indexing).
    pub fn tile(&self, index: usize) -> &TileType {
        &self.tiles[index]
    }

    /// The family of the tile at `index`.
    pub fn family_of(&self, index: usize) -> &Family {
        &self.families[self.tiles[index].family]
    }

    /// Number of tile types.
    pub fn len(&self) -> usize {
        self.tiles.len()
    }

    /// True when the library has no tiles (never the case for a loaded library).
    pub fn is_empty(&self) -> bool {
        self.tiles.is_empty()
    }

    /// Index of the tile called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Indices of the tiles of the family called `name`.
    pub fn family_tiles(&self, name: &str) -> impl Iterator<Item = usize> + '_ {
        let fam = self.families.iter().position(|f| f.name == name);
        self.tiles
            .iter()
            .enumerate()
            .filter(move |(_, t)| Some(t.family) == fam)
            .map(|(i, _)| i)
    }

    /// Lowest and highest ground height over all tiles.
    pub fn height_range(&self) -> (f64, f64) {
        self.tiles
            .iter()
            .map(|t| t.shape.height_range())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (lo, hi)| {
                (a.min(lo), b.max(hi))
            })
    }
}

/// Most parameter combinations one family may expand.
pub const MAX_COMBINATIONS: usize = 100_000;

/// Most pieces a [`GroundDef::Planar`] family may have.
pub const MAX_PIECES: usize = 256;

/// Most vertices a planar piece's footprint may have.
pub const MAX_FOOTPRINT_VERTICES: usize = 64;

/// Most family files a tile folder may hold (each is read whole, at most
/// [`crate::error::MAX_INPUT_BYTES`]).
pub const MAX_FAMILY_FILES: usize = 1000;

fn family_err(file: &str, family: &str, kind: FamilyErrorKind) -> Error {
    Error::Family {
        file: file.to_string(),
        family: family.to_string(),
        kind: Box::new(kind),
    }
}

/// Formats a parameter value for tile names: shortest form, at least two decimals for
/// fractional values (`0.15`, `0.20`, `3`).
fn fmt_value(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e9 {
        format!("{}", x as i64)
    } else {
        let s = format!("{x:.3}");
        let s = s.trim_end_matches('0');
        if s.split('.').nth(1).is_some_and(|d| d.len() < 2) {
            format!("{x:.2}")
        } else {
            s.to_string()
        }
    }
}

/// Most height values a library's expansion may compute and store, summed over its families:
/// parameter combinations × variants (rotations × mirrors) × height samples per tile
/// (`cells²` for a raster, `(cells + 1)²` for a heightfield, footprint vertices for planar
/// pieces). 16 million values is about 128 MB of heights plus as much for fingerprints; the
/// built-in library needs about 0.5 million.
pub const MAX_LIBRARY_VALUES: usize = 16_000_000;

/// Most tile variants a library's expansion may make, summed over its families, before the
/// `when` filter and de-duplication: parameter combinations × rotations × mirrors.
pub const MAX_LIBRARY_VARIANTS: usize = 1_000_000;

/// Most expression work a library's expansion may do, summed over its families: evaluations
/// (combinations × height samples, plus one `when` test per combination) × the length in
/// characters of the expression evaluated. A billion is a few seconds of evaluation.
pub const MAX_EXPRESSION_WORK: u64 = 1_000_000_000;

/// A family's ground rule with its expressions parsed.
enum Rule {
    Raster(usize, Expr),
    Planar(Vec<(Vec<[f64; 2]>, Expr)>),
    Heightfield(usize, Expr),
}

impl Rule {
    /// Height samples per tile, and the characters of expression evaluated for them.
    fn samples(&self) -> (usize, u64) {
        match self {
            Rule::Raster(n, e) => (n * n, (n * n) as u64 * e.source().len() as u64),
            Rule::Heightfield(n, e) => {
                let k = (n + 1) * (n + 1);
                (k, k as u64 * e.source().len() as u64)
            }
            Rule::Planar(pieces) => pieces.iter().fold((0, 0), |(k, w), (fp, e)| {
                (k + fp.len(), w + (fp.len() * e.source().len()) as u64)
            }),
        }
    }
}

/// A checked family, ready to expand: its parameter names, parsed expressions, variants and
/// the size of its expansion.
struct Plan<'a> {
    file: &'a str,
    def: &'a FamilyDef,
    names: Vec<&'a str>,
    when: Option<Expr>,
    rule: Rule,
    /// Parameter combinations before the `when` filter.
    combinations: usize,
    /// Height values the expansion stores (see [`MAX_LIBRARY_VALUES`]).
    values: usize,
    /// Expression work of the expansion (see [`MAX_EXPRESSION_WORK`]).
    work: u64,
    /// Tiles the expansion makes before the `when` filter and de-duplication.
    variants: usize,
}

/// Checks a family's name, weight, rotations, parameters and ground rule, and sizes its
/// expansion; nothing is expanded yet.
fn plan<'a>(file: &'a str, def: &'a FamilyDef) -> Result<Plan<'a>> {
    let err = |kind: FamilyErrorKind| family_err(file, &def.name, kind);
    check_header(def).map_err(err)?;
    let names: Vec<&str> = def.params.keys().map(String::as_str).collect();
    let mut vars = vec!["u", "v"];
    vars.extend(&names);
    let parse = |what: &str, text: &str, vars: &[&str]| {
        Expr::parse(text, vars).map_err(|source| {
            err(FamilyErrorKind::Expression {
                what: what.to_string(),
                text: text.to_string(),
                source,
            })
        })
    };
    let when = def
        .when
        .as_deref()
        .map(|w| parse("when", w, &names))
        .transpose()?;
    let rule = match &def.ground {
        GroundDef::Raster { cells, height } | GroundDef::Heightfield { cells, height } => {
            if !(1..=256).contains(cells) {
                return Err(err(FamilyErrorKind::Cells { cells: *cells }));
            }
            let e = parse("height", height, &vars)?;
            if matches!(def.ground, GroundDef::Raster { .. }) {
                Rule::Raster(*cells, e)
            } else {
                Rule::Heightfield(*cells, e)
            }
        }
        GroundDef::Planar { pieces } => planar_rule(pieces, |what, text| parse(what, text, &vars))
            .map_err(|e| match e {
                PlanarError::Shape(kind) => err(kind),
                PlanarError::Expr(e) => e,
            })?,
    };
    let combinations = def
        .params
        .values()
        .try_fold(1usize, |n, v| n.checked_mul(v.len()))
        .filter(|&n| n <= MAX_COMBINATIONS)
        .ok_or_else(|| {
            err(FamilyErrorKind::TooManyCombinations {
                limit: MAX_COMBINATIONS,
            })
        })?;
    let variants = def.rotations.len() * if def.mirror { 2 } else { 1 };
    let (samples, rule_work) = rule.samples();
    let values = combinations
        .saturating_mul(variants)
        .saturating_mul(samples);
    let when_work = when.as_ref().map_or(0, |w| w.source().len() as u64);
    let work = (combinations as u64).saturating_mul(rule_work.saturating_add(when_work));
    Ok(Plan {
        file,
        def,
        names,
        when,
        rule,
        combinations,
        values,
        work,
        variants: combinations.saturating_mul(variants),
    })
}

/// Checks a family's name, weight, rotations and parameter lists.
fn check_header(def: &FamilyDef) -> std::result::Result<(), FamilyErrorKind> {
    if def.name.is_empty()
        || !def
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return Err(FamilyErrorKind::Name {
            name: def.name.clone(),
        });
    }
    if !(def.weight.is_finite() && def.weight >= 0.0) {
        return Err(FamilyErrorKind::Weight { weight: def.weight });
    }
    for (k, r) in def.rotations.iter().enumerate() {
        if Rotation::from_degrees(*r).is_none() {
            return Err(FamilyErrorKind::Rotation { degrees: *r });
        }
        if def.rotations[..k].contains(r) {
            return Err(FamilyErrorKind::RepeatedRotation { degrees: *r });
        }
    }
    if def.rotations.is_empty() {
        return Err(FamilyErrorKind::NoRotations);
    }
    for (k, vals) in &def.params {
        if ["u", "v", "pi"].contains(&k.as_str()) {
            return Err(FamilyErrorKind::ReservedParameter { name: k.clone() });
        }
        if vals.is_empty() || vals.iter().any(|x| !x.is_finite()) {
            return Err(FamilyErrorKind::ParameterValues { name: k.clone() });
        }
    }
    Ok(())
}

/// Why a planar ground rule was refused: its geometry, or an expression (already an [`Error`]).
enum PlanarError {
    Shape(FamilyErrorKind),
    Expr(Error),
}

/// Checks the pieces of a planar rule (convex, inside the unit square, tiling it) and parses
/// their height expressions with `parse(what, text)`.
fn planar_rule(
    pieces: &[PieceDef],
    parse: impl Fn(&str, &str) -> Result<Expr>,
) -> std::result::Result<Rule, PlanarError> {
    if pieces.is_empty() || pieces.len() > MAX_PIECES {
        return Err(PlanarError::Shape(FamilyErrorKind::Pieces {
            count: pieces.len(),
            limit: MAX_PIECES,
        }));
    }
    let mut out = Vec::new();
    for (k, p) in pieces.iter().enumerate() {
        let fp: Vec<[f64; 2]> = p.footprint.iter().map(|&(a, b)| [a, b]).collect();
        check_footprint(&fp).map_err(|problem| {
            PlanarError::Shape(FamilyErrorKind::Footprint { piece: k, problem })
        })?;
        let e = parse(&format!("piece {k} height"), &p.height).map_err(PlanarError::Expr)?;
        out.push((fp, e));
    }
    let test = TileShape::Planar {
        pieces: out
            .iter()
            .map(|(fp, _)| Piece {
                footprint: fp.clone(),
                heights: vec![0.0; fp.len()],
            })
            .collect(),
    };
    check_partition(&test).map_err(PlanarError::Shape)?;
    Ok(Rule::Planar(out))
}

/// Checks the summed size of the planned expansions against [`MAX_LIBRARY_VALUES`] and
/// [`MAX_EXPRESSION_WORK`], naming the largest family.
fn check_budget(plans: &[Plan]) -> Result<()> {
    let values: usize = plans
        .iter()
        .map(|p| p.values)
        .fold(0, usize::saturating_add);
    let work: u64 = plans.iter().map(|p| p.work).fold(0, u64::saturating_add);
    let largest = |key: &dyn Fn(&Plan) -> u64| {
        plans
            .iter()
            .max_by_key(|p| key(p))
            .map(|p| {
                format!(
                    "{} (family `{}`, {} combinations)",
                    p.file, p.def.name, p.combinations
                )
            })
            .unwrap_or_default()
    };
    let variants: usize = plans
        .iter()
        .map(|p| p.variants)
        .fold(0, usize::saturating_add);
    if variants > MAX_LIBRARY_VARIANTS {
        return Err(Error::too_large(
            "tile families",
            format!(
                "{} files, largest {}",
                plans.len(),
                largest(&|p| p.variants as u64)
            ),
            format!("{variants} tile variants (combinations × rotations × mirrors)"),
            format!("{MAX_LIBRARY_VARIANTS} variants per library"),
        ));
    }
    if values > MAX_LIBRARY_VALUES {
        return Err(Error::too_large(
            "tile families",
            format!(
                "{} files, largest {}",
                plans.len(),
                largest(&|p| p.values as u64)
            ),
            format!(
                "{values} height values (combinations × rotations × mirrors × samples per tile)"
            ),
            format!("{MAX_LIBRARY_VALUES} values per library"),
        ));
    }
    if work > MAX_EXPRESSION_WORK {
        return Err(Error::too_large(
            "tile families",
            format!("{} files, largest {}", plans.len(), largest(&|p| p.work)),
            format!("{work} characters of expression evaluation (evaluations × expression length)"),
            format!("{MAX_EXPRESSION_WORK} per library"),
        ));
    }
    Ok(())
}

impl Plan<'_> {
    /// Every parameter combination that passes the `when` filter, values in name order.
    fn combinations(&self) -> Vec<Vec<f64>> {
        let mut combos: Vec<Vec<f64>> = Vec::with_capacity(self.combinations);
        combos.push(Vec::new());
        for vals in self.def.params.values() {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    vals.iter().map(move |&x| {
                        let mut c = c.clone();
                        c.push(x);
                        c
                    })
                })
                .collect();
        }
        combos.retain(|combo| self.when.as_ref().is_none_or(|w| w.eval(combo, 0) != 0.0));
        combos
    }

    /// The tile shape for one combination (in tile units, unrotated), named `base_name` (which
    /// also seeds `noise`).
    fn shape(&self, combo: &[f64], base_name: &str) -> TileShape {
        let seed = crate::rng::hash_str(base_name);
        let mut vals = vec![0.0, 0.0];
        vals.extend(combo);
        let mut eval_at = |u: f64, v: f64, e: &Expr| {
            vals[0] = u;
            vals[1] = v;
            e.eval(&vals, seed)
        };
        match &self.rule {
            Rule::Raster(n, e) => TileShape::Raster {
                n: *n,
                heights: (0..n * n)
                    .map(|k| {
                        let (i, j) = (k % n, k / n);
                        eval_at(
                            (i as f64 + 0.5) / *n as f64,
                            (j as f64 + 0.5) / *n as f64,
                            e,
                        )
                    })
                    .collect(),
            },
            Rule::Heightfield(n, e) => TileShape::Heightfield {
                flipped: false,
                n: *n,
                heights: (0..(n + 1) * (n + 1))
                    .map(|k| {
                        let (i, j) = (k % (n + 1), k / (n + 1));
                        eval_at(i as f64 / *n as f64, j as f64 / *n as f64, e)
                    })
                    .collect(),
            },
            Rule::Planar(pieces) => TileShape::Planar {
                pieces: pieces
                    .iter()
                    .map(|(fp, e)| Piece {
                        footprint: fp.clone(),
                        heights: fp.iter().map(|p| eval_at(p[0], p[1], e)).collect(),
                    })
                    .collect(),
            },
        }
    }

    /// Expands the family into (tile, fingerprint) pairs, before cross-family de-duplication.
    fn expand(&self) -> Result<Vec<(TileType, Vec<i64>)>> {
        let def = self.def;
        let mut out = Vec::new();
        for combo in self.combinations() {
            let label = tile_label(def, &self.names, &combo);
            let base_name = if label.is_empty() {
                def.name.clone()
            } else {
                format!("{}_{label}", def.name)
            };
            let shape = self.shape(&combo, &base_name);
            check_heights(&shape).map_err(|problem| {
                family_err(
                    self.file,
                    &def.name,
                    FamilyErrorKind::Heights {
                        tile: base_name.clone(),
                        problem,
                    },
                )
            })?;
            let params: Vec<(String, f64)> = self
                .names
                .iter()
                .map(|n| n.to_string())
                .zip(combo.iter().copied())
                .collect();
            out.extend(
                self.variants(&shape, &base_name)
                    .map(|(name, rotation, mirrored, s)| {
                        let fp = s.fingerprint();
                        let tile = TileType {
                            name,
                            family: 0,
                            params: params.clone(),
                            rotation,
                            mirrored,
                            weight: 0.0,
                            shape: s,
                        };
                        (tile, fp)
                    }),
            );
        }
        Ok(out)
    }

    /// The rotated and mirrored variants of `shape` as (name, rotation, mirrored, shape):
    /// mirrors after the plain rotations, each in the family's rotation order.
    fn variants<'s>(
        &'s self,
        shape: &'s TileShape,
        base_name: &'s str,
    ) -> impl Iterator<Item = (String, Rotation, bool, TileShape)> + 's {
        let def = self.def;
        let multi = def.rotations.len() > 1 || def.mirror;
        let mirrors: &[bool] = if def.mirror { &[false, true] } else { &[false] };
        mirrors.iter().flat_map(move |&mirror| {
            let base = if mirror {
                shape.mirrored()
            } else {
                shape.clone()
            };
            def.rotations.iter().map(move |&rot| {
                // checked in `check_header`
                let rotation = Rotation::from_degrees(rot).unwrap_or(Rotation::R0);
                let mut s = base.clone();
                for _ in 0..rotation.quarter_turns() {
                    s = s.rotated90();
                }
                let mut name = base_name.to_string();
                if multi {
                    name.push_str(&format!("_rot{rot}"));
                }
                if mirror {
                    name.push_str("_mirror");
                }
                (name, rotation, mirror, s)
            })
        })
    }
}

fn tile_label(def: &FamilyDef, names: &[&str], combo: &[f64]) -> String {
    match &def.label {
        Some(pattern) => {
            let mut s = pattern.clone();
            for (n, v) in names.iter().zip(combo) {
                s = s.replace(&format!("{{{n}}}"), &fmt_value(*v));
            }
            s
        }
        None => names
            .iter()
            .zip(combo)
            .map(|(n, v)| format!("{n}{}", fmt_value(*v)))
            .collect::<Vec<_>>()
            .join("_"),
    }
}

fn check_heights(shape: &TileShape) -> std::result::Result<(), HeightsProblem> {
    let (lo, hi) = shape.height_range();
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(HeightsProblem::NotFinite);
    }
    if lo < -0.45 || hi > 20.0 {
        return Err(HeightsProblem::OutOfRange { low: lo, high: hi });
    }
    if let TileShape::Planar { pieces } = shape {
        for (k, p) in pieces.iter().enumerate() {
            let [a, b, c] = p.plane();
            for (q, h) in p.footprint.iter().zip(&p.heights) {
                if (a * q[0] + b * q[1] + c - h).abs() > tolerance::PLANE_FIT {
                    return Err(HeightsProblem::NotPlanar { piece: k });
                }
            }
        }
    }
    Ok(())
}

fn check_footprint(fp: &[[f64; 2]]) -> std::result::Result<(), FootprintProblem> {
    if fp.len() < 3 || fp.len() > MAX_FOOTPRINT_VERTICES {
        return Err(FootprintProblem::VertexCount {
            count: fp.len(),
            limit: MAX_FOOTPRINT_VERTICES,
        });
    }
    if fp
        .iter()
        .any(|p| !(0.0..=1.0).contains(&p[0]) || !(0.0..=1.0).contains(&p[1]))
    {
        return Err(FootprintProblem::OutsideUnitSquare);
    }
    let n = fp.len();
    for i in 0..n {
        let (a, b, c) = (fp[i], fp[(i + 1) % n], fp[(i + 2) % n]);
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        if cross <= tolerance::CONVEX_TURN {
            return Err(FootprintProblem::NotConvex);
        }
    }
    Ok(())
}

fn check_partition(shape: &TileShape) -> std::result::Result<(), FamilyErrorKind> {
    let TileShape::Planar { pieces } = shape else {
        return Ok(());
    };
    let area: f64 = pieces.iter().map(Piece::area).sum();
    if (area - 1.0).abs() > tolerance::PARTITION_AREA {
        return Err(FamilyErrorKind::PartitionArea { area });
    }
    for j in 0..17 {
        for i in 0..17 {
            let p = [(i as f64 + 0.37) / 17.0, (j as f64 + 0.61) / 17.0];
            let hits = pieces
                .iter()
                .filter(|pc| pc.contains(p, -tolerance::ON_EDGE))
                .count();
            if hits > 1 {
                return Err(FamilyErrorKind::PiecesOverlap { x: p[0], y: p[1] });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lib(text: &str) -> Result<TileLibrary> {
        TileLibrary::from_sources(&[("test.ron".into(), text.into())])
    }

    #[test]
    fn value_formatting() {
        assert_eq!(fmt_value(0.15), "0.15");
        assert_eq!(fmt_value(0.2), "0.20");
        assert_eq!(fmt_value(3.0), "3");
        assert_eq!(fmt_value(0.125), "0.125");
    }

    #[test]
    fn expansion_rotations_and_duplicates() {
        let l = lib(
            r#"Family(name: "step", params: {"r": [0.1, 0.2]}, rotations: [0, 90, 180, 270],
            ground: Raster(cells: 2, height: "if(u > 0.5, r, 0)"))"#,
        )
        .unwrap();
        assert_eq!(l.len(), 8);
        assert!(l.index_of("step_r0.10_rot90").is_some());
        let l = lib(
            r#"Family(name: "flat", params: {"h": [0, 0.5]}, rotations: [0, 90, 180, 270],
            ground: Raster(cells: 1, height: "h"))"#,
        )
        .unwrap();
        assert_eq!(l.len(), 2, "rotations of a flat tile are duplicates");
        assert_eq!(l.families[0].duplicates, 6);
    }

    #[test]
    fn mirrors_are_kept_only_where_they_differ() {
        // a chiral "L" of raised cells: its mirror image is no rotation of it
        let chiral = r#"Family(name: "ell", rotations: [0, 90, 180, 270], mirror: true,
            ground: Raster(cells: 3, height: "0.1 * ((u < 0.34) || (v < 0.34 && u < 0.67))"))"#;
        let l = lib(chiral).unwrap();
        assert_eq!(l.len(), 8);
        assert!(l.index_of("ell_rot90_mirror").is_some());
        // a symmetric step: mirrors reproduce rotations and are dropped
        let sym = r#"Family(name: "step", rotations: [0, 90, 180, 270], mirror: true,
            ground: Raster(cells: 2, height: "0.1 * (u > 0.5)"))"#;
        let l = lib(sym).unwrap();
        assert_eq!(l.len(), 4);
        assert_eq!(l.families[0].duplicates, 4);
    }

    #[test]
    fn bad_families_name_the_problem() {
        let e = lib("Family(name: \"x\", ground: Raster(cells: 2, height: \"u +\"))").unwrap_err();
        assert!(
            e.to_string().contains("test.ron: family `x`: height `u +`"),
            "{e}"
        );
        let e = lib("Family(name: \"x\", colour: 3, ground: Raster(cells: 2, height: \"0\"))")
            .unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("test.ron:1:") && s.contains("colour"), "{s}");
        let e = lib("Family(name: \"x\",\n ground: Raster(cells: 2, height: \"0\")").unwrap_err();
        assert!(e.to_string().starts_with("test.ron:2:"), "{e}");
        let e =
            lib("Family(name: \"x\", rotations: [45], ground: Raster(cells: 2, height: \"0\"))")
                .unwrap_err();
        assert!(e.to_string().contains("rotation 45"), "{e}");
        let e = lib("Family(name: \"x\", ground: Raster(cells: 2, height: \"-3\"))").unwrap_err();
        assert!(e.to_string().contains("[-0.45, 20]"), "{e}");
        let e = lib(r#"Family(name: "x", ground: Planar(pieces: [
            Piece(footprint: [(0,0),(1,0),(1,1)], height: "0")]))"#)
        .unwrap_err();
        assert!(e.to_string().contains("area of 0.5"), "{e}");
        let e = lib(r#"Family(name: "x", params: {"h": [0]}, when: "h > 1",
            ground: Raster(cells: 1, height: "h"))"#)
        .unwrap_err();
        assert!(matches!(e, Error::EmptyTileSet(_)), "{e}");
    }

    /// Every family error has a kind a caller can match, and keeps the text it had as a
    /// `message: String`.
    #[test]
    fn family_errors_have_kinds_a_caller_can_match() {
        let kind_of = |e: Error| match e {
            Error::Family { file, kind, .. } => {
                assert_eq!(file, "test.ron");
                *kind
            }
            e => panic!("not a family error: {e}"),
        };
        let kind = |ground: &str, extra: &str| {
            kind_of(lib(&format!("Family(name: \"x\", {extra} ground: {ground})")).unwrap_err())
        };
        let flat = "Raster(cells: 1, height: \"0\")";
        let planar = |pieces: &str| format!("Planar(pieces: [{pieces}])");
        let piece = |fp: &str| format!("Piece(footprint: [{fp}], height: \"0\")");

        // the expression error is the kind's source, and its text is in the message
        let e = lib("Family(name: \"x\", ground: Raster(cells: 2, height: \"u +\"))").unwrap_err();
        let text = e.to_string();
        assert!(
            std::error::Error::source(&e).is_none(),
            "the kind's text is shown"
        );
        let k = kind_of(e);
        let FamilyErrorKind::Expression {
            what,
            text: expr,
            source,
        } = &k
        else {
            panic!("{k:?}")
        };
        assert_eq!((what.as_str(), expr.as_str()), ("height", "u +"));
        let cause = std::error::Error::source(&k).unwrap().to_string();
        assert_eq!(cause, source.to_string());
        assert_eq!(text, format!("test.ron: family `x`: height `u +`: {cause}"));
        let k = kind(flat, "when: \"q\",");
        assert!(
            matches!(&k, FamilyErrorKind::Expression { what, .. } if what == "when"),
            "{k}"
        );

        let cases: Vec<(FamilyErrorKind, &str)> = vec![
            (
                kind("Raster(cells: 0, height: \"0\")", ""),
                "cells = 0: expected 1 to 256",
            ),
            (
                kind(flat, "rotations: [45],"),
                "rotation 45 is not one of 0, 90, 180, 270",
            ),
            (
                kind(flat, "rotations: [0, 90, 0],"),
                "rotation 0 is listed twice; list each of 0, 90, 180, 270 at most once",
            ),
            (
                kind(flat, "rotations: [],"),
                "rotations is empty; use [0] for a single orientation",
            ),
            (
                kind(flat, "weight: -1,"),
                "weight -1 must be a finite number >= 0",
            ),
            (
                kind(flat, "params: {\"pi\": [1]},"),
                "parameter name `pi` is reserved (u, v, pi)",
            ),
            (
                kind(flat, "params: {\"h\": []},"),
                "parameter `h` needs a non-empty list of finite numbers",
            ),
            (
                kind(&planar(""), ""),
                "Planar has 0 pieces; expected 1 to 256",
            ),
            (
                kind(&planar(&piece("(0,0),(1,0)")), ""),
                "piece 0: a footprint has 2 vertices; expected 3 to 64",
            ),
            (
                kind(&planar(&piece("(0,0),(2,0),(0,1)")), ""),
                "piece 0: footprint vertices must lie in the unit square [0,1]²",
            ),
            (
                kind(&planar(&piece("(0,0),(0,1),(1,1),(1,0)")), ""),
                "piece 0: the footprint must be convex and counter-clockwise, with no \
                 repeated or collinear vertices",
            ),
            (
                kind(&planar(&piece("(0,0),(1,0),(1,1)")), ""),
                "the piece footprints cover an area of 0.500000; they must tile the unit \
                 square (area 1) without overlap",
            ),
            (
                kind(
                    &planar(&format!(
                        "{}, {}",
                        piece("(0,0),(0.6,0),(0.6,1),(0,1)"),
                        piece("(0.2,0),(1,0),(1,0.5),(0.2,0.5)")
                    )),
                    "",
                ),
                "pieces overlap at",
            ),
            (
                kind("Raster(cells: 2, height: \"-3\")", ""),
                "tile `x`: heights range over [-3.000, -3.000] m; ground heights must lie in \
                 [-0.45, 20] m",
            ),
        ];
        for (k, text) in &cases {
            assert!(k.to_string().starts_with(text), "{k} vs {text}");
        }
        let kinds: Vec<_> = cases.into_iter().map(|(k, _)| k).collect();
        assert!(matches!(kinds[0], FamilyErrorKind::Cells { cells: 0 }));
        assert!(matches!(
            kinds[1],
            FamilyErrorKind::Rotation { degrees: 45 }
        ));
        assert!(matches!(
            kinds[2],
            FamilyErrorKind::RepeatedRotation { degrees: 0 }
        ));
        assert!(matches!(kinds[3], FamilyErrorKind::NoRotations));
        assert!(matches!(kinds[4], FamilyErrorKind::Weight { weight } if weight == -1.0));
        assert!(matches!(&kinds[5], FamilyErrorKind::ReservedParameter { name } if name == "pi"));
        assert!(matches!(&kinds[6], FamilyErrorKind::ParameterValues { name } if name == "h"));
        assert!(matches!(kinds[7], FamilyErrorKind::Pieces { count: 0, .. }));
        let footprint = |k: &FamilyErrorKind| match k {
            FamilyErrorKind::Footprint { piece: 0, problem } => *problem,
            k => panic!("{k:?}"),
        };
        assert!(matches!(
            footprint(&kinds[8]),
            FootprintProblem::VertexCount { count: 2, .. }
        ));
        assert_eq!(footprint(&kinds[9]), FootprintProblem::OutsideUnitSquare);
        assert_eq!(footprint(&kinds[10]), FootprintProblem::NotConvex);
        assert!(matches!(kinds[11], FamilyErrorKind::PartitionArea { area } if area == 0.5));
        assert!(
            matches!(kinds[12], FamilyErrorKind::PiecesOverlap { x, .. } if (0.2..0.6).contains(&x))
        );
        assert!(matches!(
            &kinds[13],
            FamilyErrorKind::Heights { tile, problem: HeightsProblem::OutOfRange { .. } } if tile == "x"
        ));

        // the name, duplicates across files and tiles, too many combinations
        let k = kind_of(lib(&format!("Family(name: \"a b\", ground: {flat})")).unwrap_err());
        assert!(
            matches!(&k, FamilyErrorKind::Name { name } if name == "a b"),
            "{k}"
        );
        let text = format!("Family(name: \"x\", ground: {flat})");
        let e =
            TileLibrary::from_sources(&[("a.ron".into(), text.clone()), ("b.ron".into(), text)])
                .unwrap_err();
        assert_eq!(
            e.to_string(),
            "b.ron: family `x`: the family name is also used by a.ron; names must be unique"
        );
        assert!(matches!(
            &e,
            Error::Family { kind, .. } if matches!(kind.as_ref(),
                FamilyErrorKind::DuplicateName { other_file } if other_file == "a.ron")
        ));
        let e = lib(
            "Family(name: \"x\", params: {\"h\": [0, 0.1]}, label: \"same\", ground: \
             Raster(cells: 1, height: \"h\"))",
        )
        .unwrap_err();
        assert!(
            matches!(
                &e,
                Error::Family { kind, .. } if matches!(kind.as_ref(),
                    FamilyErrorKind::DuplicateTile { tile } if tile == "x_same")
            ),
            "{e}"
        );
        let many: Vec<String> = (0..400).map(|k| k.to_string()).collect();
        let many = many.join(", ");
        let k = kind(
            flat,
            &format!("params: {{\"a\": [{many}], \"b\": [{many}]}},"),
        );
        assert_eq!(
            k,
            FamilyErrorKind::TooManyCombinations {
                limit: MAX_COMBINATIONS
            }
        );
        assert_eq!(
            k.to_string(),
            "the parameter lists make more than 100000 combinations"
        );
    }
}
