//! Integration tests of this crate.

mod draft;
