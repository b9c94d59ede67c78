//! Integration tests of this crate.

mod support;

mod clearance;
mod errors;
mod frames;
mod neighbourhoods;
mod obj;
mod param;
mod periodic;
mod random;
mod topology;
mod two_flat;
mod weaves;
