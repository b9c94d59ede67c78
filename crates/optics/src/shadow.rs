//! The yarn shadow `G = exp(-sum tau L)` (ALGORITHM.md section 10): the transmittance from a
//! surface point towards a light through the periodic cloth.

use bvh_tracing::PeriodicTracer;
use glam::Vec3;

/// `G` along the ray from the surface point `p` (shading normal `n`) towards `l` through the
/// periodic cloth. The origin is lifted off the surface by a small fraction of the yarn's
/// radius so the yarn the point lies on does not shadow itself.
pub fn yarn_shadow(
    tracer: &PeriodicTracer,
    p: Vec3,
    n: Vec3,
    l: Vec3,
    lift: f32,
    taus: &[f32],
) -> f32 {
    let origin = p + n * lift;
    (-tracer.optical_depth(origin, l, f32::INFINITY, taus)).exp()
}
