//! Integration tests of the reference path tracer on its own (the baked model measured
//! against it is the renderer's test).

mod support;

/// The white furnace, and camera paths against photon paths.
mod balance;
/// Reciprocity, determinism for a seed, layers adding up.
mod estimators;
