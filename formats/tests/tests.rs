//! Integration tests of this crate.

mod ctab;
mod hostile;
mod weave;
mod wif;
