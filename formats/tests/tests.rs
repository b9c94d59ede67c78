//! Integration tests of this crate.

mod ctab;
mod hostile;
mod scene;
mod weave;
mod wif;
