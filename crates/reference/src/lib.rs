//! A brute-force path tracer of the model the tables approximate (ALGORITHM.md section 7),
//! with no tables: the explicit yarn tubes in the infinite tiling, homogeneous media inside,
//! the Phong layer on the surface, all orders of scattering and all bounces between yarns.
//! It measures how far the baked model (ALGORITHM.md sections 15 and 22) is from the model it
//! stands for.
//!
//! The boundary does not refract. Light entering a yarn from outside is weighted by
//! `1 - rho_s` of its incidence direction about the shading normal; light leaving a yarn
//! leaves freely. This holds for every crossing, also those of sun rays through other yarns
//! (the baked yarn shadow `G = exp(-tau L)` leaves out those entry weights: one of the
//! approximations measured).
//!
//! It depends on the optics (`cloth-optics`) and the geometry, never on the renderer: the
//! renderer's `--reference` builds a [`Reference`] per cloth from its table
//! ([`ReferenceOptics::of_table`]) and asks it at every cloth hit
//! ([`Reference::radiance_at`]).

mod camera;
mod estimate;
mod lobe;
mod photon;
mod reference;
mod walk;
mod yarn;

pub use camera::ReferenceLight;
pub use estimate::{MAX_REFERENCE_PATHS, ReferenceBalance, ReferenceEstimate};
pub use reference::Reference;
pub use yarn::ReferenceOptics;
