//! The bake: the paper's whole precomputation.
//!
//! The internal scattering function F by photon tracing in a straight cylinder, shadow
//! masks, direct light L1, in-yarn scattering L2 and between-yarn bounces L3, written as a
//! quantised `.ctab` table.
