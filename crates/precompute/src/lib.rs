//! The bake: the paper's whole precomputation.
//!
//! The internal scattering function F by photon tracing in a straight cylinder, shadow
//! masks, direct light L1, in-yarn scattering L2 and between-yarn bounces L3, written as a
//! quantised `.ctab` table. See docs/ALGORITHM.md for the model.

// Colour loops index several parallel [f32; 3] arrays at once; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

mod atan;
mod bake;
mod brdf;
mod colour;
mod halves;
mod mask;
#[cfg(any(test, feature = "internals"))]
#[doc(hidden)]
pub mod pieces;
mod scatter;
pub mod settings;
mod single;
mod surface;
mod transport;

pub use bake::shard;
pub use bake::{
    BYTES_PER_TRIANGLE, BakeError, BakeOptions, Estimate, L3_GFLOP, MAX_PHOTON_PATHS, Progress,
    Silent, bake, check, estimate, geometry,
};
pub use colour::{
    ColourSolve, SOLVE_GRID, SOLVE_TOLERANCE, linear_to_srgb, normal_reflectance, solve_colours,
    solve_weave,
};
pub use scatter::{ScatterSettings, ScatterTable};
pub use settings::{BakeConfig, generator};
