//! Integration tests of this crate.

mod ctab;
mod weave;
mod wif;
