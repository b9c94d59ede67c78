//! The optics of one yarn type as the reference uses them, from a table or given.

use cloth_formats::Ctab;
use cloth_optics::{Phase, Phong, rho_at};

/// The optics of one yarn type, as the reference uses them.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceOptics {
    /// Extinction per unit length.
    pub tau: f32,
    /// Single-scattering albedo per colour channel.
    pub albedo: [f32; 3],
    /// Phase function of the medium.
    pub phase: Phase,
    /// The surface's Phong layer.
    pub phong: Phong,
    /// Its directional albedo `rho_s` at evenly spaced `cos theta` in `[0, 1]` (empty: 0).
    pub rho_s: Vec<f32>,
}

impl ReferenceOptics {
    /// The optics stored in a table, per yarn type: the reference then describes the
    /// identical cloth.
    pub fn of_table(table: &Ctab) -> Vec<ReferenceOptics> {
        (0..table.n_yarn_types())
            .filter_map(|i| table.yarn_type(i))
            .map(|y| ReferenceOptics {
                tau: y.tau,
                albedo: y.albedo,
                phase: Phase { g: y.g },
                phong: Phong {
                    kd: y.kd,
                    ks: y.ks,
                    exponent: y.exponent,
                },
                rho_s: y.rho_s.to_vec(),
            })
            .collect()
    }

    pub(crate) fn reflects(&self) -> bool {
        self.phong.kd > 0.0 || self.phong.ks > 0.0
    }

    pub(crate) fn rho(&self, cos: f32) -> f32 {
        if self.reflects() {
            rho_at(&self.rho_s, cos.max(0.0)).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Probability of following reflection rather than transmission at a surface hit.
    pub(crate) fn p_reflect(&self, cos: f32) -> f32 {
        if self.reflects() && cos > 0.0 {
            self.rho(cos).clamp(0.1, 0.9)
        } else {
            0.0
        }
    }
}
