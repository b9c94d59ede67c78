//! L2, the light arriving from other yarns, and L3 (ALGORITHM.md sections 11 and 12).
//!
//! Every quantity is a matrix over (light direction) x (row), a row being one
//! `(yarn, surface cell, direction, colour)`. L2 is computed per light. The light that a
//! surface cell receives from the yarn its grid direction hits, `L_in = L1 + L2` there, is
//! gathered once per (cell, direction): each ray is traced once, not once per viewed point as
//! in the paper's pseudocode. Both matrices are factored over light directions with one
//! shared low-rank basis; since L3 and every further bounce are linear in the light, they
//! are computed on the K basis coefficients instead of the `n_light` directions, as dense
//! products over directions (faer GEMM) for each cell offset of F.

mod arriving;
mod basis;
mod bounces;
mod folded;
mod in_yarn;
mod sights;
mod through;

use bvh_tracing::PeriodicTracer;
use cloth_formats::ctab::DirGrid;
use glam::Vec3;
use yarn_geometry::Cell;

use crate::mask::ShadowMasks;
use crate::surface::YarnSurface;
use cloth_optics::{Medium, Phong};

#[cfg(any(test, feature = "internals"))]
pub use arriving::arriving;
pub use arriving::arriving_in;
pub use basis::{BLOCK_BYTES, Basis, ByBlocks, LightRows, gram};
pub(crate) use basis::{read_gram, write_gram};
pub use bounces::{Bounces, between_yarns};
pub use folded::{FoldedScatter, Part};
#[cfg(any(test, feature = "internals"))]
pub use in_yarn::in_yarn;
pub use in_yarn::{in_yarn_in, in_yarn_with};
pub use sights::{Sight, trace_sights};
pub use through::{through_in, trace_through};

/// Where each yarn's rows start: row `(yarn, cell, dir, c)` is
/// `offsets[yarn] + (cell * n_dir + dir) * 3 + c`.
#[derive(Clone, Debug)]
pub struct Rows {
    pub offsets: Vec<usize>,
    pub len: usize,
    pub n_dir: usize,
}

impl Rows {
    /// Weight of each row in the basis fit: the mean cosine of its direction bin, so that
    /// errors count as errors of exitant flux rather than radiance (grazing bins carry
    /// large, noisy radiance but little flux).
    pub fn flux_weights(&self, grid: &DirGrid) -> Vec<f32> {
        let cos: Vec<f32> = (0..self.n_dir)
            .map(|d| cloth_optics::projected_solid_angle(grid, d) / grid.solid_angle(d))
            .collect();
        (0..self.len).map(|r| cos[(r / 3) % self.n_dir]).collect()
    }

    pub fn new(surfaces: &[YarnSurface], n_dir: usize) -> Rows {
        let mut offsets = Vec::with_capacity(surfaces.len());
        let mut len = 0;
        for s in surfaces {
            offsets.push(len);
            len += s.len() * n_dir * 3;
        }
        Rows {
            offsets,
            len,
            n_dir,
        }
    }

    pub(crate) fn at(&self, yarn: usize, cell: usize, dir: usize) -> usize {
        self.offsets[yarn] + (cell * self.n_dir + dir) * 3
    }
}

/// Per yarn type, what the transport needs of its surface.
pub struct SurfaceOptics {
    pub phong: Phong,
    pub rho_s: Vec<f32>,
}

/// Everything the transport reads: geometry, grids, masks, F.
pub struct TransportInputs<'a> {
    pub cell: &'a Cell,
    pub tracer: &'a PeriodicTracer,
    pub surfaces: &'a [YarnSurface],
    pub folded: Vec<&'a FoldedScatter>,
    pub optics: &'a [SurfaceOptics],
    pub masks: &'a ShadowMasks,
    /// Per yarn type, its medium (the exact first order of L2 and the light seen through a
    /// yarn need its extinction).
    pub media: &'a [Medium],
    pub light_grid: DirGrid,
    pub dir_grid: DirGrid,
    pub radii: &'a [f32],
}

impl<'a> TransportInputs<'a> {
    /// The same inputs on another folding of F (all of it, or its first order alone).
    pub fn with_folded<'b>(&self, folded: &'b [FoldedScatter]) -> TransportInputs<'b>
    where
        'a: 'b,
    {
        TransportInputs {
            folded: folded.iter().collect(),
            ..*self
        }
    }
}

/// Polar angles of a local direction, phi in `[0, 2 pi)`.
fn polar(local: Vec3) -> (f32, f32) {
    cloth_optics::dir_to_polar(local.normalize_or(Vec3::Z))
}
