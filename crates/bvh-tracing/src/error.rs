//! Why a cell mesh is rejected.

use thiserror::Error;

/// One variant per way a [`crate::CellMesh`] can be unusable for tracing.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TraceError {
    /// The cell period must be finite and positive in both axes.
    #[error("cell mesh: period must be finite and > 0, got ({w}, {h})")]
    BadPeriod {
        /// Width W.
        w: f32,
        /// Height H.
        h: f32,
    },
    /// A per-triangle array has the wrong length.
    #[error("cell mesh: {field} has {len} entries, expected one per triangle ({triangles})")]
    LengthMismatch {
        /// Which array.
        field: &'static str,
        /// Its length.
        len: usize,
        /// Number of triangles.
        triangles: usize,
    },
    /// A triangle names a yarn that does not exist.
    #[error("cell mesh: triangle {tri} belongs to yarn {yarn}, expected < {yarns}")]
    BadYarn {
        /// Triangle index.
        tri: usize,
        /// The yarn it names.
        yarn: u32,
        /// Number of yarns.
        yarns: usize,
    },
    /// A vertex is NaN or infinite.
    #[error("cell mesh: triangle {tri} has a non-finite vertex")]
    NonFiniteVertex {
        /// Triangle index.
        tri: usize,
    },
    /// `max_cells` must be at least 1.
    #[error("tracer: max_cells must be >= 1, got {0}")]
    BadMaxCells(u32),
    /// The CPU cannot run the packet test asked for.
    #[error("tracer: this CPU cannot run the {0} packet test")]
    UnsupportedPacketTest(String),
}
