//! Photon paths: forward tracing of a parallel beam, for the flux balance.

use bvh_tracing::spawn_origin;
use glam::Vec3;
use rand::Rng;
use rand_pcg::Pcg64Mcg;

use crate::lobe::sample_phong;
use crate::reference::Reference;
use crate::walk::Walk;

impl Reference<'_> {
    /// One photon of unit flux from the parallel beam towards `l`: `[reflected,
    /// transmitted, lost]`.
    pub(crate) fn photon_path(&self, rng: &mut Pcg64Mcg, l: Vec3) -> [Vec3; 3] {
        let mut o = self.start(rng, l);
        let mut d = -l;
        let mut w = Vec3::ONE;
        let mut events = 0u32;
        let lost = |w: Vec3| [Vec3::ZERO, Vec3::ZERO, w];
        let mut medium: Option<usize> = None;
        loop {
            if let Some(ty) = medium.take() {
                match self.walk_medium(rng, (o, d), ty, w, &mut events, |_, _, _, _| {}) {
                    Walk::End { lost: true } => return lost(w),
                    Walk::End { lost: false } => return [Vec3::ZERO; 3],
                    Walk::Exit { hit, dir, beta, .. } => {
                        w = beta;
                        d = dir;
                        o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                    }
                }
                continue;
            }
            let Some(hit) = self.trace(o, d) else {
                return if d.z > 0.0 {
                    [w, Vec3::ZERO, Vec3::ZERO]
                } else {
                    [Vec3::ZERO, w, Vec3::ZERO]
                };
            };
            if !hit.front {
                medium = Some(self.surface(&hit).1);
                continue;
            }
            let (n, ty) = self.surface(&hit);
            let opt = &self.optics[ty];
            let wi = -d;
            let pr = opt.p_reflect(n.dot(wi));
            if rng.random::<f32>() < pr {
                let Some((wo, f)) = sample_phong(&opt.phong, n, wi, rng) else {
                    return [Vec3::ZERO; 3];
                };
                if wo.dot(hit.n_geom) <= 0.0 {
                    return lost(w * (f / pr));
                }
                w *= f / pr;
                events += 1;
                if !self.survive(rng, &mut w, events) {
                    return [Vec3::ZERO; 3];
                }
                d = wo;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            w *= (1.0 - opt.rho(n.dot(wi))) / (1.0 - pr);
            o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
            medium = Some(ty);
        }
    }
}
