//! Integration tests of this crate.

mod support;

mod clearance;
mod errors;
mod frames;
mod neighbourhoods;
mod obj;
mod periodic;
mod random;
mod topology;
mod two_flat;
mod uv;
mod weave_files;
mod weaves;
