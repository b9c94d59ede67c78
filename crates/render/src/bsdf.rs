//! The cloth as a BSDF of another renderer's surface (the Mitsuba 3 plugin's shading):
//! what `Cloth::shade` gives for a sun of unit irradiance, asked at a surface point's UV
//! for a pair of directions in the host's local shading frame, in batches.
//!
//! Conventions (those of Mitsuba and pbrt): directions are unit vectors in the local frame
//! of the shading point, `x` along `dP/du`, `z` the shading normal; `wi` points towards the
//! viewer (the previous path vertex), `wo` towards the light. The value returned is the
//! BSDF times the cosine of `wo` to the normal, which is exactly the cloth's radiance towards
//! `wi` per unit irradiance from `wo` on a surface facing it (what `clothbake brdf` prints).
//!
//! A view ray that passes between the yarns is a *gap*: the cloth there is a null surface
//! (the ray goes on unchanged, the host sees what lies behind). Near (the yarn-level model,
//! as `clothrender` shades a pixel that covers less than half a cell) the gap is 0 or 1 at
//! each point; at a distance (the cell-averaged model) it is the cell's gap fraction for the
//! view direction and the value is the cell mean with gaps counting 0, so that value plus
//! what the gaps let through is the mean of the near model over the cell.

use std::f32::consts::PI;

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use yarn_geometry::Frame;

use crate::cloth::{Cloth, ClothHit};
use crate::light::Sun;

/// What the cloth does at one surface point for one pair of directions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BsdfValue {
    /// BSDF times `|cos theta_o|`: linear RGB radiance towards `wi` per unit irradiance from
    /// `wo` (0 for light from behind the side `wi` sees: light through the yarns is not
    /// modelled).
    pub value: Vec3,
    /// The share of the view ray towards `wi` that passes through gaps between the yarns
    /// (the weight of the null component).
    pub gap: f32,
}

/// A direction drawn from the cloth BSDF ([`Cloth::bsdf_sample`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BsdfSample {
    /// The sampled direction (local frame); `-wi` for the null component.
    pub wo: Vec3,
    /// Value over density: the path throughput's factor (1 for the null component).
    pub weight: Vec3,
    /// The density of `wo` (solid angle) times the probability of the smooth component; for
    /// the null component, its probability (a discrete choice).
    pub pdf: f32,
    /// Whether the null component (the ray goes on through a gap) was drawn.
    pub null: bool,
}

/// One lane of a batch: where and how the cloth is asked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfQuery {
    /// The surface point's texture coordinates (the cloth point is `uv * tiles`, turned by
    /// the rotation, as [`Cloth::place`] has it).
    pub uv: Vec2,
    /// Towards the viewer, local frame (need not be unit length).
    pub wi: Vec3,
    /// Towards the light, local frame, or for sampling two uniform numbers in `x` and `y`.
    pub wo: Vec3,
    /// How much of the cell-averaged model is blended in: 0 the yarn-level model, 1 the
    /// cell average (see [`crate::average_weight`] for the renderer's choice by footprint).
    pub average: f32,
}

impl Cloth {
    /// [`BsdfValue`] at `uv` for a viewer towards `wi` and light towards `wo` (local frame,
    /// `z` the normal), with `average` of the cell-averaged model blended in. Seen from
    /// behind (`wi.z < 0`) the cloth shows the front's weave mirrored, as in the renderer.
    pub fn bsdf_eval(&self, uv: Vec2, wi: Vec3, wo: Vec3, average: f32) -> BsdfValue {
        let Some((uv, wi, wo)) = front_side(uv, wi, wo) else {
            return BsdfValue::default();
        };
        let average = clamp_average(average);
        let sun = (wo.z > 0.0).then_some(Sun {
            dir: wo,
            irradiance: Vec3::ONE,
        });
        let mut out = BsdfValue::default();
        if average < 1.0 {
            let place = self.place(uv, Frame::IDENTITY, 1.0, wi);
            let near = match self.shade(&place, wi, sun.as_ref(), || 1.0, None) {
                ClothHit::Gap => BsdfValue {
                    value: Vec3::ZERO,
                    gap: 1.0,
                },
                ClothHit::Yarn(r) => BsdfValue {
                    value: r.l1 + r.l2 + r.l3,
                    gap: 0.0,
                },
            };
            out.value += near.value * (1.0 - average);
            out.gap += near.gap * (1.0 - average);
        }
        if average > 0.0 {
            let frame = self.frame_towards(Frame::IDENTITY, wi);
            // No sky: `xi` is not used.
            let (r, gap) = self.shade_average(&frame, wi, sun.as_ref(), || 1.0, None, [0.5; 2]);
            out.value += (r.l1 + r.l2 + r.l3) * average;
            out.gap += gap * average;
        }
        out
    }

    /// The density with which [`Cloth::bsdf_sample`] draws the smooth direction `wo` given
    /// `wi` and the gap share `gap` of [`Cloth::bsdf_eval`]: cosine-weighted on the side
    /// `wi` sees, times the smooth component's probability `1 - gap`.
    pub fn bsdf_pdf(wi: Vec3, wo: Vec3, gap: f32) -> f32 {
        let wo = wo.normalize_or_zero();
        if wi.z * wo.z <= 0.0 {
            return 0.0;
        }
        (1.0 - gap).max(0.0) * wo.z.abs() / PI
    }

    /// Draws a direction for a viewer towards `wi` from two uniform numbers `u` in
    /// `[0, 1)`: the null component (on through the gap, `-wi`) with probability `gap`,
    /// else a cosine-weighted direction on the viewer's side (the first number, rescaled,
    /// picks the component). `None` where nothing can be drawn (`wi` in the surface plane,
    /// or a smooth direction the cloth sends nothing along).
    pub fn bsdf_sample(&self, uv: Vec2, wi: Vec3, u: [f32; 2], average: f32) -> Option<BsdfSample> {
        let wi_unit = wi.normalize_or_zero();
        if wi_unit.z == 0.0 || !wi_unit.is_finite() {
            return None;
        }
        // The gap share first: it decides the component, and the smooth direction's value
        // comes from the same evaluation path as `bsdf_eval`.
        let probe = self.bsdf_gap(uv, wi_unit, average);
        let (u0, u1) = (u[0].clamp(0.0, 1.0), u[1].clamp(0.0, 1.0));
        if u0 < probe {
            return Some(BsdfSample {
                wo: -wi_unit,
                weight: Vec3::ONE,
                pdf: probe,
                null: true,
            });
        }
        let u0 = ((u0 - probe) / (1.0 - probe)).clamp(0.0, 1.0);
        let (r, phi) = (u0.sqrt(), 2.0 * PI * u1);
        let z = (1.0 - u0).max(0.0).sqrt() * wi_unit.z.signum();
        let wo = Vec3::new(r * phi.cos(), r * phi.sin(), z).normalize();
        let v = self.bsdf_eval(uv, wi_unit, wo, average);
        let pdf = Cloth::bsdf_pdf(wi_unit, wo, v.gap);
        (pdf > 0.0 && v.value != Vec3::ZERO).then(|| BsdfSample {
            wo,
            weight: v.value / pdf,
            pdf,
            null: false,
        })
    }

    /// The gap share of [`Cloth::bsdf_eval`] alone: a trace of the view ray near, the cell's
    /// gap fraction at a distance, no table lookups.
    pub fn bsdf_gap(&self, uv: Vec2, wi: Vec3, average: f32) -> f32 {
        let Some((uv, wi, _)) = front_side(uv, wi, Vec3::Z) else {
            return 0.0;
        };
        let average = clamp_average(average);
        let mut gap = 0.0;
        if average < 1.0 && self.is_gap(&self.place(uv, Frame::IDENTITY, 1.0, wi), wi) {
            gap += 1.0 - average;
        }
        if average > 0.0 {
            gap += average * self.gap_fraction(&self.frame_towards(Frame::IDENTITY, wi), wi);
        }
        gap
    }

    /// The cell's gap fraction for a viewer (or a shadow ray) towards `wi` (local frame):
    /// what light crossing the cloth at a distance sees of it, as the renderer's shadow
    /// rays do (`transmittance`), whatever the point.
    pub fn bsdf_gap_fraction(&self, wi: Vec3) -> f32 {
        let Some((_, wi, _)) = front_side(Vec2::ZERO, wi, Vec3::Z) else {
            return 0.0;
        };
        self.gap_fraction(&self.frame_towards(Frame::IDENTITY, wi), wi)
    }

    /// [`Cloth::bsdf_eval`] of every query, in parallel (the same values as one at a time,
    /// whatever the thread count).
    pub fn bsdf_eval_batch(&self, queries: &[BsdfQuery]) -> Vec<BsdfValue> {
        queries
            .par_iter()
            .with_min_len(64)
            .map(|q| self.bsdf_eval(q.uv, q.wi, q.wo, q.average))
            .collect()
    }

    /// [`Cloth::bsdf_sample`] of every query, its uniform numbers in `wo.x` and `wo.y`;
    /// `None` lanes draw nothing.
    pub fn bsdf_sample_batch(&self, queries: &[BsdfQuery]) -> Vec<Option<BsdfSample>> {
        queries
            .par_iter()
            .with_min_len(64)
            .map(|q| self.bsdf_sample(q.uv, q.wi, [q.wo.x, q.wo.y], q.average))
            .collect()
    }

    /// [`Cloth::bsdf_gap_fraction`] of every direction, in parallel.
    pub fn bsdf_gap_fraction_batch(&self, wi: &[Vec3]) -> Vec<f32> {
        wi.par_iter()
            .with_min_len(256)
            .map(|&w| self.bsdf_gap_fraction(w))
            .collect()
    }
}

/// `average` in `[0, 1]` (NaN: the yarn-level model).
fn clamp_average(average: f32) -> f32 {
    if average.is_nan() {
        0.0
    } else {
        average.clamp(0.0, 1.0)
    }
}

/// The query turned to the side the viewer sees: seen from behind, `y` and `z` flip (the
/// frame turned over about its `x` axis) and so does `v`, as [`Cloth::place`] turns a mesh
/// frame over; unit directions. `None` for a viewer in the surface plane or non-finite input.
fn front_side(uv: Vec2, wi: Vec3, wo: Vec3) -> Option<(Vec2, Vec3, Vec3)> {
    let (wi, wo) = (wi.normalize_or_zero(), wo.normalize_or_zero());
    if wi.z == 0.0 || !wi.is_finite() || !wo.is_finite() || !uv.is_finite() {
        return None;
    }
    if wi.z > 0.0 {
        return Some((uv, wi, wo));
    }
    let turn = |d: Vec3| Vec3::new(d.x, -d.y, -d.z);
    Some((Vec2::new(uv.x, -uv.y), turn(wi), turn(wo)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_back_side_is_the_front_turned_over_about_x() {
        let (uv, wi, wo) = front_side(
            Vec2::new(0.25, 0.5),
            Vec3::new(0.3, 0.4, -0.5),
            Vec3::new(-0.1, 0.2, -0.9),
        )
        .unwrap();
        assert_eq!(uv, Vec2::new(0.25, -0.5));
        assert!(wi.z > 0.0 && wo.z > 0.0);
        assert!((wi - Vec3::new(0.3, -0.4, 0.5).normalize()).length() < 1e-6);
        assert!(front_side(Vec2::ZERO, Vec3::X, Vec3::Z).is_none());
        assert!(front_side(Vec2::ZERO, Vec3::new(0.0, 0.0, f32::NAN), Vec3::Z).is_none());
    }

    #[test]
    fn the_pdf_is_cosine_weighted_on_the_viewers_side_and_scaled_by_the_smooth_share() {
        let wo = Vec3::new(0.6, 0.0, 0.8);
        assert!((Cloth::bsdf_pdf(Vec3::Z, wo, 0.0) - 0.8 / PI).abs() < 1e-6);
        assert!((Cloth::bsdf_pdf(Vec3::Z, wo, 0.25) - 0.75 * 0.8 / PI).abs() < 1e-6);
        assert_eq!(Cloth::bsdf_pdf(Vec3::Z, -wo, 0.0), 0.0);
        assert!((Cloth::bsdf_pdf(-Vec3::Z, -wo, 0.0) - 0.8 / PI).abs() < 1e-6);
    }
}
