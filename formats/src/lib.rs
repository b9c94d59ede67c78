//! Every file that `clothbake` and `clothrender` read or write.
//!
//! This crate knows bytes, schemas and validation, not optics: the `weave.toml` and
//! `scene.toml` schemas, weavers' WIF drafts, and the `.ctab` table file. Each format has
//! its specification under `formats/docs/`.

mod ctab;
mod input;
mod output;
mod quote;
mod scene;
mod weave;
mod wif;

pub use ctab::{
    BakeSettings, CellInfo, CodeSlice, Codes, Ctab, CtabContents, CtabError, DirGrid, ElemType,
    Encoding, Figures, LowRankTable, MAX_RANK, MIXED_RMS_BUDGET, MIXED_WIDTHS, MappedCtab, Meta,
    PackedLayout, QuantizedArray, SectionId, SectionInfo, SectionKind, Stored, SurfaceGrid, Table,
    TableFigures, TablePart, ValueError, Yarn, YarnDirection, YarnOptics, YarnTypeView, YarnView,
    bit_widths, column_scales, dequantize, quantize, quantize_mixed, quantize_with,
    reseal_checksums, to_bytes, value_error, width_max_code, wrap_lerp, write_atomic,
};
pub use input::{
    MAX_MESH_BYTES, MAX_TOML_BYTES, MAX_WIF_BYTES, can_reserve, memory_budget, open_input,
    read_input, read_input_text,
};
pub use output::{OutputError, Staged, check_outputs, commit_all, write_file};
pub use quote::{MESSAGE_MAX, PATH_MAX, QUOTE_MAX, quote, quote_message, quote_n, quote_path};
pub use scene::{
    CameraSpec, MaterialSpec, MeshSpec, OutputSpec, Projection, RenderSpec, SceneError, SceneSpec,
    ShapeSpec, SkyLight, SkySpec, SunPosition, SunSpec, TableSource, TimeOfDay, TransformSpec,
    UpAxis, ViewTransform,
};
pub use weave::{
    BakeConfig, FNV_OFFSET, Layers, ResolvedWeave, Segment, WeaveError, WeaveSpec, YarnType,
    fnv1a64, srgb_to_linear,
};
pub use wif::{Draft, WifError};
