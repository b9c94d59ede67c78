//! What light does at and in a yarn, shared by the bake, the renderer and the reference
//! path tracer: each physical law once.
//!
//! The yarn surface's Phong layer, its directional albedo and direct light L1
//! (ALGORITHM.md sections 7 and 9); the medium inside a yarn and its phase function
//! (section 8); the yarn shadow (section 10); light scattered once inside a yarn (section
//! 16); stratified sampling of a cell; and what the direction grids of a table need beyond
//! their bins: projected solid angles, sampling inside a bin, and how light is interpolated
//! between and beyond the light grid's centres.

mod cell;
mod grid;
mod medium;
mod phase;
mod shadow;
mod single;
mod surface;

pub use cell::cell_samples;
pub use grid::{
    beyond_last_centre, dir_to_polar, directions, interp_light, projected_solid_angle,
    sample_in_bin,
};
pub use medium::Medium;
pub use phase::Phase;
pub use shadow::yarn_shadow;
pub use single::{Chord, reaching};
pub use surface::{Phong, direct, direct_shadowed, rho_at};
