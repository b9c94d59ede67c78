//! A path's walk through the medium of a yarn: free flights, scattering by the phase
//! function, until it leaves the yarn or ends.

use bvh_tracing::{PeriodicHit, spawn_origin};
use glam::Vec3;
use rand::Rng;

use crate::reference::Reference;

/// Where a path goes after walking through a yarn's medium.
pub(crate) enum Walk {
    /// It left the yarn at this hit, going on in `dir` with the given weight.
    Exit {
        hit: PeriodicHit,
        dir: Vec3,
        beta: Vec3,
        yarn_type: usize,
    },
    /// Absorbed, rouletted, or lost inside.
    End { lost: bool },
}

impl Reference<'_> {
    /// Walks through the medium of a yarn of type `ty` from `o` (just inside) along `d`
    /// (`ray = (o, d)`);
    /// `scatter(x, d, beta, ty)` is called at each scattering vertex with the weight after
    /// the albedo, before the new direction is drawn.
    pub(crate) fn walk_medium(
        &self,
        rng: &mut impl Rng,
        (mut o, mut d): (Vec3, Vec3),
        mut ty: usize,
        mut beta: Vec3,
        events: &mut u32,
        mut scatter: impl FnMut(Vec3, Vec3, Vec3, usize),
    ) -> Walk {
        loop {
            let Some(hit) = self.trace(o, d) else {
                return Walk::End { lost: true };
            };
            let tau = self.tau(ty);
            let u: f32 = rng.random();
            let s = if tau > 0.0 {
                -(1.0 - u).ln() / tau
            } else {
                f32::INFINITY
            };
            if s < hit.t {
                let x = o + d * s;
                beta *= Vec3::from(self.optics[ty].albedo);
                scatter(x, d, beta, ty);
                d = self.optics[ty].phase.sample(d, rng.random(), rng.random());
                o = x;
                *events += 1;
                if !self.survive(rng, &mut beta, *events) {
                    return Walk::End { lost: false };
                }
                continue;
            }
            if hit.front {
                // Overlapping tubes: the path goes on in the other yarn's medium.
                ty = self.surface(&hit).1;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            return Walk::Exit {
                hit,
                dir: d,
                beta,
                yarn_type: ty,
            };
        }
    }
}
