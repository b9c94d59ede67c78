//! The bake: the paper's whole precomputation.
//!
//! The internal scattering function F by photon tracing in a straight cylinder, shadow
//! masks, direct light L1, in-yarn scattering L2 and between-yarn bounces L3, written as a
//! quantised `.ctab` table.

mod grid;
mod phase;
mod scatter;

pub use grid::{DirGrid, dir_to_polar, polar_to_dir};
pub use phase::Phase;
pub use scatter::{Medium, ScatterSettings, ScatterTable};
