//! The `.ctab` table file: the baked light transport of one weave cell, its geometry and
//! optics, low-rank and quantised. `formats/docs/ctab.md` specifies the bytes.
//!
//! The bake fills a [`CtabContents`] and calls [`write_atomic`]; the renderer opens the file
//! with [`MappedCtab::open`], which validates it once, and then reads its sections through
//! zero-copy views ([`Ctab::stored`], [`Ctab::basis`], [`Ctab::brdf_values`]) without further
//! checks (the lookups themselves are the renderer's; [`Ctab::block_index`] and
//! [`row_fraction`] are the addressing they share with the bake).

mod contents;
mod error;
mod grid;
mod layout;
mod packed;
mod pieces;
mod quantize;
mod reader;
mod writer;

pub use contents::{
    BakeSettings, CellInfo, CtabContents, Figures, LowRankTable, Meta, PieceGrid, SurfaceGrid,
    TableFigures, YarnDirection, YarnOptics, YarnRecord,
};
pub use error::CtabError;
pub use grid::{DirGrid, wrap_lerp};
pub use layout::{ElemType, MAX_RANK, SectionId, SectionKind, Transport, TransportPart};
pub use packed::{MIXED_WIDTHS, PackedLayout, width_max_code};
pub use pieces::{row_fraction, v_at_row};
pub use quantize::{
    Codes, Encoding, MIXED_RMS_BUDGET, QuantizedArray, ValueError, bit_widths, column_scales,
    dequantize, quantize, quantize_mixed, quantize_with, value_error,
};
pub use reader::{CodeSlice, Ctab, MappedCtab, SectionInfo, Stored, YarnTypeView, YarnView};
#[cfg(feature = "fuzzing")]
pub use writer::reseal_checksums;
pub use writer::{to_bytes, write_atomic};
