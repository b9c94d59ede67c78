//! The shading of one view ray through the cell's micro-geometry: the yarn it meets, its
//! L1 with the yarn shadow, and L2 and L3 from the tables at the hit.

use std::f32::consts::PI;

use cloth_formats::ctab::Transport;
use cloth_optics::{Chord, Medium, direct, reaching, rho_at, yarn_shadow};
use glam::Vec3;
use yarn_geometry::Frame;

use super::sky::SkyWeights;
use super::weights::{SMALL_RANK, WEIGHTS, weight_buffers};
use super::{Cloth, ClothHit, ClothRadiance, MAX_RANK, SurfacePlace, view_in};
use crate::light::Sun;
use crate::lookup::TableLookup;
use crate::mesh::cosine_about;

/// Strata per side of the cosine-weighted directions over which [`Cloth::shade`] integrates
/// the sky's direct light (its sampled form takes one direction).
const SKY_STRATA: usize = 8;

/// Depths along the view ray at which [`Cloth::shade`] integrates L2's first order.
const FIRST_ORDER_DEPTHS: usize = 8;

/// The sun in the cloth frame `f` and its irradiance at the shading point, if it is up, in
/// front of the cloth and not hidden by the scene (`visible` is asked only then).
pub(crate) fn sun_in_frame(
    sun: Option<&Sun>,
    f: &Frame,
    visible: impl FnOnce() -> f32,
) -> Option<(Vec3, Vec3)> {
    sun_direction_in(sun, f).and_then(|seen| sun_lit(seen, visible))
}

/// The sun and its direction in the cloth frame `f`, if it is up and in front of the cloth.
fn sun_direction_in<'a>(sun: Option<&'a Sun>, f: &Frame) -> Option<(&'a Sun, Vec3)> {
    let sun = sun.filter(|s| s.is_up())?;
    let l = f.to_local(sun.dir);
    (l.z > 0.0).then_some((sun, l))
}

/// [`sun_in_frame`] from the sun's direction in the frame.
fn sun_lit((sun, l): (&Sun, Vec3), visible: impl FnOnce() -> f32) -> Option<(Vec3, Vec3)> {
    let vis = visible();
    (vis > 0.0).then(|| (l, sun.irradiance * vis))
}

impl Cloth {
    /// Traces the view ray towards `wo` (world, towards the viewer) through the micro-geometry
    /// at `place` and shades the yarn point it meets: the sun's L1 with the yarn shadow and
    /// the scene visibility `sun_visible` (asked only when needed), the sky's L1 with the
    /// yarn shadow over `SKY_STRATA`^2 cosine-weighted directions, L2 and L3 from the
    /// tables for the sun and the sky (`sky` from [`Cloth::sky_weights`]). Light from behind
    /// the cloth adds nothing (the table's light grid is the front hemisphere); sky light is
    /// not shadowed by the scene (nor is it in the tables' frame weights, or the reference).
    pub fn shade(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
    ) -> ClothHit {
        self.shade_with(place, wo, sun, sun_visible, sky, None)
    }

    /// [`Cloth::shade`] with the tables read at one of the view direction's four grid
    /// corners, picked by `xi[0]` (uniform in `[0, 1)`) with probability equal to its weight
    /// ([`TableLookup::eval_sampled`]), the sky's L1 from one cosine-weighted direction
    /// (`xi[1..3]`), and the sun's yarn shadow traced, where the sun's L1 is small beside
    /// the point's L2 + L3, only when `xi[3]` falls below the probability
    /// `shadow_probability` gives: the same mean over `xi` at a quarter of the table reads
    /// and at most two shadow rays, for the renderer's many samples per pixel. Where the
    /// table leaves L2's first order to the renderer, `xi[4]` picks its depth and `xi[5..7]`
    /// its sky direction ([`Cloth::first_order_at_render`]; otherwise they are not read).
    pub fn shade_sampled(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: [f32; 7],
    ) -> ClothHit {
        self.shade_with(place, wo, sun, sun_visible, sky, Some(xi))
    }

    fn shade_with(
        &self,
        place: &SurfacePlace,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: Option<[f32; 7]>,
    ) -> ClothHit {
        let f = &place.frame;
        let w = view_in(f, wo);
        let Some(hit) = self.trace_view(place, w) else {
            return ClothHit::Gap;
        };
        if !hit.front {
            return ClothHit::Yarn(ClothRadiance::default());
        }
        let yarn = hit.yarn as usize;
        let y = &self.cell.yarns[yarn];
        let sp = y.tube.surface_point(hit.tri as usize, hit.bary);
        let (view_theta, view_phi) = sp.frame.polar(w);
        let t = self.table();
        // The blocks are located now, and their loads (their memo slots, on flat cloth)
        // start while the view's frame and the sun are worked out.
        let (u, v) = (sp.uv.x, sp.uv.y);
        let l2 = match xi {
            Some([xi, ..]) => t.locate_sampled(Transport::L2, yarn, u, v, view_theta, view_phi, xi),
            None => t.locate_at(Transport::L2, yarn, u, v, view_theta, view_phi),
        };
        let located = [l2, l2.in_table(Transport::L3)];
        if place.flat {
            WEIGHTS.with_borrow(|cache| cache.relit.prefetch(&located));
        } else {
            located.iter().for_each(|at| t.prefetch(at));
        }
        let mut out = ClothRadiance::default();
        // The sun's direction keys the block memo even where the scene hides it.
        let sun_dir = sun_direction_in(sun, f);
        let sun = sun_dir.and_then(|seen| sun_lit(seen, sun_visible));
        // The sun's irradiance on the L2 and the L3 table.
        let sun_in = sun.map(|(l, e)| (l, [e * self.l2_gain(l, w), e]));
        // Radiance is not negative; the interpolated node values (histopolated, low rank,
        // quantised) may dip below 0 beside a bright cell.
        if place.flat && (sun.is_some() || sky.is_some()) {
            let e = sun_in.map_or([Vec3::ZERO; 2], |(_, e)| e);
            [out.l2, out.l3] = self
                .relit(&located, sun_dir.map(|(_, l)| l), e, f, sky)
                .map(|v| v.max(Vec3::ZERO));
        } else {
            let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
            let mut small = [[0f32; 3]; 2 * SMALL_RANK];
            let mut large = Vec::new();
            let mut weights = weight_buffers(&ranks, &mut small, &mut large);
            if self.light_weights(sun_in, f, sky, &ranks, &mut weights) {
                [out.l2, out.l3] = [0, 1].map(|slot| {
                    Vec3::from(t.eval_at(&located[slot], weights[slot])).max(Vec3::ZERO)
                });
            }
        }
        let ty = y.yarn_type.min(self.phong.len().saturating_sub(1));
        if let Some((medium, _)) = self.first_order.as_ref().and_then(|m| m.get(ty)) {
            out.l2 += self.first_order_at(&hit, medium, w, f, sun, sky, xi);
        }
        if let Some(phong) = self.phong.get(ty) {
            let n = sp.frame.z;
            let shadow =
                |l: Vec3| yarn_shadow(&self.tracer, hit.p, n, l, 1e-4 * y.radius, &self.taus);
            // `v` (light towards `l` before the yarn shadow) times the shadow; with a roulette
            // number `r`, traced with the probability `shadow_probability` gives and weighted
            // by its inverse (Russian roulette).
            let shadowed = |v: Vec3, l: Vec3, r: Option<f32>| {
                if v == Vec3::ZERO {
                    return Vec3::ZERO;
                }
                let p = r.map_or(1.0, |_| shadow_probability(v, out.l2 + out.l3));
                if r.is_none_or(|r| r < p) {
                    v * (shadow(l) / p)
                } else {
                    Vec3::ZERO
                }
            };
            if let Some((l, e)) = sun {
                out.l1 = shadowed(e * direct(phong, n, l, w, 1.0), l, xi.map(|x| x[3]));
            }
            if let Some(sky) = sky {
                // Cosine-weighted about the yarn normal: the estimate is L pi f G. The
                // direction and its value without the yarn shadow G.
                let unshadowed = |u: [f32; 2]| {
                    let l = cosine_about(n, u);
                    if l.z <= 0.0 {
                        return None;
                    }
                    let brdf = phong.eval(n, l, w);
                    let radiance = sky.sky.radiance(f.to_world(l));
                    (brdf != 0.0 && radiance != Vec3::ZERO).then(|| (l, radiance * (PI * brdf)))
                };
                out.l1 += match xi {
                    // Only a share of the samples, the sky's share of the light, pays for
                    // this shadow ray (the estimate is unbiased, its noise small beside the
                    // sun's), and of those the sun's roulette number picks as for the sun.
                    Some([_, a, b, r, ..]) if a < sky.direct_share => {
                        unshadowed([a / sky.direct_share, b]).map_or(Vec3::ZERO, |(l, v)| {
                            shadowed(v / sky.direct_share, l, Some(r))
                        })
                    }
                    Some(_) => Vec3::ZERO,
                    None => {
                        stratified(SKY_STRATA)
                            .filter_map(unshadowed)
                            .map(|(l, v)| shadowed(v, l, None))
                            .sum::<Vec3>()
                            / (SKY_STRATA * SKY_STRATA) as f32
                    }
                };
            }
        }
        ClothHit::Yarn(out)
    }

    /// L2's first order at the yarn point `hit` seen from `w` (cloth frame), which the table
    /// leaves to the renderer: for the sun (towards `l`, irradiance `e`) and the sky,
    /// integrated along the view ray into the yarn (ALGORITHM.md section 16). With `xi`, at
    /// one depth (`xi[4]`) and the sky from one cosine-weighted direction (`xi[5..7]`) on the
    /// sky's share of the samples; without, at `FIRST_ORDER_DEPTHS` depths and the sky over
    /// `SKY_STRATA`^2 directions.
    #[allow(clippy::too_many_arguments)]
    fn first_order_at(
        &self,
        hit: &bvh_tracing::PeriodicHit,
        medium: &Medium,
        w: Vec3,
        f: &Frame,
        sun: Option<(Vec3, Vec3)>,
        sky: Option<&SkyWeights>,
        xi: Option<[f32; 7]>,
    ) -> Vec3 {
        let lift = 1e-4 * self.cell.yarns[hit.yarn as usize].radius;
        let Some(chord) = Chord::into_yarn(&self.tracer, hit.p, hit.n_geom, w, medium.tau, lift)
        else {
            return Vec3::ZERO;
        };
        // Per unit irradiance facing `l`, at the depth `xi` of the chord's extinction.
        let once = |l: Vec3, xi: f32| {
            let reached = reaching(
                &self.tracer,
                chord.point(xi),
                l,
                medium.tau,
                &self.taus,
                |h| self.rho_entering(h, l),
            );
            Vec3::from(medium.albedo) * (chord.inside * medium.phase.eval(-l.dot(w)) * reached)
        };
        let mut out = Vec3::ZERO;
        if let Some((l, e)) = sun {
            out += e * match xi {
                Some(x) => once(l, x[4]),
                None => {
                    (0..FIRST_ORDER_DEPTHS)
                        .map(|i| once(l, (i as f32 + 0.5) / FIRST_ORDER_DEPTHS as f32))
                        .sum::<Vec3>()
                        / FIRST_ORDER_DEPTHS as f32
                }
            };
        }
        if let Some(sky) = sky {
            // Cosine-weighted about the cloth's normal: the estimate is L pi / cos times the
            // value per unit irradiance facing the direction.
            let from = |u: [f32; 2], depth: f32| {
                let l = cosine_about(Vec3::Z, u);
                let radiance = sky.sky.radiance(f.to_world(l));
                if l.z <= 1e-4 || radiance == Vec3::ZERO {
                    return Vec3::ZERO;
                }
                radiance * (PI / l.z) * once(l, depth)
            };
            out += match xi {
                // As the sky's L1: only the sky's share of the samples pays for the rays.
                Some(x) if x[5] < sky.direct_share => {
                    from([x[5] / sky.direct_share, x[6]], x[4]) / sky.direct_share
                }
                Some(_) => Vec3::ZERO,
                None => {
                    let n = (SKY_STRATA * SKY_STRATA) as f32;
                    stratified(SKY_STRATA)
                        .enumerate()
                        .map(|(i, u)| from(u, ((i as f32 + 0.5) / n * 7.0).fract()))
                        .sum::<Vec3>()
                        / n
                }
            };
        }
        out
    }

    /// The surface layer's reflectance for light from `l` entering a yarn at `hit`.
    fn rho_entering(&self, hit: &bvh_tracing::PeriodicHit, l: Vec3) -> f32 {
        let y = &self.cell.yarns[hit.yarn as usize];
        let Some((_, rho)) = self.first_order.as_ref().and_then(|m| m.get(y.yarn_type)) else {
            return 0.0;
        };
        let n = y.tube.surface_point(hit.tri as usize, hit.bary).frame.z;
        rho_at(rho, n.dot(l).max(0.0))
    }

    /// Whether the table leaves L2's first order to the renderer: [`Cloth::shade_sampled`]
    /// then reads `xi[4..7]`.
    pub fn first_order_at_render(&self) -> bool {
        self.first_order.is_some()
    }

    /// The view ray towards `w` (cloth frame, from [`view_in`]) through the micro-geometry
    /// at `place`: the yarn it meets first, or `None` through a gap.
    fn trace_view(&self, place: &SurfacePlace, w: Vec3) -> Option<bvh_tracing::PeriodicHit> {
        let period = self.cell.period;
        let start = place.cell_point.extend(0.0) + w * (self.z_top / w.z);
        let origin = Vec3::new(
            start.x.rem_euclid(period.x),
            start.y.rem_euclid(period.y),
            start.z,
        );
        self.tracer.trace(origin, -w, 0.0)
    }

    /// Whether the view ray towards `wo` (world) passes through a gap at `place`: what
    /// [`Cloth::shade`] returns [`ClothHit::Gap`] for, without the shading.
    pub fn is_gap(&self, place: &SurfacePlace, wo: Vec3) -> bool {
        self.trace_view(place, view_in(&place.frame, wo)).is_none()
    }
}

/// The sun's L1 below this share of a point's L2 + L3 traces its yarn shadow only sometimes
/// ([`shadow_probability`]).
const SHADOW_ROULETTE: f32 = 0.05;

/// The probability with which a sample traces the sun's yarn shadow at a point whose
/// unshadowed L1 is `l1` and whose L2 + L3 is `rest`: 1 where L1 is at least
/// [`SHADOW_ROULETTE`] of `rest` (or `rest` is 0), else in proportion to L1. A traced shadow
/// is weighted by the inverse, so the mean is unchanged; the weighted value is at most
/// `SHADOW_ROULETTE * rest`, so it adds at most that share of the point's own value as
/// noise, while most points, lit from the side away from the Phong lobe, skip the ray.
fn shadow_probability(l1: Vec3, rest: Vec3) -> f32 {
    let (l1, rest) = (l1.element_sum(), rest.element_sum());
    if rest > 0.0 {
        (l1 / (SHADOW_ROULETTE * rest)).min(1.0)
    } else {
        1.0
    }
}

/// Midpoints of an `m x m` grid over `[0, 1)^2`.
fn stratified(m: usize) -> impl Iterator<Item = [f32; 2]> {
    (0..m * m).map(move |i| {
        let (a, b) = (i / m, i % m);
        [(a as f32 + 0.5) / m as f32, (b as f32 + 0.5) / m as f32]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sun's shadow is always traced where its L1 matters (at least SHADOW_ROULETTE of
    /// L2 + L3, or nothing else lights the point), else with a probability that keeps the
    /// weighted L1 at exactly SHADOW_ROULETTE of L2 + L3: bounded, never a firefly.
    #[test]
    fn the_shadow_roulette_keeps_what_matters_and_bounds_the_rest() {
        let rest = Vec3::new(0.2, 0.3, 0.1);
        assert_eq!(shadow_probability(rest, rest), 1.0);
        assert_eq!(shadow_probability(rest * SHADOW_ROULETTE, rest), 1.0);
        assert_eq!(shadow_probability(Vec3::splat(1e-6), Vec3::ZERO), 1.0);
        for k in 1..100 {
            let l1 = rest * (SHADOW_ROULETTE * k as f32 / 100.0);
            let p = shadow_probability(l1, rest);
            assert!((p - k as f32 / 100.0).abs() < 1e-5, "{k}: {p}");
            let weighted = (l1 / p).element_sum();
            assert!((weighted - SHADOW_ROULETTE * rest.element_sum()).abs() < 1e-6);
        }
    }
}
