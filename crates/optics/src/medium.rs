//! The yarn medium: a cylinder of extinction `tau` and single-scattering albedo, scattering
//! by a phase function (ALGORITHM.md section 8).

use cloth_formats::weave::YarnType;

use crate::phase::Phase;

/// The medium and boundary of a yarn type: what F, the shadows and the reference trace.
#[derive(Clone, Copy, Debug)]
pub struct Medium {
    pub radius: f32,
    /// Extinction per unit length.
    pub tau: f32,
    /// Single-scattering albedo per colour channel.
    pub albedo: [f32; 3],
    pub phase: Phase,
}

impl Medium {
    /// The medium of a weave's yarn type.
    pub fn of(t: &YarnType) -> Medium {
        Medium {
            radius: t.radius,
            tau: t.tau,
            albedo: t.albedo,
            phase: Phase { g: t.g },
        }
    }
}
