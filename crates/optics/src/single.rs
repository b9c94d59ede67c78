//! Light scattered once inside a yarn, exactly on the cell's tubes (ALGORITHM.md section 16):
//! a line integral along the view ray into the yarn of the light that reaches each of its
//! points straight from the light. What the bake's `exact_first_order` stores per surface
//! cell and the renderer evaluates per shading point (`first_order_at_render`).

use bvh_tracing::{PeriodicHit, PeriodicTracer, spawn_origin};
use glam::Vec3;

/// The view ray's path inside the yarn it enters at a surface point.
#[derive(Clone, Copy, Debug)]
pub struct Chord {
    origin: Vec3,
    into: Vec3,
    length: f32,
    tau: f32,
    /// The share of the view ray's light that scatters inside: `1 - exp(-tau length)`.
    pub inside: f32,
}

impl Chord {
    /// The ray towards `-view` from the surface point `p` (the flat triangle's normal
    /// `n_geom`, lifted `lift` inwards) to where it leaves the tiling's surfaces, in a medium
    /// of extinction `tau`. `None` where the triangle faces away from `view`, or the medium
    /// is empty.
    pub fn into_yarn(
        tracer: &PeriodicTracer,
        p: Vec3,
        n_geom: Vec3,
        view: Vec3,
        tau: f32,
        lift: f32,
    ) -> Option<Chord> {
        if tau <= 0.0 || view.dot(n_geom) <= 0.0 {
            return None;
        }
        let into = -view;
        let origin = p - n_geom * lift;
        let length = tracer
            .trace(origin, into, 0.0)
            .map_or(f32::INFINITY, |h| h.t);
        (length > 0.0).then(|| Chord {
            origin,
            into,
            length,
            tau,
            inside: 1.0 - (-tau * length).exp(),
        })
    }

    /// The point at the depth where `xi` (in `[0, 1)`) falls in the chord's extinction:
    /// depths drawn so are distributed as the view ray's scattering, so the once-scattered
    /// radiance is `inside` times the mean of what reaches them.
    pub fn point(&self, xi: f32) -> Vec3 {
        let depth = -(1.0 - xi * self.inside).ln() / self.tau;
        self.origin + self.into * depth.min(self.length)
    }
}

/// The light that reaches `x` inside a yarn of extinction `tau` straight from the direction
/// `light`, per unit irradiance facing it: `exp(-tau s)` over the path `s` to the yarn's
/// surface, `1 - rho(exit)` where the light enters there (`rho` given that surface's hit
/// and the light) and the yarn shadow of the rest of the cloth beyond it, traced.
pub fn reaching(
    tracer: &PeriodicTracer,
    x: Vec3,
    light: Vec3,
    tau: f32,
    taus: &[f32],
    rho: impl FnOnce(&PeriodicHit) -> f32,
) -> f32 {
    let Some(hit) = tracer.trace(x, light, 0.0) else {
        return 0.0;
    };
    let inner = (-tau * hit.t).exp();
    if inner < 1e-6 {
        return 0.0;
    }
    // Traced, not read from the masks' cell centres: half of a crest's neighbours face away
    // from a grazing light and shadow themselves (interpolated, at 82.5 degrees it let out
    // 0.56-0.69 of F's first-order flux).
    let o = spawn_origin(hit.p, hit.p_error, hit.n_geom, light);
    let g = (-tracer.optical_depth(o, light, f32::INFINITY, taus)).exp();
    if g <= 0.0 {
        return 0.0;
    }
    inner * (1.0 - rho(&hit)) * g
}
