//! Integration tests of the bake.

mod bake;
mod estimate;
mod keyed;
mod scatter;
mod shard;
