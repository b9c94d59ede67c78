//! The cell-averaged shading of a pixel that covers many cells: no micro-geometry traced.

use std::f32::consts::PI;
use std::sync::OnceLock;

use bvh_tracing::PeriodicTracer;
use cloth_formats::{Ctab, ctab::Transport};
use glam::Vec3;
use rayon::prelude::*;
use yarn_geometry::{Cell, Frame};

use super::shade::sun_in_frame;
use super::sky::SkyWeights;
use super::weights::{SMALL_RANK, WEIGHTS, Weights, weight_buffers};
use super::{Cloth, ClothRadiance, MAX_RANK, MIN_COS, polar, view_in};
use crate::light::Sun;
use crate::lookup::TableLookup;
use crate::mesh::cosine_about;

impl Cloth {
    /// The cell-averaged counterpart of [`Cloth::shade`] for a pixel that covers many cells:
    /// no micro-geometry is traced. The sun goes through the table's cell-averaged BRDF
    /// (L1 + L2 + L3 of the bake) times its irradiance and `sun_visible`; the sky through the
    /// cell mean of the L2 and L3 coefficients, and its L1 from one cosine-weighted
    /// direction picked by `xi` (uniform in `[0, 1)^2`). Returns the mean over the cell of
    /// what `shade` gives (gaps counting 0) and the fraction of view rays that pass through
    /// gaps (the caller continues the ray with that probability). L1 is the BRDF's total
    /// minus its L2 and L3 parts (clamped at 0).
    pub fn shade_average(
        &self,
        f: &Frame,
        wo: Vec3,
        sun: Option<&Sun>,
        sun_visible: impl FnOnce() -> f32,
        sky: Option<&SkyWeights>,
        xi: [f32; 2],
    ) -> (ClothRadiance, f32) {
        let w = view_in(f, wo);
        let t = self.table();
        let (view_theta, view_phi) = polar(w);
        let views = t.view_grid().interp(view_theta, view_phi);
        let gap: f32 = views.iter().map(|&(v, wv)| wv * self.average.gap[v]).sum();
        let coef = self
            .average
            .coef
            .get_or_init(|| CellAverage::trace(t, &self.cell, &self.tracer, self.z_top, true).1);
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        let mut small = [[0f32; 3]; 2 * SMALL_RANK];
        let mut large = Vec::new();
        let mut weights = weight_buffers(&ranks, &mut small, &mut large);
        let mut out = ClothRadiance::default();
        let mut total = Vec3::ZERO;
        let sun = sun_in_frame(sun, f, sun_visible);
        // The sun's L2 and L3 as the BRDF section holds them (which L1 is what is left of),
        // and L2's factor beyond the light grid's last centre.
        let (sun_part, gain) = if let Some((l, e)) = sun {
            let (lt, lp) = polar(l);
            total = Vec3::from(t.brdf(lt, lp, view_theta, view_phi)) * e;
            self.light_weights(Some((l, [e; 2])), f, None, &ranks, &mut weights);
            (
                self.average.eval(coef, &views, &ranks, &weights),
                self.l2_gain(l, w),
            )
        } else {
            ([Vec3::ZERO; 2], 1.0)
        };
        if self.light_weights(None, f, sky, &ranks, &mut weights) || sun.is_some() {
            let [l2, l3] = self.average.eval(coef, &views, &ranks, &weights);
            out.l2 = l2 + (gain - 1.0) * sun_part[0];
            out.l3 = l3;
            out.l1 = (total - sun_part[0] - sun_part[1]).max(Vec3::ZERO);
        }
        if let Some(sky) = sky {
            // Cosine-weighted about the cloth normal: the estimate is L pi / cos times the
            // L1 per unit irradiance.
            let l = cosine_about(Vec3::Z, xi);
            let radiance = sky.sky.radiance(f.to_world(l));
            if l.z > 1e-4 && radiance != Vec3::ZERO {
                let (lt, lp) = polar(l);
                let total = Vec3::from(t.brdf(lt, lp, view_theta, view_phi));
                let mut small = [[0f32; 3]; 2 * SMALL_RANK];
                let mut large = Vec::new();
                let mut unit = weight_buffers(&ranks, &mut small, &mut large);
                WEIGHTS.with_borrow_mut(|cache| {
                    self.sun_weights(l, &ranks, &mut cache.scratch);
                    for (out, w) in unit.iter_mut().zip(&cache.scratch) {
                        out.iter_mut().zip(w).for_each(|(acc, b)| *acc = *b);
                    }
                });
                let [l2, l3] = self.average.eval(coef, &views, &ranks, &unit);
                out.l1 += radiance * (PI / l.z) * (total - l2 - l3).max(Vec3::ZERO);
            }
        }
        (out, gap)
    }

    /// The fraction of view rays towards `wo` (world) that pass the cloth at `f` through gaps.
    pub fn gap_fraction(&self, f: &Frame, wo: Vec3) -> f32 {
        let (theta, phi) = polar(view_in(f, wo));
        self.table()
            .view_grid()
            .interp(theta, phi)
            .iter()
            .map(|&(v, wv)| wv * self.average.gap[v])
            .sum()
    }
}

/// Points per side of the stratified grid over the cell of each view direction in
/// [`CellAverage`].
const AVERAGE_RAYS: usize = 16;

/// What the cell-averaged shading needs beyond the table's BRDF, per view direction of the
/// table's view grid (cell frame): the fraction of view rays that pass through gaps, and
/// the cell means (gaps counting 0) of the L2 and L3 coefficients, so that the sky and the
/// L2/L3 layers go through the same light weights as [`Cloth::shade`].
pub(super) struct CellAverage {
    /// Needed by every shadow ray through the cloth.
    gap: Vec<f32>,
    /// Per table, `n_view x K` coefficient means per colour: only where a pixel covers many
    /// cells, so found on first use (the table lookups are most of the cost: about 1.5 G
    /// instructions for the plain weave, which scenes whose cloth is never that far away
    /// need not pay).
    coef: OnceLock<[Vec<[f32; 3]>; 2]>,
    ranks: [usize; 2],
}

impl CellAverage {
    pub(super) fn new(
        t: &Ctab<'static>,
        cell: &Cell,
        tracer: &PeriodicTracer,
        z_top: f32,
    ) -> CellAverage {
        CellAverage {
            gap: CellAverage::trace(t, cell, tracer, z_top, false).0,
            coef: OnceLock::new(),
            ranks: Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK)),
        }
    }

    /// Traces `AVERAGE_RAYS^2` stratified view rays per view direction through the cell:
    /// the gap fractions and, with `coef`, the coefficient means (else empty).
    fn trace(
        t: &Ctab<'static>,
        cell: &Cell,
        tracer: &PeriodicTracer,
        z_top: f32,
        coef: bool,
    ) -> (Vec<f32>, [Vec<[f32; 3]>; 2]) {
        let grid = t.view_grid();
        let ranks = Transport::ALL.map(|tab| t.rank(tab).min(MAX_RANK));
        let period = cell.period;
        let per_view: Vec<(f32, [Vec<[f32; 3]>; 2])> = (0..grid.len())
            .into_par_iter()
            .map(|v| {
                let w = Vec3::from(grid.direction(v)).normalize();
                let w = if w.z < MIN_COS {
                    view_in(&Frame::IDENTITY, w)
                } else {
                    w
                };
                let points = cloth_optics::cell_samples(
                    period,
                    AVERAGE_RAYS,
                    0x5EED ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                );
                let mut gaps = 0usize;
                let mut sums = ranks.map(|k| vec![[0f32; 3]; if coef { k } else { 0 }]);
                for p in &points {
                    let start = p.extend(0.0) + w * (z_top / w.z);
                    let origin = Vec3::new(
                        start.x.rem_euclid(period.x),
                        start.y.rem_euclid(period.y),
                        start.z,
                    );
                    let Some(hit) = tracer.trace(origin, -w, 0.0) else {
                        gaps += 1;
                        continue;
                    };
                    if !hit.front || !coef {
                        continue;
                    }
                    let yarn = hit.yarn as usize;
                    let sp = cell.yarns[yarn]
                        .tube
                        .surface_point(hit.tri as usize, hit.bary);
                    let (vt, vp) = sp.frame.polar(w);
                    for (slot, tab) in Transport::ALL.into_iter().enumerate() {
                        t.add_coefficients(
                            tab,
                            yarn,
                            sp.uv.x,
                            sp.uv.y,
                            vt,
                            vp,
                            1.0,
                            &mut sums[slot],
                        );
                    }
                }
                let n = points.len().max(1) as f32;
                for s in &mut sums {
                    for c in s.iter_mut() {
                        *c = c.map(|x| x / n);
                    }
                }
                (gaps as f32 / n, sums)
            })
            .collect();
        let gap = per_view.iter().map(|p| p.0).collect();
        let coef = [0, 1].map(|slot| {
            per_view
                .iter()
                .flat_map(|p| p.1[slot].iter().copied())
                .collect()
        });
        (gap, coef)
    }

    /// Cell-mean L2 and L3 of `coef` (this average's, from [`CellAverage::trace`]) under
    /// `weights`, interpolated over the view corners `views`.
    fn eval(
        &self,
        coef: &[Vec<[f32; 3]>; 2],
        views: &[(usize, f32); 4],
        ranks: &[usize; 2],
        weights: &Weights,
    ) -> [Vec3; 2] {
        [0, 1].map(|slot| {
            let k = ranks[slot].min(self.ranks[slot]);
            let stride = self.ranks[slot];
            let mut out = Vec3::ZERO;
            for &(v, wv) in views {
                if wv == 0.0 {
                    continue;
                }
                let row = &coef[slot][v * stride..v * stride + k];
                let mut acc = Vec3::ZERO;
                for (c, w) in row.iter().zip(&weights[slot][..k]) {
                    acc += Vec3::from(*c) * Vec3::from(*w);
                }
                out += acc * wv;
            }
            out
        })
    }
}
