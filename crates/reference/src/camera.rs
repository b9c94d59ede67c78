//! Camera paths: the radiance the micro-geometry sends towards a viewer, by next-event
//! estimation to the sun and escapes to the sky, split by layer.

use bvh_tracing::spawn_origin;
use glam::{Vec2, Vec3};
use rand::Rng;
use rand_pcg::Pcg64Mcg;

use crate::lobe::sample_phong;
use crate::reference::Reference;
use crate::walk::Walk;

/// The light that [`Reference::radiance_at`] sees, in the cell frame.
#[derive(Clone, Copy, Default)]
pub struct ReferenceLight<'s> {
    /// The sun: direction towards it (unit) and its irradiance on a plane facing it, times
    /// whatever blocks it at the scene's scale (the cell's own yarns are traced here).
    pub sun: Option<(Vec3, Vec3)>,
    /// The sky's radiance arriving from a direction (unit, towards the sky); `None`: black.
    pub sky: Option<&'s (dyn Fn(Vec3) -> Vec3 + Sync)>,
}

impl Reference<'_> {
    /// The radiance one camera path brings back from the cell point it starts at, seen
    /// towards `v` under the sun towards `l`.
    pub(crate) fn camera_path(&self, rng: &mut Pcg64Mcg, l: Vec3, v: Vec3) -> Vec3 {
        let [a, b, c] = self.camera_layers(rng, l, v);
        a + b + c
    }

    /// [`Reference::camera_path`] by layer.
    pub(crate) fn camera_layers(&self, rng: &mut Pcg64Mcg, l: Vec3, v: Vec3) -> [Vec3; 3] {
        let o = self.start(rng, v);
        let light = ReferenceLight {
            sun: Some((l, Vec3::ONE)),
            sky: None,
        };
        self.camera_path_from(rng, o, v, &light).unwrap_or_default()
    }

    /// The radiance leaving the micro-geometry at cell point `point` (the plane z = 0 of the
    /// cell frame, any point: it is taken modulo the period) towards `wo` (unit, cell frame,
    /// z > 0), by one camera path: next-event estimation to the sun at every surface hit
    /// and scattering vertex, the sky where the path escapes to the front. This is what
    /// the renderer's `Cloth::shade` looks up in the tables, path traced instead. `None` when the view ray
    /// passes through a gap between yarns (the caller goes on behind the cloth); light that
    /// leaves through the back is not followed (as in the baked model, light from behind
    /// the cloth adds nothing). Split as `[L1, L2, L3]`: light reflected by the first
    /// surface the ray meets (sun and sky); light that entered that yarn there and scattered
    /// in it before leaving it; everything that met a second surface.
    pub fn radiance_at(
        &self,
        point: Vec2,
        wo: Vec3,
        light: &ReferenceLight,
        rng: &mut impl Rng,
    ) -> Option<[Vec3; 3]> {
        let v = wo.normalize();
        if v.z <= 0.0 {
            return None;
        }
        let p = self.cell.period;
        let start = point.extend(0.0) + v * (self.z_top / v.z);
        let o = Vec3::new(start.x.rem_euclid(p.x), start.y.rem_euclid(p.y), start.z);
        self.camera_path_from(rng, o, v, light)
    }

    /// The camera path from `o` (above the slab) along `-v`: `None` through a gap, else the
    /// radiance by layer (see [`Reference::radiance_at`]).
    pub(crate) fn camera_path_from(
        &self,
        rng: &mut impl Rng,
        o: Vec3,
        v: Vec3,
        light: &ReferenceLight,
    ) -> Option<[Vec3; 3]> {
        let mut o = o;
        let mut d = -v;
        let mut beta = Vec3::ONE;
        let mut out = [Vec3::ZERO; 3];
        let mut events = 0u32;
        // Surfaces entered from outside so far, and the layer of the light that arrives at
        // the path's current vertex (what an escape to the sky or a scattering adds to).
        let mut hits = 0u32;
        let mut layer = 0usize;
        let sun = light
            .sun
            .filter(|(l, e)| l.z > 0.0 && e.max_element() > 0.0);
        // The medium the path is in at `o`, `None` outside the yarns.
        let mut medium: Option<usize> = None;
        loop {
            if let Some(ty) = medium.take() {
                let walk = self.walk_medium(rng, (o, d), ty, beta, &mut events, |x, dir, b, t| {
                    if let Some((l, e)) = sun {
                        let phase = self.optics[t].phase.eval(l.dot(dir));
                        let g = self.sun_transmittance(x, l, None);
                        out[layer] += b * e * (phase * g);
                    }
                });
                match walk {
                    Walk::End { .. } => return Some(out),
                    Walk::Exit {
                        hit,
                        dir,
                        beta: b,
                        yarn_type,
                    } => {
                        // The light the path carries entered here from outside, along -dir.
                        let (nb, _) = self.surface(&hit);
                        beta = b * (1.0 - self.optics[yarn_type].rho(nb.dot(dir)));
                        d = dir;
                        o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                    }
                }
                continue;
            }
            let Some(hit) = self.trace(o, d) else {
                if hits == 0 {
                    return None;
                }
                if d.z > 0.0
                    && let Some(sky) = light.sky
                {
                    out[layer] += beta * sky(d);
                }
                return Some(out);
            };
            if !hit.front {
                // Leaving a yarn that the point lies in (tubes that overlap where the path
                // left the other one): walk through its medium up to here.
                medium = Some(self.surface(&hit).1);
                continue;
            }
            hits += 1;
            let at = if hits == 1 { 0 } else { 2 };
            let (n, ty) = self.surface(&hit);
            let opt = &self.optics[ty];
            let wo = -d;
            if opt.reflects()
                && let Some((l, e)) = sun
            {
                let cl = n.dot(l);
                let f = opt.phong.eval(n, l, wo);
                if cl > 0.0 && f > 0.0 {
                    let lift = 1e-4 * self.cell.yarns[hit.yarn as usize].radius;
                    let g =
                        self.sun_transmittance(hit.p + n * lift, l, Some((hit.yarn, 4.0 * lift)));
                    out[at] += beta * e * (f * cl * g);
                }
            }
            let pr = opt.p_reflect(n.dot(wo));
            if rng.random::<f32>() < pr {
                let Some((wi, w)) = sample_phong(&opt.phong, n, wo, rng) else {
                    return Some(out);
                };
                if wi.dot(hit.n_geom) <= 0.0 {
                    return Some(out);
                }
                beta *= w / pr;
                events += 1;
                if !self.survive(rng, &mut beta, events) {
                    return Some(out);
                }
                layer = at;
                d = wi;
                o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
                continue;
            }
            // Into the yarn: what reaches the camera from inside leaves freely.
            beta /= 1.0 - pr;
            layer = if hits == 1 { 1 } else { 2 };
            o = spawn_origin(hit.p, hit.p_error, hit.n_geom, d);
            medium = Some(ty);
        }
    }
}
