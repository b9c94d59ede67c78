//! Integration tests of this crate.

mod weave;
mod wif;
mod ctab;
