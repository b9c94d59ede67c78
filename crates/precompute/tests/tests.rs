//! Integration tests of the bake.

mod bake;
mod scatter;
