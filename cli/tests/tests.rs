//! Integration tests of this crate.

mod draft;
mod inspect;
