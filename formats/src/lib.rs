//! Every file that `clothbake` and `clothrender` read or write.
//!
//! This crate knows bytes, schemas and validation, not optics: the `weave.toml` and
//! `scene.toml` schemas, weavers' WIF drafts, and the `.ctab` table file. Each format has
//! its specification under `formats/docs/`.

mod weave;
mod wif;

pub use weave::{
    BakeConfig, Layers, ResolvedWeave, Segment, WeaveError, WeaveSpec, YarnType, srgb_to_linear,
};
pub use wif::{Draft, WifError};
