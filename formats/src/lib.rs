//! Every file that `clothbake` and `clothrender` read or write.
//!
//! This crate knows bytes, schemas and validation, not optics: the `weave.toml` and
//! `scene.toml` schemas, weavers' WIF drafts, and the `.ctab` table file. Each format has
//! its specification under `formats/docs/`. Each lives in its own module
//! (`cloth_formats::ctab::...`); the crate root names only what opens each file and its error.

pub mod ctab;
pub mod input;
pub mod output;
pub mod part;
pub mod quote;
pub mod scene;
pub mod weave;
pub mod wif;

pub use ctab::{Ctab, CtabContents, CtabError, MappedCtab};
pub use scene::{SceneError, SceneSpec};
pub use weave::{WeaveError, WeaveSpec};
pub use wif::{Draft, WifError};
