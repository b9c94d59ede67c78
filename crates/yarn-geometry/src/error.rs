//! Every way a cell description or a stored tube is rejected.

use thiserror::Error;

use crate::YarnDir;

/// Why a [`ResolvedWeave`](crate::ResolvedWeave) built by hand or a stored [`Tube`](crate::Tube) was rejected.
///
/// One variant per way input is rejected; each message carries the offending numbers.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// The interlacing matrix has no rows or its first row has no columns.
    #[error("interlacing matrix is empty: {rows} rows x {cols} columns, expected at least 1 x 1")]
    EmptyMatrix {
        /// Number of rows (picks) given.
        rows: usize,
        /// Length of the first row (ends).
        cols: usize,
    },
    /// A row of the interlacing matrix differs in length from the first row.
    #[error("interlacing matrix row {row} has {len} entries, expected {expected} like row 0")]
    RaggedRow {
        /// Index of the offending row (pick).
        row: usize,
        /// Its length.
        len: usize,
        /// Length of row 0.
        expected: usize,
    },
    /// An entry of the interlacing matrix is neither 0 nor 1.
    #[error("interlacing matrix entry [{row}][{col}] is {value}, expected 0 or 1")]
    MatrixValue {
        /// Row (pick).
        row: usize,
        /// Column (end).
        col: usize,
        /// The value found.
        value: u8,
    },
    /// A size (spacing, radius, segment length, ...) is not a finite number > 0.
    #[error("{what} must be a finite number > 0, got {value}")]
    NonPositive {
        /// Which quantity.
        what: String,
        /// The value found.
        value: f32,
    },
    /// The crimp factor is below 1, so crossing tubes would interpenetrate.
    #[error("crimp must be a finite number >= 1, got {0}")]
    CrimpBelowOne(f32),
    /// The crimp balance (the warp's share of the crossing height) is outside `[0, 1]`.
    #[error("crimp balance must be in [0, 1], got {0}")]
    CrimpBalance(f32),
    /// A yarn type's polygon has fewer than 3 or more than [`MAX_SIDES`](crate::MAX_SIDES) sides.
    #[error("yarn type {yarn_type}: sides must be in 3..={max}, got {sides}")]
    Sides {
        /// Index of the yarn type.
        yarn_type: usize,
        /// The number of sides found.
        sides: u32,
        /// The largest accepted number.
        max: u32,
    },
    /// Segments per crossing is 0.
    #[error("yarn type {yarn_type}: segments per crossing must be >= 1, got 0")]
    ZeroSegmentsPerCrossing {
        /// Index of the yarn type.
        yarn_type: usize,
    },
    /// A yarn's centre line would need more segments than [`MAX_SEGMENTS`](crate::MAX_SEGMENTS).
    #[error("{dir} {index}: {count} segments per period exceed the limit of {max}")]
    TooManySegments {
        /// Warp or weft.
        dir: YarnDir,
        /// End or pick index.
        index: usize,
        /// Segments the yarn type asked for.
        count: u64,
        /// The limit.
        max: u32,
    },
    /// A yarn is thicker than the distance to its neighbour: `2 R > spacing`.
    #[error("{dir} {index}: yarn diameter {diameter} exceeds the thread spacing {spacing}")]
    TooThick {
        /// Warp or weft.
        dir: YarnDir,
        /// End or pick index.
        index: usize,
        /// `2 R` of its yarn type.
        diameter: f32,
        /// The spacing between neighbouring threads of this direction.
        spacing: f32,
    },
    /// Consecutive crossings differ in height by at least their distance: the centre line
    /// would turn vertical (lower the crimp or the radii, or widen the spacing).
    #[error(
        "{dir} {index}: height change {rise} after crossing {crossing} is not below the \
         crossing distance {pitch}"
    )]
    TooSteep {
        /// Warp or weft.
        dir: YarnDir,
        /// End or pick index.
        index: usize,
        /// The crossing the change starts at.
        crossing: usize,
        /// The height change.
        rise: f32,
        /// Distance between crossings.
        pitch: f32,
    },
    /// The number of per-thread yarn types differs from the number of threads.
    #[error("expected one yarn type per {dir} ({expected}), got {got}")]
    YarnCount {
        /// Warp or weft.
        dir: YarnDir,
        /// Threads in the matrix.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A thread names a yarn type that does not exist.
    #[error("{dir} {index}: yarn type {yarn_type} does not exist ({count} types defined)")]
    UnknownYarnType {
        /// Warp or weft.
        dir: YarnDir,
        /// End or pick index.
        index: usize,
        /// The type index given.
        yarn_type: usize,
        /// Number of yarn types.
        count: usize,
    },
    /// A stored tube has fewer than one ring of segments.
    #[error("tube must have at least 1 segment, got {0}")]
    NoRings(u32),
    /// A stored tube's array has the wrong length for its ring and side counts.
    #[error("tube {what} has {got} entries, expected {expected}")]
    ArrayLength {
        /// Which array.
        what: &'static str,
        /// Length implied by `n_rings` and `n_sides`.
        expected: u64,
        /// Length found.
        got: usize,
    },
}
