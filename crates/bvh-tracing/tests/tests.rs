//! Integration tests of this crate.

mod common;
mod inside;
mod periodic;
