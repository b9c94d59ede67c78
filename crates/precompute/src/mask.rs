//! Shadow masks (ALGORITHM.md section 10): the yarn shadow `G = exp(-sum tau L)` towards each
//! light direction at the centre of every surface cell, and the lit, projected share of each
//! cell that tells how much flux enters it.

use bvh_tracing::PeriodicTracer;
use cloth_optics::yarn_shadow;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use yarn_geometry::Cell;

use crate::surface::YarnSurface;

/// Samples per side of a cell for its lit share: a cell's flux at a grazing light depends on
/// which part of it a shadow edge crosses, which one centre sample misses (27% too much flux
/// entered a plain weave at 81 degrees with centres alone).
const LIT_SAMPLES: usize = 4;

/// `G[yarn][cell][light]` for light directions `lights` (unit vectors, cell frame).
#[derive(Clone, Debug)]
pub struct ShadowMasks {
    n_light: usize,
    /// Per yarn, `cells * n_light` values.
    values: Vec<Vec<f32>>,
    /// Per yarn, `cells * n_light` means over the cell of `G * max(0, n . l)`.
    lit: Vec<Vec<f32>>,
}

impl ShadowMasks {
    pub fn compute(
        cell: &Cell,
        tracer: &PeriodicTracer,
        surfaces: &[YarnSurface],
        lights: &[Vec3],
        radii: &[f32],
        taus: &[f32],
    ) -> ShadowMasks {
        let values = surfaces
            .iter()
            .map(|s| {
                let lift = 1e-4 * radii[s.yarn_type];
                s.centres
                    .par_iter()
                    .flat_map_iter(|c| {
                        lights
                            .iter()
                            .map(move |&l| yarn_shadow(tracer, c.p, c.frame.z, l, lift, taus))
                    })
                    .collect()
            })
            .collect();
        let lit = surfaces
            .iter()
            .zip(&cell.yarns)
            .map(|(s, yarn)| {
                let lift = 1e-4 * radii[s.yarn_type];
                let m = LIT_SAMPLES;
                (0..s.len())
                    .into_par_iter()
                    .flat_map_iter(|c| {
                        let points: Vec<_> = (0..m * m)
                            .map(|i| yarn.tube.uv_to_point(s.sub_uv(c, i, m, Vec2::splat(0.5))))
                            .collect();
                        lights.iter().map(move |&l| {
                            let sum: f32 = points
                                .iter()
                                .map(|p| {
                                    let cos = p.frame.z.dot(l);
                                    if cos <= 0.0 {
                                        0.0
                                    } else {
                                        cos * yarn_shadow(tracer, p.p, p.frame.z, l, lift, taus)
                                    }
                                })
                                .sum();
                            sum / (m * m) as f32
                        })
                    })
                    .collect()
            })
            .collect();
        ShadowMasks {
            n_light: lights.len(),
            values,
            lit,
        }
    }

    /// The mean of `G * max(0, n . l)` over cell `cell` of yarn `yarn` for light `light`:
    /// the flux per unit irradiance and area that reaches the cell.
    pub fn lit(&self, yarn: usize, cell: usize, light: usize) -> f32 {
        self.lit[yarn][cell * self.n_light + light]
    }

    /// `G` at the centre of cell `cell` of yarn `yarn` towards light `light`.
    pub fn at(&self, yarn: usize, cell: usize, light: usize) -> f32 {
        self.values[yarn][cell * self.n_light + light]
    }

    /// `G` interpolated bilinearly between cell centres of yarn `yarn`, the point's cells
    /// and weights given (`YarnSurface::interp`).
    pub fn interp(&self, yarn: usize, cells: &[(usize, f32); 4], light: usize) -> f32 {
        cells
            .iter()
            .map(|&(c, w)| w * self.at(yarn, c, light))
            .sum()
    }
}
