//! Preetham's clear-sky model, tabulated over the upper hemisphere.

use std::f32::consts::PI;
use std::sync::Arc;

use glam::Vec3;

use super::DomeSampler;
use super::octahedral::{
    NORMAL_NODES, bilinear, hemi_square, hemisphere_midpoints, sphere_square, square_hemi,
    square_sphere,
};

/// Preetham, Shirley and Smits 1999, "A practical analytic model for daylight": Perez
/// distributions of luminance and chromaticity, scaled to a given horizontal irradiance.
/// A sun below the horizon is taken at 89 degrees from the zenith (outside the model).
#[derive(Clone, Debug)]
pub struct Preetham {
    pub(super) sun: Vec3,
    coef: [[f32; 5]; 3],
    /// The zenith values over the Perez function at the zenith: `Y_z / F(0, theta_s)` and
    /// the same for x and y (constant per sky, so computed once).
    zenith: [f32; 3],
    /// Multiplies luminance so that the horizontal irradiance is the one asked for.
    pub(super) scale: f32,
    /// [`Preetham::exact`] at the nodes of the upper hemisphere's octahedral map,
    /// `SKY_NODES` per side (see [`hemi_square`]), interpolated bilinearly by
    /// [`Preetham::radiance`]: the model costs six `exp` and an `acos` per direction, and a
    /// render asks for it at every sky sample and, building the cloth's sky weights, at
    /// every light bin of 4 624 frames.
    table: Arc<[Vec3]>,
    /// [`Sky::cosine_mean`](super::Sky::cosine_mean) at [`NORMAL_NODES`]^2 normals on [`sphere_square`]'s map.
    cosine: Arc<[Vec3]>,
    pub(super) sampler: Arc<DomeSampler>,
}

/// Nodes per side of [`Preetham`]'s table (about 0.5 degrees apart at the zenith).
const SKY_NODES: usize = 257;

impl Preetham {
    /// The sky for sun direction `sun` and turbidity `t`, giving `irradiance` on a horizontal
    /// surface (its luminance integrated against the cosine).
    pub fn new(sun: Vec3, t: f32, irradiance: f32) -> Preetham {
        let theta_s = sun.z.clamp(-1.0, 1.0).acos().min(89f32.to_radians());
        let sun = Vec3::new(sun.x, sun.y, 0.0).normalize_or(Vec3::Y) * theta_s.sin()
            + Vec3::Z * theta_s.cos();
        let coef = [
            [
                0.1787 * t - 1.4630,
                -0.3554 * t + 0.4275,
                -0.0227 * t + 5.3251,
                0.1206 * t - 2.5771,
                -0.0670 * t + 0.3703,
            ],
            [
                -0.0193 * t - 0.2592,
                -0.0665 * t + 0.0008,
                -0.0004 * t + 0.2125,
                -0.0641 * t - 0.8989,
                -0.0033 * t + 0.0452,
            ],
            [
                -0.0167 * t - 0.2608,
                -0.0950 * t + 0.0092,
                -0.0079 * t + 0.2102,
                -0.0441 * t - 1.6537,
                -0.0109 * t + 0.0529,
            ],
        ];
        let (s, s2, s3) = (theta_s, theta_s * theta_s, theta_s * theta_s * theta_s);
        let chi = (4.0 / 9.0 - t / 120.0) * (PI - 2.0 * s);
        let yz = ((4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192).max(0.0);
        let xz = t * t * (0.00166 * s3 - 0.00375 * s2 + 0.00209 * s)
            + t * (-0.02903 * s3 + 0.06377 * s2 - 0.03202 * s + 0.00394)
            + (0.11693 * s3 - 0.21196 * s2 + 0.06052 * s + 0.25886);
        let y_z = t * t * (0.00275 * s3 - 0.00610 * s2 + 0.00317 * s)
            + t * (-0.04214 * s3 + 0.08970 * s2 - 0.04153 * s + 0.00516)
            + (0.15346 * s3 - 0.26756 * s2 + 0.06670 * s + 0.26688);
        let zenith = [yz, xz, y_z];
        let mut p = Preetham {
            sun,
            coef,
            zenith: std::array::from_fn(|i| {
                zenith[i] / Preetham::perez(&coef[i], 1.0, theta_s, theta_s.cos())
            }),
            scale: 1.0,
            table: Arc::from([]),
            cosine: Arc::from([]),
            sampler: Arc::new(DomeSampler::new(|_| 0.0)),
        };
        // Midpoint quadrature of the luminance's horizontal irradiance.
        let e: f64 = hemisphere_midpoints(64, 128)
            .map(|(d, w)| (p.xyy(d)[0] * d.z * w) as f64)
            .sum();
        p.scale = if e > 0.0 {
            (irradiance as f64 / e) as f32
        } else {
            0.0
        };
        let step = 2.0 / (SKY_NODES - 1) as f32;
        p.table = (0..SKY_NODES * SKY_NODES)
            .map(|k| {
                let (i, j) = (k / SKY_NODES, k % SKY_NODES);
                p.exact(square_hemi(i as f32 * step - 1.0, j as f32 * step - 1.0))
            })
            .collect();
        p.cosine = p.cosine_nodes();
        p.sampler = Arc::new(DomeSampler::new(|d| p.radiance(d).element_sum()));
        p
    }

    /// [`Sky::cosine_mean`](super::Sky::cosine_mean) at the nodes of its table: midpoint quadrature of the model over
    /// the hemisphere (in zenith angle and azimuth, 2.8 degrees apart), each direction
    /// weighted by its cosine to the normal where positive.
    fn cosine_nodes(&self) -> Arc<[Vec3]> {
        use rayon::prelude::*;
        let dirs: Vec<(Vec3, Vec3)> = hemisphere_midpoints(32, 128)
            .map(|(d, w)| (d, self.exact(d) * (w / PI)))
            .collect();
        let step = 2.0 / (NORMAL_NODES - 1) as f32;
        (0..NORMAL_NODES * NORMAL_NODES)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k / NORMAL_NODES, k % NORMAL_NODES);
                let n = square_sphere(i as f32 * step - 1.0, j as f32 * step - 1.0);
                dirs.iter()
                    .map(|&(d, l)| l * d.dot(n).max(0.0))
                    .sum::<Vec3>()
            })
            .collect::<Vec<Vec3>>()
            .into()
    }

    /// [`Sky::cosine_mean`](super::Sky::cosine_mean) from the table.
    pub(super) fn cosine_mean(&self, n: Vec3) -> Vec3 {
        bilinear(&self.cosine, NORMAL_NODES, sphere_square(n))
    }

    /// The Perez distribution at zenith angle `acos(cos_theta)` and angle `gamma` from the
    /// sun (with its cosine, which the caller has).
    fn perez(c: &[f32; 5], cos_theta: f32, gamma: f32, cos_gamma: f32) -> f32 {
        (1.0 + c[0] * (c[1] / cos_theta.max(0.01)).exp())
            * (1.0 + c[2] * (c[3] * gamma).exp() + c[4] * cos_gamma * cos_gamma)
    }

    /// Luminance (unscaled) and chromaticity x, y towards `d`.
    pub(super) fn xyy(&self, d: Vec3) -> [f32; 3] {
        let cos_gamma = d.dot(self.sun).clamp(-1.0, 1.0);
        let gamma = cos_gamma.acos();
        std::array::from_fn(|i| {
            self.zenith[i] * Preetham::perez(&self.coef[i], d.z, gamma, cos_gamma)
        })
    }

    /// Linear sRGB radiance towards `d` (upper hemisphere), from the table: within 0.2% of
    /// [`Preetham::exact`], 0.5% near the sun and the horizon (test
    /// `the_sky_table_is_the_model`).
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        bilinear(&self.table, SKY_NODES, hemi_square(d))
    }

    /// Linear sRGB radiance towards `d` (upper hemisphere), from the model itself.
    pub fn exact(&self, d: Vec3) -> Vec3 {
        let [lum, x, y] = self.xyy(d);
        let lum = lum * self.scale;
        let y = y.max(1e-4);
        let (cx, cz) = (x / y * lum, (1.0 - x - y) / y * lum);
        Vec3::new(
            3.2406 * cx - 1.5372 * lum - 0.4986 * cz,
            -0.9689 * cx + 1.8758 * lum + 0.0415 * cz,
            0.0557 * cx - 0.2040 * lum + 1.0570 * cz,
        )
        .max(Vec3::ZERO)
    }
}
