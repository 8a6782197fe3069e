//! The kinds of [`Error::Family`](crate::Error::Family): what is wrong with a tile family
//! (its header, its ground rule, an expression, the tiles it expands to), for a caller to
//! match on. Each kind's text is the message the error has always shown; it says what would
//! be accepted.

use crate::expr::ExprError;

/// What is wrong with a tile family. The text of [`Error::Family`](crate::Error::Family) is
/// `FILE: family `NAME`: ` followed by this kind's text (which already holds the text of
/// its source, if any, so the error itself has no source).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FamilyErrorKind {
    /// The family's name is empty or has characters other than ASCII letters, digits, `_`.
    #[error("name `{name}` must be non-empty and use only ASCII letters, digits and `_`")]
    Name {
        /// The name given.
        name: String,
    },
    /// Another family file uses the same name.
    #[error("the family name is also used by {other_file}; names must be unique")]
    DuplicateName {
        /// The file that used the name first.
        other_file: String,
    },
    /// The weight is negative, NaN or infinite.
    #[error("weight {weight} must be a finite number >= 0")]
    Weight {
        /// The weight given.
        weight: f64,
    },
    /// A rotation is not a multiple of 90 degrees in 0..=270.
    #[error("rotation {degrees} is not one of 0, 90, 180, 270")]
    Rotation {
        /// The rotation given, in degrees.
        degrees: u32,
    },
    /// A rotation is listed more than once.
    #[error("rotation {degrees} is listed twice; list each of 0, 90, 180, 270 at most once")]
    RepeatedRotation {
        /// The repeated rotation, in degrees.
        degrees: u32,
    },
    /// The rotation list is empty.
    #[error("rotations is empty; use [0] for a single orientation")]
    NoRotations,
    /// A parameter uses one of the names expressions reserve.
    #[error("parameter name `{name}` is reserved (u, v, pi)")]
    ReservedParameter {
        /// The parameter's name.
        name: String,
    },
    /// A parameter's value list is empty or holds a NaN or infinity.
    #[error("parameter `{name}` needs a non-empty list of finite numbers")]
    ParameterValues {
        /// The parameter's name.
        name: String,
    },
    /// The parameter lists make more combinations than
    /// [`MAX_COMBINATIONS`](crate::tiles::MAX_COMBINATIONS).
    #[error("the parameter lists make more than {limit} combinations")]
    TooManyCombinations {
        /// The limit.
        limit: usize,
    },
    /// An expression (the `when` filter, a height) does not parse.
    #[error("{what} `{text}`: {source}")]
    Expression {
        /// Which expression: `when`, `height`, `piece K height`.
        what: String,
        /// The expression as written.
        text: String,
        /// The parse error.
        #[source]
        source: ExprError,
    },
    /// A raster or heightfield ground has a cell count outside 1 to 256.
    #[error("cells = {cells}: expected 1 to 256")]
    Cells {
        /// The count given.
        cells: usize,
    },
    /// A planar ground has no pieces or more than [`MAX_PIECES`](crate::tiles::MAX_PIECES).
    #[error("Planar has {count} pieces; expected 1 to {limit}")]
    Pieces {
        /// The number of pieces given.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// A planar piece's footprint is not a valid polygon.
    #[error("piece {piece}: {problem}")]
    Footprint {
        /// The piece (0-based).
        piece: usize,
        /// What is wrong with its footprint.
        problem: FootprintProblem,
    },
    /// The planar pieces' footprints do not add up to the unit square.
    #[error(
        "the piece footprints cover an area of {area:.6}; they must tile the unit square \
         (area 1) without overlap"
    )]
    PartitionArea {
        /// The footprints' summed area.
        area: f64,
    },
    /// Two planar pieces overlap.
    #[error("pieces overlap at ({x:.3}, {y:.3}); footprints must tile the unit square")]
    PiecesOverlap {
        /// x of a point (tile units) inside both.
        x: f64,
        /// y of that point.
        y: f64,
    },
    /// A tile the family expands to has heights that are not valid.
    #[error("tile `{tile}`: {problem}")]
    Heights {
        /// The tile's name (before rotations and mirrors).
        tile: String,
        /// What is wrong with its heights.
        problem: HeightsProblem,
    },
    /// Two different tiles of the library got the same name.
    #[error(
        "two different tiles are both named `{tile}`; add the distinguishing parameters to \
         `label`"
    )]
    DuplicateTile {
        /// The name.
        tile: String,
    },
}

/// What is wrong with a planar piece's footprint ([`FamilyErrorKind::Footprint`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FootprintProblem {
    /// Fewer than 3 or more than
    /// [`MAX_FOOTPRINT_VERTICES`](crate::tiles::MAX_FOOTPRINT_VERTICES) vertices.
    #[error("a footprint has {count} vertices; expected 3 to {limit}")]
    VertexCount {
        /// The number of vertices given.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// A vertex lies outside the unit square.
    #[error("footprint vertices must lie in the unit square [0,1]²")]
    OutsideUnitSquare,
    /// The polygon is not strictly convex and counter-clockwise.
    #[error(
        "the footprint must be convex and counter-clockwise, with no repeated or collinear \
         vertices"
    )]
    NotConvex,
}

/// What is wrong with an expanded tile's heights ([`FamilyErrorKind::Heights`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HeightsProblem {
    /// The height expression gives NaN or infinity somewhere.
    #[error("the height expression gives NaN or infinity somewhere")]
    NotFinite,
    /// The heights leave [-0.45, 20] m.
    #[error(
        "heights range over [{low:.3}, {high:.3}] m; ground heights must lie in [-0.45, 20] m"
    )]
    OutOfRange {
        /// The lowest height.
        low: f64,
        /// The highest height.
        high: f64,
    },
    /// A planar piece's vertex heights do not lie on one plane.
    #[error("piece {piece}: the heights at its vertices do not lie on one plane")]
    NotPlanar {
        /// The piece (0-based).
        piece: usize,
    },
}
