//! Integration tests of this crate.

mod ctab;
mod scene;
mod weave;
mod wif;
