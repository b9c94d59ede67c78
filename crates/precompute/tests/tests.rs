//! Integration tests of the bake.

mod scatter;
